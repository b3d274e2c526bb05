"""Exact 3D ray / wall crossings: which walls the straight line between two points crosses.

    hits = ray_wall_hits(p, q, lay.seg_xy, lay.seg_z)       # (..., W) bool, p/q (..., 3) broadcast
    n = crossing_counts(lay, rx, lay.ap_pos)                # (N, K) blocking walls crossed
    f = floors_crossed(lay, rx[:, None, 2], lay.ap_pos[None, :, 2])   # (N, K) floor plates crossed
    los = los_exact(lay, rx, lay.ap_pos)                    # (N, K) bool: no wall, no floor
    blocked = segment_blocked(lay, p, q)                    # (n,) bool, walls that block walking

A wall is a vertical rectangle: its 2D segment swept over its z span. The
ray p -> q crosses it when the 2D segments intersect at ray parameter t and
wall parameter u, and the ray's height at t lies within the wall's z span.
Endpoints touching a wall (t within 1e-9 of 0 or 1: an AP mounted on a wall)
do not count; a ray through a wall's end point does (u in [0, 1]). Parallel
rays never cross. Points are (x, y, z) in metres.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deeplocnet.sim.layout import Layout

# Ray parameters this close to the ends are "touching", not crossing.
_T_EPS = 1e-9
# Elements per temporary (n, W) array before work is split into chunks.
_CHUNK_ELEMENTS = 1 << 21


def ray_wall_hits(
    p: ArrayLike,
    q: ArrayLike,
    seg_xy: NDArray[np.float64],
    seg_z: NDArray[np.float64],
) -> NDArray[np.bool_]:
    """(..., W) True where the ray ``p -> q`` crosses wall w within its z span.

    ``p`` and ``q`` are (..., 3) and broadcast against each other; the
    per-origin terms are computed once per origin, so pass the fixed end (the
    APs) as ``p`` with shape (1, K, 3) and receivers as ``q`` (N, 1, 3).
    """
    p = np.asarray(p, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    ax, ay = seg_xy[:, 0, 0], seg_xy[:, 0, 1]
    sx, sy = seg_xy[:, 1, 0] - ax, seg_xy[:, 1, 1] - ay
    px, py, pz = p[..., 0:1], p[..., 1:2], p[..., 2:3]
    rx, ry, rz = q[..., 0:1] - px, q[..., 1:2] - py, q[..., 2:3] - pz
    dx, dy = ax - px, ay - py                       # origin -> wall start, (..P, W)
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = rx * sy - ry * sx                   # cross(r, s)
        t = (dx * sy - dy * sx) / denom             # along the ray
        u = (dx * ry - dy * rx) / denom             # along the wall
        hit = (t > _T_EPS) & (t < 1.0 - _T_EPS) & (u >= 0.0) & (u <= 1.0)
        z = pz + t * rz
        hit &= (z >= seg_z[:, 0]) & (z <= seg_z[:, 1])
    out: NDArray[np.bool_] = hit
    return out


def _pairwise_reduce(
    lay: Layout, a: NDArray[np.float64], b: NDArray[np.float64], walls: NDArray[np.bool_],
    weights: NDArray[np.float64] | None,
) -> NDArray[np.float64]:
    """Sum over crossed walls of ``weights`` (1 when None), for every a x b pair, chunked."""
    xy, z = lay.seg_xy[walls], lay.seg_z[walls]
    n, m, w = a.shape[0], b.shape[0], int(walls.sum())
    out = np.zeros((n, m))
    if w == 0 or n == 0 or m == 0:
        return out
    wts = None if weights is None else np.asarray(weights, dtype=np.float64)[..., walls]
    step = max(1, _CHUNK_ELEMENTS // (m * w))
    for i in range(0, n, step):
        hits = ray_wall_hits(b[None, :, :], a[i:i + step, None, :], xy, z)
        out[i:i + step] = hits.sum(axis=-1) if wts is None else (hits * wts).sum(axis=-1)
    return out


def crossing_counts(
    lay: Layout,
    a: ArrayLike,
    b: ArrayLike,
    *,
    include_openings: bool = False,
    pairwise: bool = True,
) -> NDArray[np.int64]:
    """Walls crossed between point sets: (N, M) for every pair, or (n,) for rows with ``pairwise=False``.

    ``a`` (N, 3), ``b`` (M, 3) (or both (n, 3) with ``pairwise=False``).
    Counts blocking walls only unless ``include_openings``. Floor plates are
    not walls: see ``floors_crossed``.
    """
    a2, b2 = _points(a, "a"), _points(b, "b")
    walls = np.ones(lay.n_walls, dtype=bool) if include_openings else lay.blocks
    if pairwise:
        return _pairwise_reduce(lay, a2, b2, walls, None).astype(np.int64)
    if a2.shape != b2.shape:
        raise ValueError(f"a has shape {a2.shape}, b has {b2.shape}; pairwise=False needs equal shapes")
    return _paired_sum(lay, a2, b2, walls, None).astype(np.int64)


def _paired_sum(
    lay: Layout, a: NDArray[np.float64], b: NDArray[np.float64], walls: NDArray[np.bool_],
    weights: NDArray[np.float64] | None,
) -> NDArray[np.float64]:
    xy, z = lay.seg_xy[walls], lay.seg_z[walls]
    n, w = a.shape[0], int(walls.sum())
    out = np.zeros(n)
    if w == 0:
        return out
    step = max(1, _CHUNK_ELEMENTS // w)
    for i in range(0, n, step):
        hits = ray_wall_hits(a[i:i + step], b[i:i + step], xy, z)
        out[i:i + step] = hits.sum(axis=-1) if weights is None else (hits * weights[walls]).sum(-1)
    return out


def floors_crossed(lay: Layout, za: ArrayLike, zb: ArrayLike) -> NDArray[np.int64]:
    """Number of floor plates strictly between heights ``za`` and ``zb`` (broadcast)."""
    za = np.asarray(za, dtype=np.float64)
    zb = np.asarray(zb, dtype=np.float64)
    lo, hi = np.minimum(za, zb), np.maximum(za, zb)
    out = np.zeros(np.broadcast(lo, hi).shape, dtype=np.int64)
    for z0, z1 in lay.floor_plates:
        # A ray crosses a plate when it starts below its top and ends above its bottom.
        out += (lo < z1) & (hi > z0)
    return out


def los_exact(lay: Layout, a: ArrayLike, b: ArrayLike, *, pairwise: bool = True) -> NDArray[np.bool_]:
    """True where the straight line crosses no blocking wall (within its z span) and no floor."""
    a2, b2 = _points(a, "a"), _points(b, "b")
    walls = crossing_counts(lay, a2, b2, pairwise=pairwise)
    if pairwise:
        floors = floors_crossed(lay, a2[:, None, 2], b2[None, :, 2])
    else:
        floors = floors_crossed(lay, a2[:, 2], b2[:, 2])
    out: NDArray[np.bool_] = (walls == 0) & (floors == 0)
    return out


def segment_blocked(lay: Layout, p: ArrayLike, q: ArrayLike) -> NDArray[np.bool_]:
    """(n,) True where the step p[i] -> q[i] crosses a wall a walker cannot pass.

    Openings and doors are passable; floors are not (a step may not change storey).
    """
    p2, q2 = _points(p, "p"), _points(q, "q")
    walls = ~(lay.is_opening | lay.is_door)
    hits = _paired_sum(lay, p2, q2, walls, None) > 0
    out: NDArray[np.bool_] = hits | (floors_crossed(lay, p2[:, 2], q2[:, 2]) > 0)
    return out


def _points(x: ArrayLike, name: str) -> NDArray[np.float64]:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{name} has shape {a.shape}, must be (n, 3) points in metres")
    return a
