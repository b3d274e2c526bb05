"""Floor maps for the filters: a fixed-size occupancy raster in a world frame.

    fm = FloorMap(occupied, resolution=0.2, origin=(x0, y0), rotation=yaw)   # occupied: (H, W) bool
    fm.reserve(3000)                            # scratch for calls of up to 3000 points, once
    fm.occupied_at(x, y, out=hit)               # (n,) float64 world metres -> (n,) bool
    fm.segment_blocked(x0, y0, x1, y1, out=hit) # True where the step touches an occupied cell
    fm.sample_free(rng, out=xy)                 # (2, n) float64, stratified over the free cells
    fm.bounds                                   # [[xmin, ymin], [xmax, ymax]] of the free cells

Frames (ROS map_server's): cell ``(row, col)`` covers local ``[col, col + 1) x
[row, row + 1)`` times ``resolution`` metres, so row 0 is the *bottom* of the
map (row index grows with local y; an image's top row is the map's last row,
so image readers flip rows). ``origin`` is the world position of the
lower-left corner of cell (0, 0) and ``rotation`` the map's yaw in radians:
``world = origin + R(rotation) @ local``. Points outside the raster, and
NaN coordinates, count as occupied.

Storage: one byte per cell with a one-cell occupied border, so a lookup is
an affine map, a clip and one ``np.take`` (bit-packing would save 7/8 of the
bytes but cost a shift and a mask per lookup). The byte is the cell's
*clearance*: its Chebyshev distance in cells to the nearest occupied cell
(0 = occupied, capped at 255), computed once at construction (no second
raster: the bool raster it replaces took the same bytes). A step shorter than
its two end cells' clearances less one, summed, cannot touch an occupied cell,
so :meth:`segment_blocked` walks only the other steps. A 240 m x 180 m floor
at 0.2 m is 1.03 MiB, 1.44 MiB (1,505,108 bytes) with the scratch for 3000
points, inside the 1.5 MiB budget. Coordinates are float64: the flat cell index is formed in
floating point and is exact below 2**53 cells.

Memory: :meth:`reserve` sizes every scratch buffer; calls on up to that many
points allocate nothing that grows with n (a call on more points works on
temporaries that are not kept, as ``Classifier.reserve`` does). ``sample_free``
(a start or a recovery, not a step) allocates ``(n,)`` temporaries and works
over the raster in blocks of at most ``BLOCK_CELLS`` cells. Not thread-safe:
the scratch is shared, as the classifier's is.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deeplocnet.runtime import _checks

__all__ = ["FloorMap"]

# sub-steps of segment_blocked are at most half a cell apart (the resolution / 2)
SUBSTEP_CELLS = 0.5
# (rows x points) elements per pass of segment_blocked: 16384 x 17 bytes = 272 KiB of scratch;
# measured on 3000 points x 15 sub-steps, one pass per sub-step costs ~2x this (numpy's per-call
# overhead on 3000-element arrays), bigger chunks gain < 20 % for 4x the bytes
CHUNK_ELEMENTS = 16384
# clearance is stored in a byte: cells farther than this from every wall store this
MAX_CLEARANCE = 255
# a step is walked unless it is this much (cells) shorter than its two ends' clearances less one, summed:
# covers the rounding of the sub-step points (~1e-13 cells on a 2**20-cell-wide map)
CLEARANCE_MARGIN = 1e-6
# sample_free visits the raster in blocks of this many cells (bounds its temporaries)
BLOCK_CELLS = 65536
# sample_free keeps its in-cell jitter this far (in cells) from the cell's edges, so a sample
# mapped back through the float transform stays in its own (free) cell
_JITTER_EDGE = 1e-6


class FloorMap:
    """An occupancy raster with ``resolution`` (m/cell), ``origin`` (m) and ``rotation`` (rad).

    Parameters
    ----------
    occupied : ``(H, W)`` bool (or 0/1) array, True where walking is impossible; row 0 is the
        bottom of the map (local y grows with the row index).
    resolution : cell size in metres, > 0.
    origin : world ``(x, y)`` of the lower-left corner of cell (0, 0), metres.
    rotation : yaw of the map in the world, radians (``world = origin + R @ local``).
    max_substeps : cap on the sub-steps of one :meth:`segment_blocked` call (default 256); a
        call whose longest segment would need more uses this many, spaced further apart.

    Raises ``ValueError`` naming the parameter and the value for a bad argument, and for a
    map with no free cell.
    """

    def __init__(
        self, occupied: ArrayLike, *, resolution: float, origin: ArrayLike = (0.0, 0.0),
        rotation: float = 0.0, max_substeps: int = 256,
    ) -> None:
        try:
            occ = np.asarray(occupied)
        except (TypeError, ValueError):
            raise ValueError(f"occupied == {occupied!r}, must be an (H, W) bool array") from None
        if occ.ndim != 2 or occ.shape[0] < 1 or occ.shape[1] < 1:
            raise ValueError(f"occupied has shape {occ.shape}, must be (H, W) with H, W >= 1")
        if occ.dtype != np.bool_:
            if occ.dtype.kind not in "biuf" or not np.all((occ == 0) | (occ == 1)):
                raise ValueError(f"occupied has dtype {occ.dtype} with values other than 0 and 1, "
                                 "must be bool")
            occ = occ != 0
        h, w = int(occ.shape[0]), int(occ.shape[1])
        if (h + 2) * (w + 2) >= 2**40:
            raise ValueError(f"occupied has shape {occ.shape}, at most 2**40 cells supported")
        self.resolution = _checks.positive_float("resolution", resolution)
        self.origin = _checks.vector("origin", origin, 2)
        try:
            rot = float(rotation)
        except (TypeError, ValueError):
            raise ValueError(f"rotation == {rotation!r}, must be a finite number (radians)") from None
        if not math.isfinite(rot):
            raise ValueError(f"rotation == {rotation!r}, must be a finite number (radians)")
        self.rotation = rot
        self.max_substeps = _checks.positive_int("max_substeps", max_substeps)

        # padded raster: a one-cell occupied border, so clipping any point into the padded
        # range sends every outside (or NaN) point to an occupied cell
        padded = np.ones((h + 2, w + 2), dtype=np.bool_)
        padded[1:-1, 1:-1] = occ
        grid = _clearance(padded)
        grid.setflags(write=False)
        self._grid = grid
        self._flat = grid.ravel()
        self._wp = float(w + 2)
        self._amax = float(w + 1)   # last padded column / row (both borders)
        self._bmax = float(h + 1)

        free = ~occ
        row_counts = free.sum(axis=1, dtype=np.int64)
        self._row_cum = np.concatenate([[0], np.cumsum(row_counts)]).astype(np.int64)
        self.n_free = int(self._row_cum[-1])
        if self.n_free == 0:
            raise ValueError(f"occupied: all {h * w} cells are occupied, the map has no free cell")

        # world <- local: x = ox + r (c u - s v), y = oy + r (s u + c v), (u, v) in cells;
        # cells (padded) <- world: a = (c dx + s dy) / r + 1, b = (-s dx + c dy) / r + 1
        c, s = math.cos(rot), math.sin(rot)
        if rot == 0.0:
            c, s = 1.0, 0.0      # exact: the axis-aligned case skips the cross terms
        self._c, self._s = c, s
        inv = 1.0 / self.resolution
        ox, oy = float(self.origin[0]), float(self.origin[1])
        self._ka, self._kb = c * inv, s * inv        # a = ka x + kb y + a0
        self._a0 = 1.0 - (c * ox + s * oy) * inv
        self._b0 = 1.0 - (-s * ox + c * oy) * inv     # b = -kb x + ka y + b0
        self._bounds = self._free_bounds(free)

        self._capacity = 0
        self._p = np.empty((5, 0), dtype=np.float64)         # per-point float64 rows
        self._pb = np.empty(0, dtype=np.bool_)
        self._p8 = np.empty((2, 0), dtype=np.uint8)          # per-point clearance buffers
        self._chunk = 0
        self._ca = np.empty(0, dtype=np.float64)             # chunk buffers (rows x points)
        self._cb = np.empty(0, dtype=np.float64)
        self._cu = np.empty(0, dtype=np.uint8)
        self._steps = np.arange(self.max_substeps + 1, dtype=np.float64)
        # the sub-steps' (t_j, 1) rows: [t_j, 1] @ [[da], [a0]] is a0 + t_j da (see _walk)
        self._t = np.ones((self.max_substeps + 1, 2), dtype=np.float64)

    # ------------------------------------------------------------------ description

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)`` cells."""
        return (int(self._grid.shape[0]) - 2, int(self._grid.shape[1]) - 2)   # the raster is padded by 1

    @property
    def occupied(self) -> NDArray[np.bool_]:
        """``(H, W)`` bool, True where occupied: a new read-only array per access (for tools)."""
        occ: NDArray[np.bool_] = self._grid[1:-1, 1:-1] == 0
        occ.setflags(write=False)
        return occ

    @property
    def clearance(self) -> NDArray[np.uint8]:
        """``(H, W)`` uint8: each cell's Chebyshev distance in cells to the nearest occupied
        cell or the outside (0 = occupied, capped at 255); a read-only view."""
        return self._grid[1:-1, 1:-1]

    @property
    def free_fraction(self) -> float:
        """Share of the raster's cells that are free, in (0, 1]."""
        h, w = self.shape
        return self.n_free / float(h * w)

    @property
    def bounds(self) -> NDArray[np.float64]:
        """``[[xmin, ymin], [xmax, ymax]]``: the world-frame box of the free cells (a copy)."""
        return self._bounds.copy()

    @property
    def nbytes(self) -> int:
        """Bytes held: the padded clearance raster, the per-row free counts and the reserved scratch."""
        return int(self._grid.nbytes + self._row_cum.nbytes + sum(b.nbytes for b in self._p)
                   + self._pb.nbytes + self._p8.nbytes + self._ca.nbytes + self._cb.nbytes
                   + self._cu.nbytes + self._steps.nbytes + self._t.nbytes)

    def __repr__(self) -> str:
        h, w = self.shape
        return (f"FloorMap({h}x{w} cells at {self.resolution:g} m, origin={self.origin.tolist()}, "
                f"rotation={self.rotation:g}, free {self.free_fraction:.1%})")

    def local_to_world(self, u: ArrayLike, v: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """World ``(x, y)`` of local map coordinates ``(u, v)`` in metres (allocates; for tools)."""
        ua, va = np.asarray(u, dtype=np.float64), np.asarray(v, dtype=np.float64)
        x = self.origin[0] + self._c * ua - self._s * va
        y = self.origin[1] + self._s * ua + self._c * va
        return x, y

    def world_to_local(self, x: ArrayLike, y: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Local map coordinates ``(u, v)`` in metres of world ``(x, y)`` (allocates; for tools)."""
        dx = np.asarray(x, dtype=np.float64) - self.origin[0]
        dy = np.asarray(y, dtype=np.float64) - self.origin[1]
        return self._c * dx + self._s * dy, -self._s * dx + self._c * dy

    # ------------------------------------------------------------------ scratch

    def reserve(self, n: int) -> None:
        """Size the scratch for calls on up to ``n`` points (the filters call this once)."""
        n = _checks.positive_int("n", n)
        if n > self._capacity:
            self._p = np.empty((5, n), dtype=np.float64)
            self._pb = np.empty(n, dtype=np.bool_)
            self._p8 = np.empty((2, n), dtype=np.uint8)
            self._capacity = n
        chunk = max(CHUNK_ELEMENTS, n)
        if chunk > self._chunk:
            self._ca = np.empty(chunk, dtype=np.float64)
            self._cb = np.empty(chunk, dtype=np.float64)
            self._cu = np.empty(chunk, dtype=np.uint8)
            self._chunk = chunk

    def _point_buffers(self, n: int) -> tuple[NDArray[np.float64], NDArray[np.bool_],
                                              NDArray[np.uint8]]:
        """``(5, n)`` float64 rows (rows of one array: neighbours form ``(2, m)`` matrices),
        ``(n,)`` bool, ``(2, n)`` uint8."""
        if n > self._capacity:      # beyond the reservation: temporaries, not kept
            return (np.empty((5, n), dtype=np.float64), np.empty(n, dtype=np.bool_),
                    np.empty((2, n), dtype=np.uint8))
        return self._p[:, :n], self._pb[:n], self._p8[:, :n]

    def _chunk_buffers(self, n: int) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.uint8]]:
        if max(CHUNK_ELEMENTS, n) > self._chunk:
            size = max(CHUNK_ELEMENTS, n)
            return np.empty(size), np.empty(size), np.empty(size, dtype=np.uint8)
        return self._ca, self._cb, self._cu

    # ------------------------------------------------------------------ lookups

    def _cells(self, x: NDArray[np.float64], y: NDArray[np.float64], a: NDArray[np.float64],
               b: NDArray[np.float64], tmp: NDArray[np.float64]) -> None:
        """``a``, ``b`` <- padded cell coordinates of world ``(x, y)``, clipped into the padded
        raster (fmax/fmin, not clip: NaN becomes 0, the occupied border)."""
        np.multiply(x, self._ka, out=a)
        if self._s != 0.0:
            np.multiply(y, self._kb, out=tmp)
            a += tmp
            np.multiply(y, self._ka, out=b)
            np.multiply(x, self._kb, out=tmp)
            b -= tmp
        else:
            np.multiply(y, self._ka, out=b)
        a += self._a0
        b += self._b0
        np.fmax(a, 0.0, out=a)
        np.fmin(a, self._amax, out=a)
        np.fmax(b, 0.0, out=b)
        np.fmin(b, self._bmax, out=b)

    def _cells_axis(self, v1: NDArray[np.float64], v0: NDArray[np.float64], out: NDArray[np.float64],
                    shift: float, top: float) -> None:
        """An axis-aligned map's padded cell coordinate along one axis of two point sets, into
        the two rows of ``out``: what :meth:`_cells` computes for each (the same operations),
        in three calls on the pair instead of six."""
        np.multiply(v1, self._ka, out=out[0])
        np.multiply(v0, self._ka, out=out[1])
        out += shift
        np.fmax(out, 0.0, out=out)
        np.fmin(out, top, out=out)

    def _lookup(self, a: NDArray[np.float64], b: NDArray[np.float64], out: NDArray[np.uint8],
                idx: NDArray[np.int64] | None = None) -> None:
        """``out`` <- clearance at clipped padded coordinates; overwrites ``b``, and ``a`` unless
        ``idx`` (an int64 buffer like ``a``) takes the flat index."""
        np.floor(b, out=b)
        b *= self._wp
        b += a                      # floor(b) W + a: truncation below floors a (a >= 0)
        if idx is None:
            idx = a.view(np.int64)  # a's values are dead: its bytes hold the flat index
        np.copyto(idx, b, casting="unsafe")
        # mode="wrap": cheaper than "clip" ("raise" would buffer `out`), and the same here: the
        # coordinates are clipped into the padded raster (NaN to 0), so every index is in range
        self._flat.take(idx, out=out, mode="wrap")   # the method: np.take's wrapper costs 1.4 us

    @staticmethod
    def _check(n: int, **arrays: NDArray[Any]) -> None:
        for name, arr in arrays.items():
            if arr.shape != (n,):
                raise ValueError(f"{name} has shape {arr.shape}, must be ({n},) like out")

    def occupied_at(self, x: NDArray[np.float64], y: NDArray[np.float64],
                    out: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """``out`` <- True where world ``(x, y)`` (``(n,)`` float64, metres) is occupied or
        outside the map; returns ``out``."""
        n = out.shape[0]
        self._check(n, x=x, y=y, out=out)
        (a, b, tmp, _, _), _, (c, _) = self._point_buffers(n)
        self._cells(x, y, a, b, tmp)
        self._lookup(a, b, c)
        np.equal(c, 0, out=out)
        return out

    def segment_blocked(self, x0: NDArray[np.float64], y0: NDArray[np.float64],
                        x1: NDArray[np.float64], y1: NDArray[np.float64],
                        out: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """``out`` <- True where the segment ``(x0, y0) -> (x1, y1)`` touches an occupied cell.

        Checked at ``k + 1`` evenly spaced points including both ends, with ``k`` set by the
        longest segment of the call so the spacing is at most ``resolution / 2`` (capped at
        ``max_substeps``). So a segment crossing more than ``resolution / 2`` of occupied
        cells in a row is always caught; one that only clips a wall's corner may not be. An
        end outside the map (or NaN) blocks the segment. Returns ``out``.

        A segment shorter than its two end cells' clearances less one, summed, is free without
        being walked (each of its points is nearer one end than that end's clearance less
        one), one with an end point in an occupied cell is blocked without being walked; the
        others are packed and walked, so the result is the walk's for every segment.
        """
        n = out.shape[0]
        self._check(n, x0=x0, y0=y0, x1=x1, y1=y1, out=out)
        if n == 0:
            return out
        pts, need, (acc, hit) = self._point_buffers(n)
        da, a0, db, b0, length = pts                # rows: (da, a0) and (db, b0) are neighbours
        ca, cb, cu = self._chunk_buffers(n)
        if self._s == 0.0:                          # both ends at once: rows (da, a0), (db, b0)
            self._cells_axis(x1, x0, pts[0:2], self._a0, self._amax)
            self._cells_axis(y1, y0, pts[2:4], self._b0, self._bmax)
        else:
            self._cells(x0, y0, a0, b0, length)
            self._cells(x1, y1, da, db, length)
        da -= a0
        db -= b0
        idx = ca[:n].view(np.int64)
        np.copyto(cb[:n], b0)
        self._lookup(a0, cb[:n], acc, idx=idx)     # clearance at the start, the walk's first point
        np.add(da, a0, out=ca[:n])                  # the walk's last point: a0 + 1.0 * da
        np.add(db, b0, out=cb[:n])
        self._lookup(ca[:n], cb[:n], hit)           # clearance there
        np.multiply(da, da, out=length)             # squared lengths: np.hypot costs 5x here
        np.multiply(db, db, out=cb[:n])
        length += cb[:n]
        i = int(length.argmax())
        longest = float(np.hypot(da[i], db[i]))     # finite: the clipped coordinates are
        k = min(self.max_substeps, max(1, math.ceil(longest / SUBSTEP_CELLS)))
        # a point closer to an end than that end's clearance less one is in a free cell, so a
        # segment shorter than the two ends' (clearance - 1) summed needs no walk
        reach, other = ca[:n], cb[:n]
        np.copyto(reach, acc)
        np.copyto(other, hit)
        reach += other
        reach -= 2.0 + CLEARANCE_MARGIN
        np.fmax(reach, 0.0, out=reach)              # (an occupied end counts -1: conservative)
        np.square(reach, out=reach)
        np.greater_equal(length, reach, out=need)
        np.minimum(acc, hit, out=acc)
        np.equal(acc, 0, out=out)                   # an end in an occupied cell: blocked, unwalked
        np.greater(need, out, out=need)             # need and not out
        m = int(np.count_nonzero(need))
        if m == 0:
            return out
        walk_a, walk_b = pts[0:2], pts[2:4]          # [[da], [a0]], [[db], [b0]]
        if m < n:                           # pack the segments to walk, each row one down
            sel = need.nonzero()[0]         # (b0 into the free length row first: no row is
            for r in (3, 2, 1, 0):          # written before it is read)
                pts[r].take(sel, out=pts[r + 1, :m], mode="clip")
            walk_a, walk_b = pts[1:3, :m], pts[3:5, :m]
        acc, hit = acc[:m], hit[:m]
        self._walk(k, walk_a, walk_b, acc, hit, ca, cb, cu)
        if m < n:
            np.equal(acc, 0, out=need[:m])
            out[sel] = need[:m]
        else:
            np.equal(acc, 0, out=out)
        return out

    def _walk(self, k: int, walk_a: NDArray[np.float64], walk_b: NDArray[np.float64],
              acc: NDArray[np.uint8], hit: NDArray[np.uint8], ca: NDArray[np.float64],
              cb: NDArray[np.float64], cu: NDArray[np.uint8]) -> None:
        """``acc`` <- the least clearance over the points ``(a0, b0) + t_j (da, db)``, ``t_j = j / k``,
        ``0 < j < k`` (MAX_CLEARANCE if ``k == 1``): the walk's inner points, its two ends being
        free (segment_blocked looked them up). ``walk_a`` is ``[[da], [a0]]`` and ``walk_b``
        ``[[db], [b0]]``, ``(2, m)`` each."""
        m = walk_a.shape[1]
        ts = self._t[: k + 1]                        # rows (t_j, 1)
        np.multiply(self._steps[: k + 1], 1.0 / k, out=ts[:, 0])
        rows = max(1, ca.shape[0] // m)
        acc.fill(MAX_CLEARANCE)
        for j0 in range(1, k, rows):
            j1 = min(k, j0 + rows)
            size = (j1 - j0) * m
            a = ca[:size].reshape(j1 - j0, m)
            b = cb[:size].reshape(j1 - j0, m)
            u = cu[:size].reshape(j1 - j0, m)
            # every sub-step's points at once: [t_j, 1] @ [[da], [a0]] = t_j da + a0, one BLAS
            # call (4x faster than copy, scale, shift, whose broadcast operands numpy buffers).
            # 1 * a0 is exact, so it is t_j da rounded, plus a0, rounded: the same points (a
            # kernel fusing the two would differ by an ulp, ~1e-13 cells; no sum is split)
            np.matmul(ts[j0:j1], walk_a, out=a)
            np.matmul(ts[j0:j1], walk_b, out=b)
            self._lookup(a, b, u)
            np.minimum.reduce(u, axis=0, out=hit)      # np.min(axis=0) is slower here
            np.minimum(acc, hit, out=acc)

    # ------------------------------------------------------------------ sampling

    def sample_free(self, rng: np.random.Generator, out: NDArray[np.float64]) -> None:
        """``out`` (``(2, n)`` float64) <- world positions spread over the free cells.

        Stratified: the free cells, in raster order, are cut into ``n`` equal shares by
        systematic sampling from one uniform offset, so every free cell holds ``n / n_free``
        samples to within one (none or one when ``n < n_free``); each sample is uniform
        inside its cell, and the columns are shuffled so a sample's index says nothing about
        where it is. Allocates ``(n,)`` temporaries.
        """
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng == {rng!r}, must be a numpy.random.Generator")
        if out.ndim != 2 or out.shape[0] != 2 or out.dtype != np.float64:
            raise ValueError(f"out has shape {out.shape} and dtype {out.dtype}, must be (2, n) float64")
        n = int(out.shape[1])
        if n == 0:
            return
        f = self.n_free
        pos = (np.arange(n, dtype=np.float64) + rng.random()) * (f / n)
        k = np.minimum(pos.astype(np.int64), f - 1)     # sorted: the i-th share's cell, 0..f-1
        h, w = self.shape
        flat = np.empty(n, dtype=np.int64)
        block_rows = max(1, BLOCK_CELLS // w)
        for r0 in range(0, h, block_rows):
            r1 = min(h, r0 + block_rows)
            lo, hi = int(self._row_cum[r0]), int(self._row_cum[r1])
            i0, i1 = np.searchsorted(k, [lo, hi])
            if i0 == i1:
                continue
            cells = np.flatnonzero(self._grid[r0 + 1:r1 + 1, 1:-1])   # free cells of the block, raster order
            flat[i0:i1] = cells[k[i0:i1] - lo] + r0 * w
        rows, cols = np.divmod(flat, w)
        if out.flags.c_contiguous:
            rng.random(out=out)
        else:                                               # Generator.random(out=) wants contiguous
            out[...] = rng.random(out.shape)
        out *= 1.0 - 2.0 * _JITTER_EDGE
        out += _JITTER_EDGE
        out[0] += cols
        out[1] += rows
        out *= self.resolution                              # local metres
        u, v = out[0].copy(), out[1]
        out[0] = self.origin[0] + self._c * u - self._s * v
        out[1] = self.origin[1] + self._s * u + self._c * v
        rng.shuffle(out, axis=1)

    # ------------------------------------------------------------------ construction helpers

    def _free_bounds(self, free: NDArray[np.bool_]) -> NDArray[np.float64]:
        """World box of the free cells: the extremes of each free row's outer corners."""
        h, w = free.shape
        has = free.any(axis=1)
        rows = np.flatnonzero(has).astype(np.float64)
        first = np.argmax(free[has], axis=1).astype(np.float64)
        last = (w - np.argmax(free[has, ::-1], axis=1)).astype(np.float64)   # one past the last
        us = np.concatenate([first, last, first, last]) * self.resolution
        vs = np.concatenate([rows, rows, rows + 1.0, rows + 1.0]) * self.resolution
        x, y = self.local_to_world(us, vs)
        return np.array([[x.min(), y.min()], [x.max(), y.max()]], dtype=np.float64)


def _clearance(occupied: NDArray[np.bool_]) -> NDArray[np.uint8]:
    """Each cell's Chebyshev distance (cells) to the nearest True cell, capped at MAX_CLEARANCE.

    The distance is the number of 3 x 3 dilations of ``occupied`` that leave the cell
    uncovered; each dilation is two shifted ORs per axis, so a map whose free cells are at
    most ``r`` cells from a wall costs ``r`` passes over the raster.
    """
    out = np.zeros(occupied.shape, dtype=np.uint8)
    front = occupied.copy()
    grown = np.empty_like(front)
    for _ in range(MAX_CLEARANCE):
        if front.all():
            break
        out += ~front
        np.copyto(grown, front)
        grown[1:] |= front[:-1]
        grown[:-1] |= front[1:]
        np.copyto(front, grown)
        front[:, 1:] |= grown[:, :-1]
        front[:, :-1] |= grown[:, 1:]
    return out
