"""Cramer-Rao lower bound of RSS localisation under log-normal shadowing.

    bound = rss_crlb(points, aps, sigma_db=4.0, path_loss_exponent=2.0,
                     heard=mask)        # (T,) metres: sqrt(trace(F^-1)) per point

The model (Patwari et al., "Relative location estimation in wireless sensor
networks", IEEE TSP 2003): RSSI_i = P_i - 10 n log10(d_i) + sigma_dB X_i with
X_i ~ N(0, 1) independent. The derivative of the mean with respect to the
position x is -(10 n / ln 10) (x - m_i) / d_i^2, so the position Fisher
information is

    F = b * sum_i (x - m_i)(x - m_i)^T / d_i^4 = b * sum_i u_i u_i^T / d_i^2
    b = (10 n / (sigma_dB ln 10))^2                  (dimensionless)

with u_i the unit vector from AP i to x. F is in 1/m^2, so
``sqrt(trace(F^-1))`` is in metres. (Writing the 1/d^4 form with *unit*
vectors, as the issue text first did, would give 1/m^4: wrong by a d^2.)

Only the APs heard count (``heard``, or ``distance <= sensing_range``). With
fewer independent directions than dimensions F is singular and the bound is
``inf``: one point cannot be located from a single AP. This is the static,
per-scan bound for an unbiased estimator that knows the walls; a filter with
a motion prior can do better than it, and a filter that ignores wall loss
(a bias, not a variance) can do far worse.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["fisher_information", "rss_crlb", "shadowing_b"]

# below this, F's smallest eigenvalue relative to its largest counts as singular
_RCOND = 1e-9
# a receiver closer than this to an AP is clamped (the log-distance model's near field)
MIN_DISTANCE_M = 0.1


def shadowing_b(sigma_db: float, path_loss_exponent: float) -> float:
    """``b = (10 n / (sigma_dB ln 10))^2``, the per-link information constant."""
    if not (math.isfinite(sigma_db) and sigma_db > 0):
        raise ValueError(f"sigma_db == {sigma_db!r}, must be finite and > 0")
    if not (math.isfinite(path_loss_exponent) and path_loss_exponent > 0):
        raise ValueError(f"path_loss_exponent == {path_loss_exponent!r}, must be finite and > 0")
    return (10.0 * path_loss_exponent / (sigma_db * math.log(10.0))) ** 2


def fisher_information(
    points: ArrayLike, aps: ArrayLike, *, sigma_db: float, path_loss_exponent: float = 2.0,
    heard: ArrayLike | None = None, sensing_range: float | None = None,
) -> NDArray[np.float64]:
    """Position Fisher information ``(T, dim, dim)`` in 1/m^2 for ``points`` ``(T, dim)``.

    ``aps`` is ``(M, dim)``; ``heard`` ``(T, M)`` bool selects the APs used at
    each point (default: those within ``sensing_range``, or all when that is
    None too).
    """
    x = np.atleast_2d(np.asarray(points, dtype=np.float64))
    m = np.atleast_2d(np.asarray(aps, dtype=np.float64))
    if x.shape[1] != m.shape[1] or x.shape[1] not in (2, 3):
        raise ValueError(f"points {x.shape} and aps {m.shape} must share dim 2 or 3")
    b = shadowing_b(sigma_db, path_loss_exponent)
    diff = x[:, None, :] - m[None, :, :]                     # (T, M, dim), AP -> point
    d2 = np.maximum(np.einsum("tmd,tmd->tm", diff, diff), MIN_DISTANCE_M**2)
    if heard is not None:
        use = np.asarray(heard, dtype=bool)
        if use.shape != d2.shape:
            raise ValueError(f"heard has shape {use.shape}, must be {d2.shape} (points x APs)")
    elif sensing_range is not None:
        use = d2 <= float(sensing_range) ** 2
    else:
        use = np.ones_like(d2, dtype=bool)
    weight = np.where(use, 1.0 / d2**2, 0.0)                 # 1/d^4 on (x - m)(x - m)^T
    out: NDArray[np.float64] = b * np.einsum("tm,tma,tmb->tab", weight, diff, diff)
    return out


def rss_crlb(
    points: ArrayLike, aps: ArrayLike, *, sigma_db: float, path_loss_exponent: float = 2.0,
    heard: ArrayLike | None = None, sensing_range: float | None = None,
) -> NDArray[np.float64]:
    """``sqrt(trace(F^-1))`` in metres per point, ``inf`` where F is singular."""
    f = fisher_information(points, aps, sigma_db=sigma_db, path_loss_exponent=path_loss_exponent,
                           heard=heard, sensing_range=sensing_range)
    eig = np.linalg.eigvalsh(f)                              # ascending, (T, dim)
    top = eig[:, -1:]
    ok = (top[:, 0] > 0) & np.all(eig > _RCOND * np.maximum(top, 1e-300), axis=1)
    out = np.full(f.shape[0], np.inf)
    if np.any(ok):
        out[ok] = np.sqrt(np.sum(1.0 / eig[ok], axis=1))   # trace(F^-1) = sum of 1/eigenvalues
    return out
