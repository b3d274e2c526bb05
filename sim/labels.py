"""LOS/NLOS labels: the exact 3D wall test, and the paper's Bresenham test on an occupancy grid.

    los = los_exact(lay, rx, lay.ap_pos)                    # (N, K) bool, re-exported from geometry
    grid = OccupancyGrid(lay, resolution=0.25, z=1.2)
    los_b = grid.los(rx, lay.ap_pos)                        # (N, K) bool, Bresenham
    los_b = grid.los_pairs(rx, ap)                          # (n,) for paired rows
    stats = label_agreement(lay, rx, rng=rng)               # how often the two agree

The exact test (``geometry.los_exact``) says NLOS when the straight ray
crosses a non-opening wall within the wall's z span, or a floor plate.
The paper's test rasterises the walls (those standing at height ``z``; no
other 3D information) onto a grid and walks Bresenham's line between the two
cells: NLOS when it meets an occupied cell. The two end cells are skipped, so
standing beside a wall (or an AP mounted on one) is not an obstruction.
Bresenham's 8-connected line can slip between the cells of a diagonal wall,
and a coarse cell can block a ray that passes beside a wall end; the
agreement measures these effects.
"""

from __future__ import annotations

import math

import numpy as np
from deeplocnet.sim.geometry import los_exact
from deeplocnet.sim.layout import Layout
from numpy.typing import ArrayLike, NDArray

__all__ = ["OccupancyGrid", "los_exact", "label_agreement"]


class OccupancyGrid:
    """Walls that stand at height ``z`` rasterised onto square cells of ``resolution`` m.

    Plans over a million cells get coarser cells (``res`` holds the one used).
    """

    def __init__(self, lay: Layout, *, resolution: float = 0.25, z: float | None = None) -> None:
        if not (math.isfinite(resolution) and resolution > 0):
            raise ValueError(f"resolution == {resolution!r}, must be > 0")
        self.res = float(resolution)
        (x0, y0), (x1, y1) = lay.bbox
        cells = (x1 - x0) * (y1 - y0) / self.res**2
        if cells > 1_000_000:   # big outdoor plans: keep the grid (and the lines) bounded
            self.res = math.sqrt((x1 - x0) * (y1 - y0) / 1_000_000)
        self.z = float(lay.levels[0, 0] + 1.2 if z is None else z)
        # One cell of margin all round, so APs just outside the plan still map to a cell.
        self.origin = np.array([x0, y0]) - self.res
        self.nx = int(math.ceil((x1 - x0) / self.res)) + 3
        self.ny = int(math.ceil((y1 - y0) / self.res)) + 3
        self.occ = np.zeros((self.nx, self.ny), dtype=bool)
        stand = lay.blocks & (lay.seg_z[:, 0] <= self.z) & (lay.seg_z[:, 1] >= self.z)
        for seg in lay.seg_xy[stand]:
            length = float(np.linalg.norm(seg[1] - seg[0]))
            n = max(2, int(math.ceil(length / (0.25 * self.res))) + 1)   # 4 samples per cell
            f = np.linspace(0.0, 1.0, n)[:, None]
            i, j = self.cells(seg[0] + f * (seg[1] - seg[0]))
            self.occ[i, j] = True

    def cells(self, xy: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Cell indices of points (..., >= 2), clipped to the grid."""
        p = (np.asarray(xy, dtype=np.float64)[..., :2] - self.origin) / self.res
        i = np.clip(np.floor(p[..., 0]).astype(np.int64), 0, self.nx - 1)
        j = np.clip(np.floor(p[..., 1]).astype(np.int64), 0, self.ny - 1)
        return i, j

    def los_pairs(self, a: ArrayLike, b: ArrayLike) -> NDArray[np.bool_]:
        """(n,) Bresenham LOS for rows a[i] <-> b[i] (points (n, 2 or 3))."""
        ai, aj = self.cells(a)
        bi, bj = self.cells(b)
        ai, aj, bi, bj = (np.atleast_1d(v) for v in (ai, aj, bi, bj))
        out = np.ones(ai.shape[0], dtype=bool)
        longest = int(np.max(np.maximum(np.abs(bi - ai), np.abs(bj - aj)), initial=1))
        chunk = max(1, (1 << 21) // max(longest, 1))     # about 2M cells looked up at a time
        for s in range(0, ai.shape[0], chunk):
            sl = slice(s, s + chunk)
            di, dj = bi[sl] - ai[sl], bj[sl] - aj[sl]
            steps = np.maximum(np.abs(di), np.abs(dj))
            smax = int(steps.max()) if steps.size else 0
            if smax < 2:
                continue
            k = np.arange(1, smax)[None, :]                         # interior cells only
            valid = k < steps[:, None]
            frac = k / np.maximum(steps, 1)[:, None]
            # Integer Bresenham: the major axis advances one cell per step, the
            # minor axis is rounded (half away from zero, like the classic error term).
            ci = ai[sl, None] + _round_half_away(frac * di[:, None])
            cj = aj[sl, None] + _round_half_away(frac * dj[:, None])
            blocked = self.occ[np.where(valid, ci, 0), np.where(valid, cj, 0)] & valid
            out[sl] = ~blocked.any(axis=1)
        return out

    def los(self, a: ArrayLike, b: ArrayLike) -> NDArray[np.bool_]:
        """(N, M) Bresenham LOS for every pair of a (N, 2|3) and b (M, 2|3)."""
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
) -> dict[str, float]:
    """Compare exact and Bresenham labels for receivers ``rx`` (N, 3) x every AP.

    Returns ``agreement`` (share of pairs with the same label), the exact LOS
    share, and the two kinds of disagreement as shares of all pairs.
    """
    x = np.asarray(rx, dtype=np.float64).reshape(-1, 3)
    exact = los_exact(lay, x, lay.ap_pos)
    bres = OccupancyGrid(lay, resolution=resolution, z=z).los(x, lay.ap_pos)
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
