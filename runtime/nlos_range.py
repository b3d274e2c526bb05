"""The learned NLOS range model: ``log(dr / de) | NLOS ~ N(mu(de), sigma(de)^2)``.

    nlos = clf.nlos_range                     # NLOSRange, or None for files without one
    mu, sigma = nlos.mu_sigma([2.0, 8.0])     # float64 arrays, metres in
    nlos.to_meta()                            # the JSON object stored in a model's meta

The ``mix`` likelihood's NLOS branch ``q(dr | de)`` is a log-normal in
``dr / de``. With the fixed constants (``MeasurementConfig.nlos_log_bias``,
``nlos_log_std``) mu and sigma are the same at every distance; this model
makes both low-order polynomials in ``x = log(de / 1 m)``,

    mu(de)          = mu[0] + mu[1] x + mu[2] x^2 + ...
    log sigma(de)   = log_sigma[0] + log_sigma[1] x + ...

with ``de`` clamped to ``[de_min, de_max]`` (the distances it was fitted on:
a polynomial must not be extrapolated). Fitted by ``deeplocnet.train.nlos_range``
on the simulator's NLOS pairs and stored in the classifier's ``meta`` under
``nlos_range`` (docs/FORMATS.md), so it travels with model.npz, lut.npz
(``meta.source.nlos_range``) and model.onnx.

For any ``de`` the density integrates to 1 over ``dr`` in (0, inf): it is a
log-normal in ``dr`` with median ``de * exp(mu(de))``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

META_KEY = "nlos_range"
KIND = "lognormal-poly-logde"
MAX_DEGREE = 3
# |log sigma| above this is no fitted range model (sigma outside [5e-5, 2e4] in log units)
MAX_ABS_LOG_SIGMA = 10.0


@dataclass(frozen=True)
class NLOSRange:
    """Polynomial coefficients (lowest order first) of mu and log sigma in log(de)."""

    mu: tuple[float, ...]
    log_sigma: tuple[float, ...]
    de_min: float
    de_max: float
    info: tuple[tuple[str, Any], ...] = ()   # fit provenance (n_pairs, nll, ...), kept for to_meta

    @staticmethod
    def from_meta(obj: Any, where: str = "nlos_range") -> NLOSRange:
        """Parse and validate the stored JSON object; ``ValueError`` naming ``where`` and the field."""
        if not isinstance(obj, dict):
            raise ValueError(f"{where} == {obj!r}, must be a JSON object")
        if obj.get("kind") != KIND:
            raise ValueError(f"{where}.kind == {obj.get('kind')!r}, this runtime reads {KIND!r}")
        coef = {}
        for name in ("mu", "log_sigma"):
            v = obj.get(name)
            if (not isinstance(v, list) or not 1 <= len(v) <= MAX_DEGREE + 1
                    or not all(_is_number(c) and math.isfinite(c) for c in v)):
                raise ValueError(f"{where}.{name} == {v!r}, must be 1 to {MAX_DEGREE + 1} finite numbers")
            coef[name] = tuple(float(c) for c in v)
        lo_v: Any = obj.get("de_min")
        hi_v: Any = obj.get("de_max")
        lo = float(lo_v) if _is_number(lo_v) else math.nan
        hi = float(hi_v) if _is_number(hi_v) else math.nan
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
            raise ValueError(f"{where}: de_min == {lo_v!r}, de_max == {hi_v!r}, must be 0 < de_min < de_max")
        model = NLOSRange(coef["mu"], coef["log_sigma"], lo, hi,
                          tuple(sorted((k, v) for k, v in obj.items()
                                       if k not in ("kind", "mu", "log_sigma", "de_min", "de_max"))))
        # the clamped range is compact, so bounding log sigma at a fine grid bounds it everywhere
        # closely enough for the kernel: exp(-log sigma) must stay finite in float32
        x = np.linspace(math.log(model.de_min), math.log(model.de_max), 257)
        s = _horner(model.log_sigma, x)
        m = _horner(model.mu, x)
        if np.max(np.abs(s)) > MAX_ABS_LOG_SIGMA or np.max(np.abs(m)) > 50.0:
            raise ValueError(f"{where}: log sigma or mu leaves [-{MAX_ABS_LOG_SIGMA}, {MAX_ABS_LOG_SIGMA}] "
                             "/ [-50, 50] over [de_min, de_max]: not a range model")
        return model

    def to_meta(self) -> dict[str, Any]:
        """The JSON object stored under ``meta["nlos_range"]``."""
        return {"kind": KIND, "mu": list(self.mu), "log_sigma": list(self.log_sigma),
                "de_min": self.de_min, "de_max": self.de_max, **dict(self.info)}

    def mu_sigma(self, de: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(mu, sigma)`` of ``log(dr / de)`` at distances ``de`` (metres), float64, allocating."""
        x = np.log(np.clip(np.asarray(de, dtype=np.float64), self.de_min, self.de_max))
        mu = _horner(self.mu, x)
        sigma = np.exp(_horner(self.log_sigma, x))
        return np.asarray(mu, dtype=np.float64), np.asarray(sigma, dtype=np.float64)


def from_classifier_meta(meta: dict[str, Any], path: str) -> NLOSRange | None:
    """The model stored in a classifier file's meta (model.npz: top level; lut.npz: ``source``)."""
    obj = meta.get(META_KEY)
    where = f"{path}: meta {META_KEY}"
    if obj is None:
        src = meta.get("source")
        if isinstance(src, dict):
            obj = src.get(META_KEY)
            where = f"{path}: meta source.{META_KEY}"
    return None if obj is None else NLOSRange.from_meta(obj, where)


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _horner(coef: tuple[float, ...], x: NDArray[np.float64]) -> NDArray[np.float64]:
    """``coef[0] + coef[1] x + ...`` (float64, allocating: the kernel has its own in-place form)."""
    y = np.full_like(x, coef[-1])
    for c in coef[-2::-1]:
        y = y * x + c
    return y
