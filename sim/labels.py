"""LOS/NLOS labels: the exact 3D wall test, and the paper's Bresenham test on an occupancy grid.

    los = los_exact(lay, rx, lay.ap_pos)                    # (N, K) bool, re-exported from geometry
    grid = OccupancyGrid(lay, resolution=0.25, z=1.2)      # the paper's plan view; dim=3: voxels
    los_b = grid.los(rx, lay.ap_pos)                        # (N, K) bool, Bresenham
    los_b = grid.los_pairs(rx, ap)                          # (n,) for paired rows
    stats = label_agreement(lay, rx, rng=rng)               # how often the two agree

The exact test (``geometry.los_exact``) says NLOS when the straight ray
crosses a non-opening wall within the wall's z span, or a floor plate.
The paper's test rasterises the walls (those standing at height ``z``; no
other 3D information) onto a grid and walks Bresenham's line between the two
cells: NLOS when it meets an occupied cell. ``dim=3`` does the same on voxels
(walls over their z spans, floor plates between storeys), for 3D data. The two end cells are skipped, so
standing beside a wall (or an AP mounted on one) is not an obstruction.
Bresenham's 8-connected line can slip between the cells of a diagonal wall,
and a coarse cell can block a ray that passes beside a wall end; the
agreement measures these effects.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deeplocnet.sim.geometry import los_exact
from deeplocnet.sim.layout import Layout

__all__ = ["OccupancyGrid", "los_exact", "label_agreement"]


class OccupancyGrid:
    """Walls rasterised onto square cells (``dim=2``) or cubic voxels (``dim=3``) of ``resolution`` m.

    2D: the walls standing at height ``z`` (default: first storey floor + 1.2 m),
    as in the paper. 3D: every blocking wall over its z span, and the floor
    plates between storeys. Plans over a million cells (2D) or four million
    voxels (3D) get coarser cells (``res`` holds the one used).
    """

    def __init__(self, lay: Layout, *, resolution: float = 0.25, z: float | None = None,
                 dim: int = 2) -> None:
        if not (math.isfinite(resolution) and resolution > 0):
            raise ValueError(f"resolution == {resolution!r}, must be > 0")
        if dim not in (2, 3):
            raise ValueError(f"dim == {dim!r}, must be 2 or 3")
        self.dim = dim
        self.res = float(resolution)
        (x0, y0), (x1, y1) = lay.bbox
        z0, z1 = lay.z_range
        span = [x1 - x0, y1 - y0] + ([z1 - z0] if dim == 3 else [])
        cap = 1_000_000 if dim == 2 else 4_000_000
        cells = float(np.prod([max(v, self.res) for v in span])) / self.res**dim
        if cells > cap:   # big outdoor plans: keep the grid (and the lines) bounded
            self.res *= (cells / cap) ** (1.0 / dim)
        self.z = float(lay.levels[0, 0] + 1.2 if z is None else z)
        # One cell of margin all round, so APs just outside the plan still map to a cell.
        lo = [x0, y0] + ([z0] if dim == 3 else [])
        self.origin = np.asarray(lo, dtype=np.float64) - self.res
        self.shape = tuple(int(math.ceil(v / self.res)) + 3 for v in span)
        self.occ = np.zeros(self.shape, dtype=bool)
        if dim == 2:
            walls = lay.blocks & (lay.seg_z[:, 0] <= self.z) & (lay.seg_z[:, 1] >= self.z)
        else:
            walls = lay.blocks
        for seg, zs in zip(lay.seg_xy[walls], lay.seg_z[walls], strict=True):
            length = float(np.linalg.norm(seg[1] - seg[0]))
            n = max(2, int(math.ceil(length / (0.25 * self.res))) + 1)   # 4 samples per cell
            f = np.linspace(0.0, 1.0, n)[:, None]
            xy = seg[0] + f * (seg[1] - seg[0])
            if dim == 2:
                self.occ[self.cells(xy)] = True
            else:
                nz = max(2, int(math.ceil((zs[1] - zs[0]) / (0.25 * self.res))) + 1)
                zz = np.linspace(zs[0], zs[1], nz)
                pts = np.column_stack([np.repeat(xy, nz, axis=0), np.tile(zz, n)])
                self.occ[self.cells(pts)] = True
        if dim == 3:
            for p0, p1 in lay.floor_plates:
                k0 = int(np.clip(np.floor((p0 - self.origin[2]) / self.res), 0, self.shape[2] - 1))
                k1 = int(np.clip(np.floor((p1 - self.origin[2]) / self.res), 0, self.shape[2] - 1))
                self.occ[:, :, k0:k1 + 1] = True

    @property
    def nx(self) -> int:
        return self.shape[0]

    @property
    def ny(self) -> int:
        return self.shape[1]

    def cells(self, pts: ArrayLike) -> tuple[NDArray[np.int64], ...]:
        """Cell indices (one array per axis) of points (..., >= dim), clipped to the grid."""
        p = (np.asarray(pts, dtype=np.float64)[..., :self.dim] - self.origin) / self.res
        return tuple(np.clip(np.floor(p[..., d]).astype(np.int64), 0, self.shape[d] - 1)
                     for d in range(self.dim))

    def los_pairs(self, a: ArrayLike, b: ArrayLike) -> NDArray[np.bool_]:
        """(n,) Bresenham LOS for rows a[i] <-> b[i] (points (n, 3); (n, 2) in 2D)."""
        ca = [np.atleast_1d(v) for v in self.cells(a)]
        cb = [np.atleast_1d(v) for v in self.cells(b)]
        delta = [q - p for p, q in zip(ca, cb, strict=True)]
        steps_all = np.max(np.abs(np.stack(delta)), axis=0)
        out = np.ones(ca[0].shape[0], dtype=bool)
        longest = int(np.max(steps_all, initial=1))
        chunk = max(1, (1 << 21) // max(longest, 1))     # about 2M cells looked up at a time
        for s in range(0, out.shape[0], chunk):
            sl = slice(s, s + chunk)
            steps = steps_all[sl]
            smax = int(steps.max()) if steps.size else 0
            if smax < 2:
                continue
            k = np.arange(1, smax)[None, :]                         # interior cells only
            valid = k < steps[:, None]
            frac = k / np.maximum(steps, 1)[:, None]
            # Integer Bresenham: the major axis advances one cell per step, the
            # others are rounded (half away from zero, like the classic error term).
            idx = tuple(np.where(valid, p[sl, None] + _round_half_away(frac * d[sl, None]), 0)
                        for p, d in zip(ca, delta, strict=True))
            blocked = self.occ[idx] & valid
            out[sl] = ~blocked.any(axis=1)
        return out

    def los(self, a: ArrayLike, b: ArrayLike) -> NDArray[np.bool_]:
        """(N, M) Bresenham LOS for every pair of a (N, 3) and b (M, 3)."""
        a2 = np.atleast_2d(np.asarray(a, dtype=np.float64))
        b2 = np.atleast_2d(np.asarray(b, dtype=np.float64))
        n, m = a2.shape[0], b2.shape[0]
        aa = np.repeat(a2, m, axis=0)
        bb = np.tile(b2, (n, 1))
        return self.los_pairs(aa, bb).reshape(n, m)


def _round_half_away(x: NDArray[np.float64]) -> NDArray[np.int64]:
    out: NDArray[np.int64] = (np.sign(x) * np.floor(np.abs(x) + 0.5)).astype(np.int64)
    return out


def label_agreement(
    lay: Layout,
    rx: ArrayLike,
    *,
    resolution: float = 0.25,
    z: float | None = None,
    dim: int = 2,
) -> dict[str, float]:
    """Compare exact and Bresenham labels for receivers ``rx`` (N, 3) x every AP.

    ``dim=2`` is the paper's plan-view grid, ``dim=3`` a voxel grid (walls
    over their z spans, floors). Returns ``agreement`` (share of pairs with
    the same label), the exact LOS
    share, and the two kinds of disagreement as shares of all pairs.
    """
    x = np.asarray(rx, dtype=np.float64).reshape(-1, 3)
    exact = los_exact(lay, x, lay.ap_pos)
    bres = OccupancyGrid(lay, resolution=resolution, z=z, dim=dim).los(x, lay.ap_pos)
    n = exact.size
    if n == 0:
        return {"pairs": 0.0, "agreement": float("nan"), "los_share_exact": float("nan"),
                "los_share_bresenham": float("nan"), "exact_los_bresenham_nlos": float("nan"),
                "exact_nlos_bresenham_los": float("nan")}
    return {
        "pairs": float(n),
        "agreement": float((exact == bres).mean()),
        "los_share_exact": float(exact.mean()),
        "los_share_bresenham": float(bres.mean()),
        "exact_los_bresenham_nlos": float((exact & ~bres).mean()),
        "exact_nlos_bresenham_los": float((~exact & bres).mean()),
    }
