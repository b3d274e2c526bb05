"""Validation at the door: messages name the parameter and the bad value."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deeplocnet.runtime.nlos_range import NLOSRange

MODES = ("nc", "hc", "sc", "mix")


def positive_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
        raise ValueError(f"{name} == {value!r}, must be an integer > 0")
    return int(value)


def positive_float(name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} == {value!r}, must be a number > 0") from None
    if not np.isfinite(v) or v <= 0:
        raise ValueError(f"{name} == {value!r}, must be finite and > 0")
    return v


def per_item(name: str, value: ArrayLike, n: int) -> NDArray[np.float64]:
    """A positive scalar or a length-``n`` vector, as a float64 ``(n,)`` array."""
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} == {value!r}, must be > 0, a scalar or {n} values") from None
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,) or not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise ValueError(f"{name} == {np.asarray(value).tolist()!r}, must be > 0, a scalar or {n} values")
    return a


def points(name: str, value: ArrayLike) -> NDArray[np.float64]:
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} == {value!r}, must be (M, 2) or (M, 3) coordinates") from None
    if a.ndim != 2 or a.shape[1] not in (2, 3) or a.shape[0] == 0:
        raise ValueError(f"{name} has shape {a.shape}, must be (M, 2) or (M, 3) with M >= 1")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} holds non-finite coordinates")
    return a


def vector(name: str, value: ArrayLike, dim: int) -> NDArray[np.float64]:
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} == {value!r}, must be {dim} numbers") from None
    if a.shape != (dim,):
        raise ValueError(f"{name} has shape {a.shape}, must be ({dim},)")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} == {a.tolist()!r}, must be finite")
    return a


def choice(name: str, value: Any, options: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in options:
        raise ValueError(f"{name} == {value!r}, must be one of {', '.join(options)}")
    return value


def mode(value: Any, has_classifier: bool) -> str:
    choice("mode", value, MODES)
    if value != "nc" and not has_classifier:
        raise ValueError(f"mode == {value!r} needs a classifier (pass classifier=Classifier.load(...))")
    return str(value)


def nlos_model(value: Any, mode: str, classifier: Any, options: tuple[str, ...]) -> str:
    """mix's NLOS range model: "learned" needs a classifier whose file carries one."""
    choice("nlos_model", value, options)
    if value == "learned" and mode == "mix" and not isinstance(getattr(classifier, "nlos_range", None),
                                                               NLOSRange):
        raise ValueError(
            "nlos_model == 'learned' needs a classifier whose file carries a fitted NLOS range "
            "model (meta 'nlos_range', docs/FORMATS.md); this one has none: use nlos_model='fixed' "
            "or a model fitted by 'deeplocnet train' / 'python -m deeplocnet.train.nlos_range'")
    return str(value)


def reading_vector(name: str, value: ArrayLike, n: int) -> NDArray[np.float64]:
    """A length-``n`` float vector (NaN allowed: the caller decides what it means)."""
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} == {value!r}, must be {n} numbers") from None
    if a.shape != (n,):
        raise ValueError(f"{name} has shape {a.shape}, must be ({n},), one per AP")
    return a


def non_negative_float(name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} == {value!r}, must be a number >= 0") from None
    if not np.isfinite(v) or v < 0:
        raise ValueError(f"{name} == {value!r}, must be finite and >= 0")
    return v


def fraction(name: str, value: Any) -> float:
    """A number in (0, 1]."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} == {value!r}, must be a number in (0, 1]") from None
    if not 0.0 < v <= 1.0:
        raise ValueError(f"{name} == {value!r}, must be in (0, 1]")
    return v


def per_ap(name: str, value: NDArray[np.float64], n: int) -> None:
    """A model parameter that must be a scalar or one value per AP."""
    if value.ndim > 1 or (value.ndim == 1 and value.shape[0] not in (1, n)):
        raise ValueError(f"ranging.{name} has shape {value.shape}, must be a scalar or ({n},), one per AP")


def finite_per_item(name: str, value: ArrayLike, n: int) -> NDArray[np.float64]:
    """A finite scalar or a length-``n`` vector (any sign), as a float64 ``(n,)`` array."""
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} == {value!r}, must be finite, a scalar or {n} values") from None
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} == {np.asarray(value).tolist()!r}, must be finite, a scalar or {n} values")
    return a


def finite_float(name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} == {value!r}, must be a finite number") from None
    if not np.isfinite(v):
        raise ValueError(f"{name} == {value!r}, must be finite")
    return v


def penalty(name: str, value: Any) -> float:
    """A number > 0, ``math.inf`` allowed (hard)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} == {value!r}, must be a number > 0 (math.inf = hard)") from None
    if not v > 0:   # NaN fails too
        raise ValueError(f"{name} == {value!r}, must be > 0 (math.inf = hard)")
    return v


def non_negative_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f"{name} == {value!r}, must be an integer >= 0")
    return int(value)


def boolean(name: str, value: Any) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} == {value!r}, must be True or False")
    return bool(value)
