"""Validation at the door: messages name the parameter and the bad value.

Physical ranges (what a building, a phone and a 32-bit-float mirror allow; the
bridge's ``CONFIG_LIMITS`` in android_stub/protocol.py are the model, and at
most as wide):

* coordinates (``aps``, ``bounds``, ``initial_position``): ``|x| <= MAX_COORD_M``
  = 1e6 m, a local frame (positions are mirrored in float32: 6 cm at 1e6 m);
* stds in metres (``measurement_std``, ``motion_std``, ``ap_std``) and
  ``sensing_range``: ``<= MAX_STD_M`` = 1e4 m (WiFi is not heard kilometres
  away); ``initial_std`` up to ``MAX_COORD_M``;
* ``n_particles <= MAX_PARTICLES`` = 10^7 and ``n_particles x n_aps <=
  MAX_PAIRS`` = 10^8 (a few float32 ``(M, N)`` work arrays: 10^8 pairs are
  some 2-12 GB, the most a machine could mean);
* ``seed``: an int >= 0, a ``np.random.Generator`` or None.

Beyond them the filters end in inf/NaN or in ``MemoryError``; each limit is a
``ValueError`` naming the parameter and the value.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deeplocnet.runtime.nlos_range import NLOSRange

MODES = ("nc", "hc", "sc", "mix")

# physical ranges (see the module docstring)
MAX_COORD_M = 1e6
MAX_STD_M = 1e4
MAX_PARTICLES = 10**7
MAX_PAIRS = 10**8


def particle_count(value: Any, n_aps: int) -> int:
    """``n_particles``: an int in [1, MAX_PARTICLES] with ``n_particles x n_aps <= MAX_PAIRS``."""
    n = positive_int("n_particles", value)
    if n > MAX_PARTICLES:
        raise ValueError(f"n_particles == {n}, must be <= {MAX_PARTICLES:_}")
    if n * n_aps > MAX_PAIRS:
        raise ValueError(f"n_particles x n_aps == {n} x {n_aps} = {n * n_aps:_} pairs, "
                         f"must be <= {MAX_PAIRS:_}")
    return n


def seed(value: Any) -> Any:
    """An int >= 0, a ``np.random.Generator`` or None (returned as given)."""
    if value is None or isinstance(value, np.random.Generator):
        return value
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f"seed == {value!r}, must be an int >= 0, a numpy Generator or None")
    return value


def coordinates(name: str, a: NDArray[np.float64]) -> None:
    """Finite coordinates within MAX_COORD_M of the local frame's origin."""
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} holds non-finite coordinates")
    if a.size and float(np.max(np.abs(a))) > MAX_COORD_M:
        raise ValueError(f"{name} holds a coordinate of {float(np.max(np.abs(a))):g} m, "
                         f"must be within +-{MAX_COORD_M:g} m (a local frame)")


def positive_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
        raise ValueError(f"{name} == {value!r}, must be an integer > 0")
    return int(value)


def positive_float(name: str, value: Any, hi: float = math.inf) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{name} == {value!r}, must be a number > 0") from None
    if not np.isfinite(v) or v <= 0:
        raise ValueError(f"{name} == {value!r}, must be finite and > 0")
    if v > hi:
        raise ValueError(f"{name} == {value!r}, must be <= {hi:g}")
    return v


def per_item(name: str, value: ArrayLike, n: int, hi: float = math.inf) -> NDArray[np.float64]:
    """A positive scalar or a length-``n`` vector (each <= ``hi``), as a float64 ``(n,)`` array."""
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{name} == {value!r}, must be > 0, a scalar or {n} values") from None
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,) or not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise ValueError(f"{name} == {np.asarray(value).tolist()!r}, must be > 0, a scalar or {n} values")
    if np.any(a > hi):
        raise ValueError(f"{name} == {np.asarray(value).tolist()!r}, must be <= {hi:g}")
    return a


def points(name: str, value: ArrayLike) -> NDArray[np.float64]:
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} == {value!r}, must be (M, 2) or (M, 3) coordinates") from None
    if a.ndim != 2 or a.shape[1] not in (2, 3) or a.shape[0] == 0:
        raise ValueError(f"{name} has shape {a.shape}, must be (M, 2) or (M, 3) with M >= 1")
    coordinates(name, a)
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


def non_negative_float(name: str, value: Any, hi: float = math.inf) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{name} == {value!r}, must be a number >= 0") from None
    if not np.isfinite(v) or v < 0:
        raise ValueError(f"{name} == {value!r}, must be finite and >= 0")
    if v > hi:
        raise ValueError(f"{name} == {value!r}, must be <= {hi:g}")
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
