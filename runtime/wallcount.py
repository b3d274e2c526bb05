"""Per-AP wall-count rasters: how many walls lie between each AP and each place of a floor.

    wc = WallCounts(floor_map, aps_xy, resolution_m=0.5, max_walls=5)    # built once
    wc.counts                                # (M, rows, cols) uint8, read-only
    wc.count_at(x, y)                        # (M, n) walls between each AP and each point (tools)
    wc.reserve(3000); wc.locate(x, y)        # the filter: each particle's cell, before a scan
    wc.add_loss(idx, loss_db, out)           # out (k, N) float32 += loss_db * count per pair
    wc.learned = WallLoss(n, low_db=0.0, high_db=15.0, jitter_db=0.1)   # or: a loss per point

The dB likelihood's multi-wall term (Motley-Keenan: a fixed loss per wall crossed, the
same for every wall: the runtime does not know materials) reads these counts:
``mu_jn = ref_j - 10 n_j log10(d) - wall_loss_db * count(j, cell(x_n))``
(runtime/db_likelihood.py, the filters' ``wall_loss_db``).

The raster: a grid of ``resolution_m`` cells over the floor map's own (local) frame, aligned
with its cells; for each AP j and grid cell, the number of walls the straight segment from
the cell's centre to the AP crosses, where a wall is a run of occupied floor-map cells met
along the segment (entering one counts; an AP standing in an occupied cell does not count
the wall it stands in). The segment is walked from the AP outwards at points
``a + t u`` (``u`` the unit direction, ``t`` from 0 to the length ``L``, the last point the
cell's centre), each step ``max(c - 1, s / r)`` floor-map cells long, ``c`` the floor map's
clearance at the point (its Chebyshev distance in cells to the nearest wall: a step of
``c - 1`` cells cannot reach an occupied cell, so open space is crossed in long steps) and
``s = substep_m``, default half a cell, near walls (so a wall one cell thick is not stepped
over except at a corner). Outside the floor map counts as open (radio passes where walking
stops). Counts are capped at ``max_walls`` (default 5: past four or five walls the
per-wall model overstates the loss, COST 231 flattens it, and such a reading is rare and
in the NLOS branch anyway) and stored in one byte. Doors and openings that the floor map
leaves passable count as no wall.

Built once, vectorised over all (AP, cell) segments, each step visiting only the segments not
yet at their end: the work is the number of steps, long in open space, half a cell near
walls (one loaded core: the Office's 9 APs at 0.1 m, 21,600 segments, 0.06 s, the same counts
as fixed half-cell steps on all ten simulated layouts with walls; TC2_METIS, 371 m x 534 m,
4 APs, 3.2 million segments, 7.6 s, 0.33 s with ``max_distance_m=45``).
``max_distance_m`` (default None: everywhere) bounds it: cells farther
from an AP than that get ``max_walls`` without a walk; the APs are walked in chunks of about
``BUILD_BLOCK_CELLS`` (AP, cell) pairs, so the build's temporaries (about 170 bytes per pair
of a chunk, 44 MB) do not grow with the number of APs. Memory: ``M x rows x cols`` bytes, e.g.
20 APs over a 240 m x 180 m floor at 0.5 m: 20 x 360 x 480 = 3.46 MB (3,456,000 bytes);
at 1 m, 0.86 MB. ``reserve(n)`` adds 29 n bytes of per-particle scratch (the cell index, two float64
rows, a count row and a float32 row); ``nbytes`` counts both.

A learned loss (:class:`WallLoss`, the filters' ``wall_loss_learn=True``): the simulated
buildings lose 1.7 to 29 dB per counted wall, so no one figure fits them (the fixed 3 dB
paid in the tuning layouts and not in the untouched ones). Each particle carries its own
loss ``L_n``, a static parameter drawn uniformly from ``[low_db, high_db]`` at the start
(and for every re-scattered particle), moved by a small Gaussian random walk
(``jitter_db`` per scan, held inside the range by clipping) so resampling does not
collapse it onto a few values, and resampled with the particle's position: the particles
whose loss explains the scans' levels keep their weight, and the cloud's weighted mean
of ``L_n`` is the filter's estimate of the building's loss. With it set on a
``WallCounts`` (``learned``), :meth:`add_loss` adds ``L_n * count`` per point and ignores
its scalar. 28 bytes per particle (the loss, its resampling target and the jitter's draws
in float64, a float32 mirror for the pair arithmetic).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deeplocnet.runtime import _checks
from deeplocnet.runtime.floormap import FloorMap

__all__ = ["WallCounts", "WallLoss", "DEFAULT_MAX_WALLS", "DEFAULT_RESOLUTION_M"]

DEFAULT_RESOLUTION_M = 0.5      # the raster's cell: a particle cloud is wider, a wall count changes slowly
DEFAULT_MAX_WALLS = 5           # the cap on the count (see the module docstring)
MAX_WALLS_LIMIT = 255           # a byte
# (AP, cell) pairs per pass of the construction: bounds its temporaries (~20 float64 arrays of this size)
BUILD_BLOCK_CELLS = 1 << 18


class WallCounts:
    """Wall counts between ``aps`` ``(M, 2)`` (world x, y in metres) and a grid over ``floor_map``.

    Parameters
    ----------
    floor_map : the :class:`FloorMap` whose occupied cells are the walls.
    aps : ``(M, 2)`` or ``(M, 3)`` AP positions (x, y used), world metres.
    resolution_m : the raster's cell size, > 0 (default 0.5 m).
    max_walls : the cap on a count, an int in [1, 255] (default 5).
    substep_m : the shortest step along a segment (near walls), > 0 (default: half the floor
        map's cell).
    max_distance_m : cells farther than this from an AP get ``max_walls`` without a walk
        (default None: every cell is walked).
    """

    def __init__(self, floor_map: FloorMap, aps: ArrayLike, *,
                 resolution_m: float = DEFAULT_RESOLUTION_M, max_walls: int = DEFAULT_MAX_WALLS,
                 substep_m: float | None = None, max_distance_m: float | None = None) -> None:
        if not isinstance(floor_map, FloorMap):
            raise ValueError(f"floor_map == {floor_map!r}, must be a FloorMap")
        pts = _checks.points("aps", aps)
        self.resolution_m = _checks.positive_float("resolution_m", resolution_m, _checks.MAX_COORD_M)
        self.max_walls = _checks.positive_int("max_walls", max_walls)
        if self.max_walls > MAX_WALLS_LIMIT:
            raise ValueError(f"max_walls == {max_walls!r}, must be <= {MAX_WALLS_LIMIT}")
        self.substep_m = (0.5 * floor_map.resolution if substep_m is None
                          else _checks.positive_float("substep_m", substep_m, _checks.MAX_COORD_M))
        self.max_distance_m = (None if max_distance_m is None
                               else _checks.positive_float("max_distance_m", max_distance_m))
        self.n_aps = int(pts.shape[0])
        h, w = floor_map.shape
        res = float(floor_map.resolution)
        self._fine = res
        # the grid covers the floor map's local extent [0, w res) x [0, h res)
        self.cols = max(1, int(math.ceil(w * res / self.resolution_m - 1e-9)))
        self.rows = max(1, int(math.ceil(h * res / self.resolution_m - 1e-9)))
        c, s = math.cos(floor_map.rotation), math.sin(floor_map.rotation)
        self._c, self._s = c, s
        self._ox, self._oy = float(floor_map.origin[0]), float(floor_map.origin[1])
        # the APs in the map's local frame (metres)
        dx, dy = pts[:, 0] - self._ox, pts[:, 1] - self._oy
        self.aps_local = np.stack([c * dx + s * dy, -s * dx + c * dy], axis=1)
        # clearance padded by one open cell (clearance 1: steps stay short there): every point
        # outside the raster is clipped onto it
        clear = np.ones((h + 2, w + 2), dtype=np.uint8)
        clear[1:-1, 1:-1] = floor_map.clearance
        self._clear = clear.ravel()
        self._w2 = w + 2
        self._hw = (h, w)
        counts = self._build().reshape(self.n_aps, self.rows, self.cols)
        counts.setflags(write=False)
        self._counts = counts
        self._flat = counts.reshape(self.n_aps, -1)
        self._clear = np.empty(0, dtype=np.uint8)         # construction only: not kept
        self._capacity = 0
        self._cell = np.empty(0, dtype=np.intp)
        self._row8 = np.empty(0, dtype=np.uint8)
        self._rowf = np.empty(0, dtype=np.float32)
        self._xf = np.empty((2, 0), dtype=np.float64)
        self._n = 0
        self._loss_db = 0.0                               # the loss per count of _table
        self._table = np.zeros(self.max_walls + 1, dtype=np.float32)
        self.learned: WallLoss | None = None              # a loss per point (see the docstring)

    # ------------------------------------------------------------------ construction

    def _clearance_at(self, u: NDArray[np.float64], v: NDArray[np.float64], out: NDArray[np.uint8],
                      tmp: NDArray[np.float64], idx: NDArray[np.intp]) -> NDArray[np.uint8]:
        """Clearance at local points (metres): cell floor(u / res) + 1 clipped into the padded raster."""
        h, w = self._hw
        np.divide(u, self._fine, out=tmp)
        np.floor(tmp, out=tmp)
        tmp += 1.0
        np.clip(tmp, 0.0, float(w + 1), out=tmp)
        idx[...] = tmp
        np.divide(v, self._fine, out=tmp)
        np.floor(tmp, out=tmp)
        tmp += 1.0
        np.clip(tmp, 0.0, float(h + 1), out=tmp)
        tmp *= float(self._w2)
        idx += tmp.astype(np.intp)
        np.take(self._clear, idx, out=out)
        return out

    def centres(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Local ``(u, v)`` metres of every grid cell's centre, row-major ``(rows * cols,)``."""
        r = self.resolution_m
        u = (np.arange(self.cols, dtype=np.float64) + 0.5) * r
        v = (np.arange(self.rows, dtype=np.float64) + 0.5) * r
        uu, vv = np.meshgrid(u, v)
        return uu.ravel(), vv.ravel()

    def _build(self) -> NDArray[np.uint8]:
        """Every AP's counts over the grid, ``(M * rows * cols,)`` AP-major, capped: the (AP, cell)
        pairs of a chunk of APs walked together, sorted by length (see the module docstring).
        A chunk holds about ``BUILD_BLOCK_CELLS`` pairs (at least one AP), which bounds the
        temporaries whatever the number of APs (a phone floor has a thousand)."""
        cu, cv = self.centres()
        n_cells = cu.size
        result = np.full(self.n_aps * n_cells, self.max_walls, dtype=np.uint8)
        per_chunk = max(1, BUILD_BLOCK_CELLS // max(n_cells, 1))
        for j0 in range(0, self.n_aps, per_chunk):
            aps = self.aps_local[j0 : j0 + per_chunk]
            au = np.repeat(aps[:, 0], n_cells)
            av = np.repeat(aps[:, 1], n_cells)
            du, dv = np.tile(cu, aps.shape[0]) - au, np.tile(cv, aps.shape[0]) - av
            dist = np.hypot(du, dv)
            order = np.argsort(dist, kind="stable")
            dist, au, av = dist[order], au[order], av[order]
            safe = np.where(dist > 0.0, dist, 1.0)
            ux, uy = du[order] / safe, dv[order] / safe
            walked = dist.size if self.max_distance_m is None else int(
                np.searchsorted(dist, self.max_distance_m, side="right"))
            out = result[j0 * n_cells : (j0 + aps.shape[0]) * n_cells]
            for b0 in range(0, walked, BUILD_BLOCK_CELLS):
                part = slice(b0, min(walked, b0 + BUILD_BLOCK_CELLS))
                out[order[part]] = self._walk(au[part], av[part], dist[part], ux[part], uy[part])
        return result

    def _walk(self, au: NDArray[np.float64], av: NDArray[np.float64], dist: NDArray[np.float64],
              ux: NDArray[np.float64], uy: NDArray[np.float64]) -> NDArray[np.uint8]:
        """Counts of segments (AP ``(au, av)``, unit direction ``(ux, uy)``, length ``dist``):
        every step evaluates the point at ``t`` of the segments not yet at their end, then
        ``t = min(t + max(c - 1, s / r) r, L)`` (see the module docstring)."""
        n = dist.size
        count = np.zeros(n, dtype=np.int32)
        t = np.zeros(n)
        clear = np.empty(n, dtype=np.uint8)
        tmp = np.empty(n)
        idx = np.empty(n, dtype=np.intp)
        self._clearance_at(au, av, clear, tmp, idx)
        prev = clear == 0                                  # the wall an AP stands in is not crossed
        min_cells = self.substep_m / self._fine
        live = np.arange(n)                                # segments not yet at their end
        while live.size:
            tl = t[live]
            pu = au[live] + tl * ux[live]
            pv = av[live] + tl * uy[live]
            c = self._clearance_at(pu, pv, clear[:live.size], tmp[:live.size], idx[:live.size])
            o = c == 0
            count[live] += o & ~prev[live]                 # entering a run of walls
            prev[live] = o
            end = dist[live]
            going = tl < end
            step = np.maximum(c.astype(np.float64) - 1.0, min_cells)
            step *= self._fine
            t[live] = np.minimum(tl + step, end)
            live = live[going]
        np.minimum(count, self.max_walls, out=count)
        return count.astype(np.uint8)

    # ------------------------------------------------------------------ description

    @property
    def counts(self) -> NDArray[np.uint8]:
        """``(M, rows, cols)`` uint8, row 0 at the map's local bottom (read-only)."""
        return self._counts

    @property
    def nbytes(self) -> int:
        """Bytes held: the rasters and the reserved per-particle scratch."""
        return int(sum(a.nbytes for a in self.arrays))

    @property
    def arrays(self) -> list[NDArray[Any]]:
        return [self._counts, self._cell, self._row8, self._rowf, self._xf, self._table]

    def __repr__(self) -> str:
        return (f"WallCounts({self.n_aps} APs x {self.rows}x{self.cols} cells at "
                f"{self.resolution_m:g} m, max_walls={self.max_walls})")

    # ------------------------------------------------------------------ lookups

    def reserve(self, n: int) -> None:
        """Scratch for :meth:`locate` / :meth:`add_loss` on ``n`` points, allocated once."""
        n = _checks.positive_int("n", n)
        if n > self._capacity:
            self._cell = np.empty(n, dtype=np.intp)
            self._row8 = np.empty(n, dtype=np.uint8)
            self._rowf = np.empty(n, dtype=np.float32)
            self._xf = np.empty((2, n), dtype=np.float64)
            self._capacity = n

    def _cells(self, x: NDArray[np.float64], y: NDArray[np.float64], out: NDArray[np.intp],
               tmp: NDArray[np.float64], tmp2: NDArray[np.float64]) -> None:
        """Grid cell (flat, row-major) of world points, clipped onto the grid's edge cells (NaN: cell 0)."""
        inv = 1.0 / self.resolution_m
        for axis, (ca, cb, hi) in enumerate(((self._c, self._s, self.cols), (self._c, -self._s, self.rows))):
            # u = c (x - ox) + s (y - oy), v = c (y - oy) - s (x - ox); cell = floor(. / r), clipped
            a, b, oa, ob = (x, y, self._ox, self._oy) if axis == 0 else (y, x, self._oy, self._ox)
            np.subtract(a, oa, out=tmp)
            tmp *= ca * inv
            if cb != 0.0:
                np.subtract(b, ob, out=tmp2)
                tmp2 *= cb * inv
                tmp += tmp2
            np.floor(tmp, out=tmp)
            np.clip(tmp, 0.0, float(hi - 1), out=tmp)
            np.nan_to_num(tmp, copy=False, nan=0.0)
            if axis == 0:
                out[...] = tmp                                # the column, until the row is known
            else:
                tmp *= float(self.cols)
                np.add(tmp, out, out=tmp)                     # exact: whole numbers below 2**53
                out[...] = tmp

    def locate(self, x: NDArray[np.float64], y: NDArray[np.float64]) -> None:
        """Remember each point's grid cell (world x, y ``(n,)``, n <= the reserved size) for
        :meth:`add_loss`; points off the grid take its nearest edge cell."""
        n = int(np.shape(x)[0])
        if n > self._capacity:
            self.reserve(n)
        self._n = n
        self._cells(x, y, self._cell[:n], self._xf[0, :n], self._xf[1, :n])

    def add_loss(self, idx: NDArray[np.intp], loss_db: float, out: NDArray[np.float32]) -> None:
        """``out[i] += loss_db * count(idx[i], cell)`` for the points of the last :meth:`locate`:
        ``out`` ``(k, n)`` float32, ``idx`` ``(k,)`` AP indices. With ``learned`` set,
        ``out[i] += learned.loss32 * count(idx[i], cell)`` instead (``loss_db`` unused)."""
        n = self._n
        cell, row8, rowf = self._cell[:n], self._row8[:n], self._rowf[:n]
        if self.learned is not None:
            per = self.learned.loss32
            if per.shape[0] != n:
                raise ValueError(f"learned has {per.shape[0]} losses, the last locate {n} points")
            for i, j in enumerate(idx):
                np.take(self._flat[int(j)], cell, out=row8)
                np.multiply(row8, per, out=rowf)              # uint8 x float32: exact counts
                out[i] += rowf
            return
        if loss_db != self._loss_db:                      # built once per loss, not per scan
            self._table[...] = np.arange(self.max_walls + 1, dtype=np.float64) * loss_db
            self._loss_db = loss_db
        for i, j in enumerate(idx):
            np.take(self._flat[int(j)], cell, out=row8)
            np.take(self._table, row8, out=rowf)
            out[i] += rowf

    def counted(self, idx: NDArray[np.intp], out: NDArray[np.float32]) -> NDArray[np.float32]:
        """``out[i] = 1`` where at least one wall lies between AP ``idx[i]`` and the point of the
        last :meth:`locate`, else 0 (``out`` ``(k, n)`` float32): the pairs the count explains."""
        n = self._n
        cell, row8 = self._cell[:n], self._row8[:n]
        for i, j in enumerate(idx):
            np.take(self._flat[int(j)], cell, out=row8)
            np.greater(row8, 0, out=out[i])
        return out

    def count_at(self, x: ArrayLike, y: ArrayLike) -> NDArray[np.uint8]:
        """``(M, n)`` counts at world points ``x``, ``y`` ``(n,)`` (allocates; for tools and tests)."""
        xa = np.atleast_1d(np.asarray(x, dtype=np.float64))
        ya = np.atleast_1d(np.asarray(y, dtype=np.float64))
        cell = np.empty(xa.size, dtype=np.intp)
        self._cells(xa, ya, cell, np.empty(xa.size), np.empty(xa.size))
        return self._flat[:, cell]


class WallLoss:
    """A per-particle wall loss learned by the filter (see the module docstring).

    Parameters
    ----------
    n : particles, > 0.
    low_db, high_db : the prior's range, dB per wall, ``0 <= low_db <= high_db``.
    jitter_db : the random walk's std per scan, dB, >= 0 (0: a fixed draw per particle).
    """

    def __init__(self, n: int, *, low_db: float, high_db: float, jitter_db: float) -> None:
        self.n = _checks.positive_int("n", n)
        self.low_db = _checks.non_negative_float("low_db", low_db)
        self.high_db = _checks.non_negative_float("high_db", high_db)
        if self.high_db < self.low_db:
            raise ValueError(f"high_db == {high_db!r}, must be >= low_db ({low_db!r})")
        self.jitter_db = _checks.non_negative_float("jitter_db", jitter_db)
        self.loss = np.zeros(self.n)                      # float64: a random walk of many steps
        self._next = np.empty(self.n)                     # resampling target, swapped in
        self._work = np.empty(self.n)                     # draws
        self.loss32 = np.zeros(self.n, dtype=np.float32)  # the pair arithmetic's copy

    @property
    def arrays(self) -> list[NDArray[Any]]:
        return [self.loss, self._next, self._work, self.loss32]

    @property
    def nbytes(self) -> int:
        return int(sum(a.nbytes for a in self.arrays))

    def _draw(self, rng: np.random.Generator, out: NDArray[np.float64]) -> None:
        rng.random(out=out)
        out *= self.high_db - self.low_db
        out += self.low_db

    def _sync(self) -> None:
        self.loss32[...] = self.loss

    def init(self, rng: np.random.Generator) -> None:
        """Every particle's loss from the prior (uniform over the range)."""
        self._draw(rng, self.loss)
        self._sync()

    def reinit(self, rng: np.random.Generator, chosen: NDArray[np.intp]) -> None:
        """The ``chosen`` particles' losses from the prior (a recovery re-scatters them)."""
        fresh = self._work[: chosen.size]
        self._draw(rng, fresh)
        self.loss[chosen] = fresh
        self._sync()

    def gather(self, idx: NDArray[np.intp]) -> None:
        np.take(self.loss, idx, out=self._next, mode="clip")
        self.loss, self._next = self._next, self.loss
        self._sync()

    def walk(self, rng: np.random.Generator) -> None:
        """One scan's random walk, clipped into the prior's range (no draw with jitter 0)."""
        if self.jitter_db == 0.0:
            return
        rng.standard_normal(out=self._work)
        self._work *= self.jitter_db
        self.loss += self._work
        np.clip(self.loss, self.low_db, self.high_db, out=self.loss)
        self._sync()

    def estimate(self, w: NDArray[np.float64]) -> tuple[float, float]:
        """Weighted mean and std of the loss (dB per wall) under weights ``w`` ``(n,)``."""
        mean = float(np.dot(w, self.loss))
        np.subtract(self.loss, mean, out=self._work)
        np.square(self._work, out=self._work)
        return mean, math.sqrt(max(float(np.dot(w, self._work)), 0.0))
