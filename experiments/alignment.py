"""Trajectory alignment and absolute trajectory error (the one Umeyama fit every experiment uses).

    s, R, t = umeyama(src, dst)                # dst ~ s R src + t
    rmse, aligned = ate(estimate, truth)       # Sim(2) by default, SE(2) with with_scale=False
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["ate", "umeyama"]


def umeyama(src: ArrayLike, dst: ArrayLike, *, with_scale: bool = True,
            weights: ArrayLike | None = None) -> tuple[float, NDArray[np.float64], NDArray[np.float64]]:
    """Least-squares similarity ``dst ~ s R src + t`` (Umeyama 1991), any dim.

    Returns ``(s, R, t)``; ``R`` is a proper rotation (det +1). ``weights``
    (one per point, >= 0) weight the squared residuals.
    """
    a = np.asarray(src, dtype=np.float64)
    b = np.asarray(dst, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 2 or a.shape[0] < 2:
        raise ValueError(f"src {a.shape} and dst {b.shape} must be the same (n >= 2, dim) shape")
    w = np.ones(a.shape[0]) if weights is None else np.asarray(weights, dtype=np.float64)
    if w.shape != (a.shape[0],) or np.any(w < 0) or w.sum() <= 0:
        raise ValueError("weights must be one non-negative value per point, not all zero")
    w = w / w.sum()
    mu_a, mu_b = w @ a, w @ b
    ac, bc = a - mu_a, b - mu_b
    cov = (bc * w[:, None]).T @ ac                       # (dim, dim) cross-covariance
    u, sing, vt = np.linalg.svd(cov)
    fix = np.eye(a.shape[1])
    if np.linalg.det(u) * np.linalg.det(vt) < 0:          # reflection -> rotation
        fix[-1, -1] = -1.0
    rot = u @ fix @ vt
    var_a = float(w @ np.einsum("nd,nd->n", ac, ac))
    s = float(np.trace(np.diag(sing) @ fix) / var_a) if with_scale and var_a > 0 else 1.0
    t = mu_b - s * rot @ mu_a
    return s, rot, t


def ate(
    estimate: ArrayLike, truth: ArrayLike, *, with_scale: bool = True,
) -> tuple[float, NDArray[np.float64]]:
    """Absolute trajectory error: RMSE after aligning ``estimate`` onto ``truth``.

    Returns ``(rmse_m, aligned_estimate)``; Sim(2) with ``with_scale`` (the
    default, as for trajectories from different frames), else SE(2).
    """
    e = np.asarray(estimate, dtype=np.float64)
    g = np.asarray(truth, dtype=np.float64)
    s, rot, t = umeyama(e, g, with_scale=with_scale)
    aligned = s * e @ rot.T + t
    return float(np.sqrt(np.mean(np.sum((aligned - g) ** 2, axis=1)))), aligned
