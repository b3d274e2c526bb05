"""Cramer-Rao lower bound of RSS localisation under log-normal shadowing.

    bound = rss_crlb(points, aps, sigma_db=4.0, path_loss_exponent=2.0,
                     heard=mask)        # (T,) metres: sqrt(trace(F^-1)) per point
    pbound = posterior_crlb(path, aps, sigma_db=4.0, heard=mask,
                            motion_std=[0.3, 0.3])   # (T,) with the motion model (a filter's bound)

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

``posterior_crlb`` is the bound for a *filter* (Tichavsky et al. 1998, the
posterior CRLB): with a random-walk motion model x_t = x_{t-1} + u_t + w_t,
w_t ~ N(0, Q), the information recursion is

    J_t = (J_{t-1}^{-1} + Q)^{-1} + F_t,     bound_t = sqrt(trace(J_t^{-1}))

(F_t evaluated on the true path), computed in covariance form
P_t = P' (I + F_t P')^{-1}, P' = P_{t-1} + Q, which stays finite when F_t is
singular or the start is known exactly (P_0 = 0).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["fisher_information", "posterior_crlb", "rss_crlb", "shadowing_b"]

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


def posterior_crlb(
    points: ArrayLike, aps: ArrayLike, *, sigma_db: float, motion_std: ArrayLike,
    path_loss_exponent: float = 2.0, heard: ArrayLike | None = None,
    sensing_range: float | None = None, initial_std: float = 0.0, scan: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """Posterior CRLB (metres) along a path ``(T, dim)``: per-waypoint RSS information + motion.

    ``motion_std`` is the per-axis std of the motion noise per step (scalar or
    ``(dim,)``); ``initial_std`` the start's std (0 = known start); ``scan``
    ``(T,)`` bool marks the waypoints with a scan (default: all).
    """
    x = np.atleast_2d(np.asarray(points, dtype=np.float64))
    t_len, dim = x.shape
    q = np.broadcast_to(np.asarray(motion_std, dtype=np.float64), (dim,)) ** 2
    if not (np.all(np.isfinite(q)) and np.all(q >= 0)) or not (initial_std >= 0):
        raise ValueError(f"motion_std == {motion_std!r} and initial_std == {initial_std!r} must be >= 0")
    f = fisher_information(x, aps, sigma_db=sigma_db, path_loss_exponent=path_loss_exponent,
                           heard=heard, sensing_range=sensing_range)
    use = np.ones(t_len, dtype=bool) if scan is None else np.asarray(scan, dtype=bool)
    eye = np.eye(dim)
    cov = np.eye(dim) * float(initial_std) ** 2
    out = np.empty(t_len)
    for t in range(t_len):
        pred = cov + np.diag(q) if t > 0 else cov
        cov = pred @ np.linalg.inv(eye + f[t] @ pred) if use[t] else pred
        cov = 0.5 * (cov + cov.T)
        out[t] = math.sqrt(max(float(np.trace(cov)), 0.0))
    return out
