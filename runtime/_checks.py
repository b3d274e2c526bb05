"""Validation at the door: messages name the parameter and the bad value."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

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
    a = np.asarray(value, dtype=np.float64)
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,) or not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise ValueError(f"{name} == {np.asarray(value).tolist()!r}, must be > 0, a scalar or {n} values")
    return a


def points(name: str, value: ArrayLike) -> NDArray[np.float64]:
    a = np.asarray(value, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] not in (2, 3) or a.shape[0] == 0:
        raise ValueError(f"{name} has shape {a.shape}, must be (M, 2) or (M, 3) with M >= 1")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} holds non-finite coordinates")
    return a


def vector(name: str, value: ArrayLike, dim: int) -> NDArray[np.float64]:
    a = np.asarray(value, dtype=np.float64)
    if a.shape != (dim,):
        raise ValueError(f"{name} has shape {a.shape}, must be ({dim},)")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} == {a.tolist()!r}, must be finite")
    return a


def mode(value: Any, has_classifier: bool) -> str:
    if value not in MODES:
        raise ValueError(f"mode == {value!r}, must be one of {', '.join(MODES)}")
    if value != "nc" and not has_classifier:
        raise ValueError(f"mode == {value!r} needs a classifier (pass classifier=Classifier.load(...))")
    return str(value)
