"""``apmodel``: the per-scan maximum-likelihood position on a calibrated AP map (no motion model).

    loc = APModelLocator(amap.select(amap.usable), bounds=[[0, 0], [w, h]])
    xy = loc.locate(trace.wifi.matrix(loc.amap.bssids))     # (S, 2), NaN rows for scans hearing no mapped AP

For one scan with readings ``z_j`` of the heard, mapped APs ``j``, the
position maximises ``sum_j -rho((z_j - mu_j(p)) / sigma_j)`` with ``mu_j``
the AP map's log-distance prediction, ``sigma_j`` its residual std and
``rho`` the Huber loss (k = 1.345: a wall-weakened reading costs linearly, not
quadratically). Search: every node of a ``grid_m`` grid over ``bounds`` (the
predictions on the grid are tabulated once per map, ``(G, M)`` float32),
then two local refinements (a 9 x 9 patch at grid/4 and at grid/16 around
the best node). Only the ``max_aps`` strongest mapped readings of a scan are
used (``MAX_APS``); scans hearing fewer than ``min_aps`` mapped APs give NaN.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deeplocnet.runtime.apmap import APMap

HUBER_K = 1.345
# strongest readings used per scan: near APs carry the geometry (the model's slope is steep there) and
# are less often behind walls. Measured on site1/F1 (2 folds, scan-time positions): all heard APs
# (~200 a scan) mean 9.5 m, the strongest 40: 8.3 m, 20: 8.0 m.
MAX_APS = 20


def _huber(u: NDArray[np.float64]) -> NDArray[np.float64]:
    a = np.abs(u)
    out: NDArray[np.float64] = np.where(a <= HUBER_K, 0.5 * u * u, HUBER_K * a - 0.5 * HUBER_K**2)
    return out


class APModelLocator:
    """Per-scan ML positions on ``amap`` within ``bounds`` ``[[xmin, ymin], [xmax, ymax]]``."""

    def __init__(self, amap: APMap, bounds: ArrayLike, *, grid_m: float = 2.0, min_aps: int = 3,
                 max_aps: int | None = MAX_APS) -> None:
        b = np.asarray(bounds, dtype=np.float64)
        if b.shape != (2, 2) or not np.all(b[1] > b[0]):
            raise ValueError(f"bounds == {b.tolist()!r}, must be [[xmin, ymin], [xmax, ymax]] with min < max")
        if amap.n_aps == 0:
            raise ValueError("the AP map has no APs to locate with")
        self.amap = amap
        self.bounds = b
        self.grid_m = float(grid_m)
        self.min_aps = int(min_aps)
        self.max_aps = None if max_aps is None else int(max_aps)
        xs = np.arange(b[0, 0], b[1, 0] + 1e-9, self.grid_m)
        ys = np.arange(b[0, 1], b[1, 1] + 1e-9, self.grid_m)
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        self.grid = np.column_stack([gx.ravel(), gy.ravel()])
        # float32 table, one row per AP (a scan's rows gather contiguously): the search ranks
        # nodes, and a millidB rounding cannot move the optimum off a 2 m grid
        self._mu_t = np.ascontiguousarray(amap.predict_dbm(self.grid).T, dtype=np.float32)
        self._sigma = amap.residual_std_db
        self._work = np.empty((0, self.grid.shape[0]), dtype=np.float32)

    def locate(self, scans: ArrayLike) -> NDArray[np.float64]:
        """``(S, M)`` dBm in the map's BSSID order (NaN = not heard) -> ``(S, 2)``."""
        z = np.asarray(scans, dtype=np.float64)
        if z.ndim == 1:
            z = z[None, :]
        if z.ndim != 2 or z.shape[1] != self.amap.n_aps:
            raise ValueError(f"scans has shape {z.shape}, must be (S, {self.amap.n_aps})")
        out = np.full((z.shape[0], 2), np.nan)
        for s in range(z.shape[0]):
            cols = np.flatnonzero(np.isfinite(z[s]))
            if cols.size < self.min_aps:
                continue
            if self.max_aps is not None and cols.size > self.max_aps:
                cols = cols[np.argsort(-z[s, cols], kind="stable")[: self.max_aps]]
            out[s] = self._one(z[s, cols], cols)
        return out

    def _cost_at(self, p: NDArray[np.float64], zc: NDArray[np.float64], cols: NDArray[np.intp]
                 ) -> NDArray[np.float64]:
        am = self.amap
        d = np.hypot(p[:, None, 0] - am.positions[cols, 0], p[:, None, 1] - am.positions[cols, 1])
        mu = am.ref_dbm[cols] - 10.0 * am.exponent[cols] * np.log10(np.maximum(d, am.min_distance_m)
                                                                    / am.min_distance_m)
        cost: NDArray[np.float64] = _huber((zc - mu) / self._sigma[cols]).sum(axis=1)
        return cost

    def _coarse_cost(self, zc: NDArray[np.float64], cols: NDArray[np.intp]) -> NDArray[np.float32]:
        """Huber cost at every grid node, in float32 and in place: (k, G) work, one gather."""
        k = cols.size
        if self._work.shape[0] < k:
            self._work = np.empty((k, self.grid.shape[0]), dtype=np.float32)
        u = self._work[:k]
        np.take(self._mu_t, cols, axis=0, out=u)
        inv = (1.0 / self._sigma[cols]).astype(np.float32)[:, None]
        u -= zc.astype(np.float32)[:, None]
        u *= inv
        np.abs(u, out=u)                       # a = |u|
        kk = np.float32(HUBER_K)
        capped = np.minimum(u, kk)             # huber(a) = m (m / 2 - K) + K a, m = min(a, K)
        u *= kk
        capped_half = capped * np.float32(0.5)
        capped_half -= kk
        capped_half *= capped
        u += capped_half
        cost: NDArray[np.float32] = u.sum(axis=0)
        return cost

    def _one(self, zc: NDArray[np.float64], cols: NDArray[np.intp]) -> NDArray[np.float64]:
        best = self.grid[int(np.argmin(self._coarse_cost(zc, cols)))]
        step = self.grid_m / 4.0
        off = np.arange(-4, 5, dtype=np.float64)
        ox, oy = np.meshgrid(off, off, indexing="ij")
        patch = np.column_stack([ox.ravel(), oy.ravel()])
        for _ in range(2):
            cand = np.clip(best + step * patch, self.bounds[0], self.bounds[1])
            best = cand[int(np.argmin(self._cost_at(cand, zc, cols)))]
            step /= 4.0
        return best
