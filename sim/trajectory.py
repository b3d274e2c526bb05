"""The paper's random walk between random start and goal points, never through a wall.

    path = random_walk(lay, rng, step=2.0, dim=2)          # (T, 3) waypoints, metres
    path = random_walk(lay, rng, dim=3, start=(2, 7, 1.0), goal=(35, 7, 2.0))
    paths = random_walks(lay, 500, rng, goals=goal_points)  # many at once (datasets), list of (T_i, 3)
    grid = WalkGrid(lay, z_range=(1.2, 1.2))               # reuse for many walks
    pts = random_positions(lay, 1000, rng, dim=2)          # uniform receivers, (n, 3)

How it walks: a 4-connected occupancy grid (``resolution`` m, default 0.25,
coarser for big plans) links neighbouring cell centres unless a wall that a
walker cannot pass lies between them (openings and doors are passable: AIR
slabs, ``transition`` segments, DOOR slabs, walls stacked with an air gap).
A breadth-first search from the start finds the cells it can reach; a goal
is drawn among them and the grid path to it becomes a polyline. The walker
advances ``step`` metres of that polyline per waypoint, offset sideways by
Gaussian noise (``noise`` x ``step``); every step is checked with the exact
wall test and retried with less noise, falling back to the polyline itself,
so no step ever crosses a blocking wall. In 2D the height is fixed
(``z``, default storey floor + 1.2 m); in 3D it wanders within the storey.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deeplocnet.sim.geometry import ray_wall_hits
from deeplocnet.sim.layout import Layout

__all__ = ["WalkGrid", "random_walk", "random_walks", "random_positions", "rx_height_range"]

_MAX_CELLS = 400_000


def rx_height_range(lay: Layout, *, dim: int, level: int = 0, z: float | None = None,
                    margin: float = 0.3) -> tuple[float, float]:
    """Receiver heights: (z, z) in 2D (storey floor + 1.2 m unless ``z``), storey span in 3D."""
    if dim not in (2, 3):
        raise ValueError(f"dim == {dim!r}, must be 2 or 3")
    if not 0 <= level < lay.levels.shape[0]:
        raise ValueError(f"level == {level!r}, {lay.name} has {lay.levels.shape[0]} storey(s)")
    zf, zc = (float(v) for v in lay.levels[level])
    if dim == 2:
        h = zf + 1.2 if z is None else float(z)
        return h, h
    m = min(margin, 0.25 * (zc - zf))
    return zf + m, zc - m


class WalkGrid:
    """Cell-centre graph of where a walker can go at heights ``z_range`` (see module doc)."""

    def __init__(self, lay: Layout, *, z_range: tuple[float, float], resolution: float | None = None
                 ) -> None:
        self.layout = lay
        (x0, y0), (x1, y1) = lay.bbox
        w, h = max(x1 - x0, 1e-6), max(y1 - y0, 1e-6)
        res = 0.25 if resolution is None else float(resolution)
        if not res > 0:
            raise ValueError(f"resolution == {resolution!r}, must be > 0")
        if resolution is None and (w / res) * (h / res) > _MAX_CELLS:
            res = math.sqrt(w * h / _MAX_CELLS)   # big outdoor plans: cap the cell count
        self.res = res
        self.nx, self.ny = max(1, int(math.ceil(w / res))), max(1, int(math.ceil(h / res)))
        self.origin = np.array([x0 + 0.5 * (w - self.nx * res), y0 + 0.5 * (h - self.ny * res)])
        self.z_range = (float(z_range[0]), float(z_range[1]))
        zmid = 0.5 * (self.z_range[0] + self.z_range[1])
        # Obstacles: impassable walls whose z span overlaps the walker's heights.
        obst = ~(lay.is_opening | lay.is_door)
        obst &= (lay.seg_z[:, 0] <= self.z_range[1]) & (lay.seg_z[:, 1] >= self.z_range[0])
        self._obst = np.flatnonzero(obst)
        self.open_x = np.ones((self.nx - 1, self.ny), dtype=bool)   # (i, j) <-> (i + 1, j)
        self.open_y = np.ones((self.nx, self.ny - 1), dtype=bool)   # (i, j) <-> (i, j + 1)
        for k in self._obst:
            self._cut(lay.seg_xy[k], lay.seg_z[k], zmid)
        walk = ~(lay.is_opening | lay.is_door)
        self._walk_xy, self._walk_z = lay.seg_xy[walk], lay.seg_z[walk]
        self._plates = lay.floor_plates
        self._trees: dict[tuple[int, int], tuple[NDArray[np.int64], NDArray[np.int64]]] = {}

    def free(self, p: NDArray[np.float64], q: NDArray[np.float64]) -> NDArray[np.bool_]:
        """(n,) True where the step p[i] -> q[i] crosses no impassable wall and no floor.

        The same test as ``geometry.segment_blocked``, with the wall arrays cached.
        """
        hit = ray_wall_hits(p, q, self._walk_xy, self._walk_z).any(axis=-1)
        for z0, z1 in self._plates:
            lo, hi = np.minimum(p[:, 2], q[:, 2]), np.maximum(p[:, 2], q[:, 2])
            hit |= (lo < z1) & (hi > z0)
        out: NDArray[np.bool_] = ~hit
        return out

    def tree(self, root: tuple[int, int]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """``reachable(root)``, cached (up to 64 roots)."""
        if root not in self._trees:
            if len(self._trees) >= 64:
                self._trees.pop(next(iter(self._trees)))
            self._trees[root] = self.reachable(root)
        return self._trees[root]

    def centre(self, i: NDArray[np.int64], j: NDArray[np.int64]) -> NDArray[np.float64]:
        return np.stack([self.origin[0] + (i + 0.5) * self.res,
                         self.origin[1] + (j + 0.5) * self.res], axis=-1)

    def cell_of(self, xy: ArrayLike) -> tuple[int, int]:
        p = (np.asarray(xy, dtype=np.float64)[:2] - self.origin) / self.res
        return (int(np.clip(np.floor(p[0]), 0, self.nx - 1)),
                int(np.clip(np.floor(p[1]), 0, self.ny - 1)))

    def _cut(self, seg: NDArray[np.float64], zspan: NDArray[np.float64], zmid: float) -> None:
        """Close every cell-centre edge that the 2D wall ``seg`` crosses."""
        lo = np.floor((seg.min(axis=0) - self.origin) / self.res - 0.5).astype(int) - 1
        hi = np.ceil((seg.max(axis=0) - self.origin) / self.res - 0.5).astype(int) + 1
        i0, j0 = max(lo[0], 0), max(lo[1], 0)
        i1, j1 = min(hi[0], self.nx - 1), min(hi[1], self.ny - 1)
        if i1 < i0 or j1 < j0:
            return
        ii, jj = np.meshgrid(np.arange(i0, i1 + 1), np.arange(j0, j1 + 1), indexing="ij")
        a = self.centre(ii, jj)
        wall_xy = seg[None]
        wall_z = np.array([[-np.inf, np.inf]])   # the z filter was applied when picking walls
        for axis, openm in ((0, self.open_x), (1, self.open_y)):
            sel = (ii < self.nx - 1) if axis == 0 else (jj < self.ny - 1)
            if not sel.any():
                continue
            p = a[sel]
            q = p.copy()
            q[:, axis] += self.res
            z = np.full((p.shape[0], 1), zmid)
            hits = ray_wall_hits(np.hstack([p, z]), np.hstack([q, z]), wall_xy, wall_z)[:, 0]
            openm[ii[sel][hits], jj[sel][hits]] = False

    def reachable(self, cell: tuple[int, int]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """BFS from ``cell``: (steps (nx, ny), -1 if unreachable; parent flat index (nx*ny,))."""
        nx, ny = self.nx, self.ny
        dist = np.full(nx * ny, -1, dtype=np.int64)
        parent = np.full(nx * ny, -1, dtype=np.int64)
        start = cell[0] * ny + cell[1]
        dist[start] = 0
        frontier = np.array([start])
        ox, oy = self.open_x.ravel(), self.open_y.ravel()
        d = 0
        while frontier.size:
            d += 1
            i, j = np.divmod(frontier, ny)
            nbs, srcs = [], []
            # (neighbour, edge open?) for +x, -x, +y, -y; edges index open_x / open_y.
            m = i < nx - 1
            nbs.append(frontier[m] + ny)
            srcs.append((frontier[m], ox[frontier[m]]))
            m = i > 0
            nbs.append(frontier[m] - ny)
            srcs.append((frontier[m], ox[frontier[m] - ny]))
            m = j < ny - 1
            f = frontier[m]
            nbs.append(f + 1)
            srcs.append((f, oy[np.divmod(f, ny)[0] * (ny - 1) + np.divmod(f, ny)[1]]))
            m = j > 0
            f = frontier[m]
            nbs.append(f - 1)
            srcs.append((f, oy[np.divmod(f, ny)[0] * (ny - 1) + np.divmod(f, ny)[1] - 1]))
            c = np.concatenate(nbs)
            s = np.concatenate([a for a, _ in srcs])
            ok = np.concatenate([b for _, b in srcs]) & (dist[c] < 0)
            c, s = c[ok], s[ok]
            c, first = np.unique(c, return_index=True)
            dist[c] = d
            parent[c] = s[first]
            frontier = c
        return dist.reshape(nx, ny), parent

    def path(self, parent: NDArray[np.int64], goal: tuple[int, int]) -> NDArray[np.float64]:
        """Cell centres (P, 2) from the BFS root to ``goal``."""
        idx = [goal[0] * self.ny + goal[1]]
        while parent[idx[-1]] >= 0:
            idx.append(int(parent[idx[-1]]))
        cells = np.asarray(idx[::-1], dtype=np.int64)
        return self.centre(*np.divmod(cells, self.ny))


def _point3(p: ArrayLike | None, name: str) -> NDArray[np.float64] | None:
    if p is None:
        return None
    a = np.asarray(p, dtype=np.float64).ravel()
    if a.shape not in ((2,), (3,)) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} == {p!r}, must be (x, y) or (x, y, z) in metres")
    return a


def _check_walk(step: float, noise: float, z_step: float, max_steps: int, tries: int) -> None:
    for name, v in (("step", step), ("noise", noise), ("z_step", z_step)):
        if not (math.isfinite(v) and v >= 0) or (name == "step" and v <= 0):
            raise ValueError(f"{name} == {v!r}, must be {'> 0' if name == 'step' else '>= 0'}")
    if not (isinstance(max_steps, int) and max_steps >= 1):
        raise ValueError(f"max_steps == {max_steps!r}, must be an integer >= 1")
    if not (isinstance(tries, int) and tries >= 1):
        raise ValueError(f"tries == {tries!r}, must be an integer >= 1")


def _plan(
    grid: WalkGrid, rng: np.random.Generator, *, dim: int, zr: tuple[float, float], step: float,
    start: NDArray[np.float64] | None, goal: NDArray[np.float64] | None,
    min_length: float | None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Start (3,), goal (3,) and the grid polyline (P, 2) between them (see the module doc)."""
    s0, g0 = start, goal

    def with_z(xy: NDArray[np.float64], given: NDArray[np.float64] | None) -> NDArray[np.float64]:
        if given is not None and given.shape == (3,) and dim == 3:
            return np.array([xy[0], xy[1], float(np.clip(given[2], *zr))])
        zz = zr[0] if dim == 2 else rng.uniform(*zr)
        return np.array([xy[0], xy[1], zz])

    want = (4 * step if min_length is None else float(min_length)) / grid.res

    def jittered(cell: tuple[int, int]) -> NDArray[np.float64]:
        """A point in ``cell``, in plain sight of the cell centre."""
        c = grid.centre(np.array(cell[0]), np.array(cell[1]))
        p = with_z(c + rng.uniform(-0.4, 0.4, 2) * grid.res, None)
        centre = np.array([c[0], c[1], p[2]])
        return p if grid.free(p[None], centre[None])[0] else centre

    def pick(dist: NDArray[np.int64]) -> tuple[int, int]:
        """A reachable cell, at least ``want`` grid steps away when there is one."""
        flat = dist.ravel()
        far = np.flatnonzero(flat >= want)
        pool = far if far.size else np.flatnonzero(flat >= 0)
        i, j = np.divmod(pool[rng.integers(pool.size)], grid.ny)
        return int(i), int(j)

    if g0 is not None:
        # BFS from the goal (cached on the grid): many walks to one goal are cheap.
        gcell = grid.cell_of(g0)
        gp = with_z(g0[:2], g0)
        dist, parent = grid.tree(gcell)
        if s0 is None:
            cell = pick(dist)
            sp = jittered(cell)
        else:
            cell = grid.cell_of(s0)
            if dist[cell] < 0:
                raise ValueError(f"goal == {tuple(g0.tolist())!r} is not reachable from the start")
            sp = with_z(s0[:2], s0)
        centres = grid.path(parent, cell)[::-1]
    else:
        if s0 is None:
            cell = (int(rng.integers(grid.nx)), int(rng.integers(grid.ny)))
            sp = jittered(cell)
        else:
            cell = grid.cell_of(s0)
            sp = with_z(s0[:2], s0)
        dist, parent = grid.reachable(cell)
        gcell = pick(dist)
        gp = jittered(gcell)
        centres = grid.path(parent, gcell)
    # The ends must see their cell centres (a wall may cut through a cell).
    z_s, z_g = sp[2], gp[2]
    if not grid.free(sp[None], np.array([[*centres[0], z_s]]))[0]:
        sp = np.array([*centres[0], z_s])
    if not grid.free(gp[None], np.array([[*centres[-1], z_g]]))[0]:
        gp = np.array([*centres[-1], z_g])
    return sp, gp, np.vstack([sp[:2], centres, gp[:2]])


def _toward(frm: NDArray[np.float64], to: NDArray[np.float64], step: float) -> NDArray[np.float64]:
    """At most ``step`` (horizontally) from ``frm`` along the line to ``to`` (rows)."""
    v = to[..., :2] - frm[..., :2]
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    f = np.minimum(1.0, step / np.maximum(n, 1e-12))
    out: NDArray[np.float64] = frm + f * (to - frm)
    return out


def _z_candidates(rng: np.random.Generator, za: NDArray[np.float64], shape: tuple[int, ...],
                  z_step: float, zr: tuple[float, float]) -> NDArray[np.float64]:
    """3D: heights after one step, a Gaussian step reflected at the storey bounds."""
    cz = za + rng.standard_normal(shape) * z_step
    cz = np.where(cz < zr[0], 2 * zr[0] - cz, cz)
    out: NDArray[np.float64] = np.clip(np.where(cz > zr[1], 2 * zr[1] - cz, cz), *zr)
    return out


def random_walk(
    lay: Layout,
    rng: np.random.Generator,
    *,
    step: float = 2.0,
    dim: int = 2,
    start: ArrayLike | None = None,
    goal: ArrayLike | None = None,
    z: float | None = None,
    level: int = 0,
    noise: float = 0.25,
    z_step: float = 0.3,
    min_length: float | None = None,
    max_steps: int = 10_000,
    resolution: float | None = None,
    grid: WalkGrid | None = None,
    tries: int = 6,
) -> NDArray[np.float64]:
    """Waypoints (T, 3) of a random walk from ``start`` to ``goal`` (random when None).

    ``step`` m (horizontal) per waypoint, shorter only at the goal and where the
    walker has to hug the grid path round a corner; ``noise`` is the sideways
    spread as a fraction of ``step``; ``z_step`` the height change sd (m) per
    step in 3D. ``min_length`` (default 4 steps) is the shortest grid path
    accepted for a random goal when the reachable area allows it. A given
    ``goal`` the start cannot reach raises ``ValueError``. The walk is the one
    :func:`random_walks` steps (``_walk``), for one walker.
    """
    _check_walk(step, noise, z_step, max_steps, tries)
    zr = rx_height_range(lay, dim=dim, level=level, z=z)
    if grid is None:
        grid = WalkGrid(lay, z_range=zr, resolution=resolution)
    plan = _plan(grid, rng, dim=dim, zr=zr, step=step, start=_point3(start, "start"),
                 goal=_point3(goal, "goal"), min_length=min_length)
    return _walk(lay, grid, rng, [plan], _WalkParams(dim, zr, step, noise, z_step, max_steps, tries))[0]


def random_walks(
    lay: Layout,
    n: int,
    rng: np.random.Generator,
    *,
    step: float = 2.0,
    dim: int = 2,
    goals: ArrayLike | None = None,
    z: float | None = None,
    level: int = 0,
    noise: float = 0.25,
    z_step: float = 0.3,
    min_length: float | None = None,
    max_steps: int = 10_000,
    grid: WalkGrid | None = None,
    tries: int = 6,
) -> list[NDArray[np.float64]]:
    """``n`` random walks at once (a list of (T_i, 3) waypoint arrays), stepped in lockstep.

    The walk of ``random_walk`` (random starts; goals drawn from ``goals``
    (G, 3) when given, else random), with every walker's step tested in one
    vectorised call: much faster for datasets. The same code steps both; the
    draws differ (all plans are drawn first, then each step's noise for every
    walker at once), so this is not draw-for-draw ``random_walk`` run n times.
    """
    _check_walk(step, noise, z_step, max_steps, tries)
    if not (isinstance(n, int | np.integer) and n >= 0):
        raise ValueError(f"n == {n!r}, must be an integer >= 0")
    zr = rx_height_range(lay, dim=dim, level=level, z=z)
    if grid is None:
        grid = WalkGrid(lay, z_range=zr)
    g = None if goals is None else np.atleast_2d(np.asarray(goals, dtype=np.float64))
    plans = [_plan(grid, rng, dim=dim, zr=zr, step=step, start=None,
                   goal=None if g is None else g[int(rng.integers(len(g)))],
                   min_length=min_length) for _ in range(int(n))]
    if not plans:
        return []
    return _walk(lay, grid, rng, plans, _WalkParams(dim, zr, step, noise, z_step, max_steps, tries))


@dataclass(frozen=True)
class _WalkParams:
    dim: int
    zr: tuple[float, float]
    step: float
    noise: float
    z_step: float
    max_steps: int
    tries: int


class _Polylines:
    """Every walker's polyline end to end, and the point ``s`` metres along walker ``i``'s.

    Walker i's cumulative lengths are shifted by ``i * big`` so that one
    searchsorted finds each walker's segment.
    """

    def __init__(self, polys: list[NDArray[np.float64]]) -> None:
        self.sizes = np.array([len(p) for p in polys])
        self.first = np.concatenate([[0], np.cumsum(self.sizes)[:-1]])
        self.poly = np.vstack(polys)
        cums = [np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
                for p in polys]
        self.total = np.array([c[-1] for c in cums])
        self.big = 2.0 * float(self.total.max()) + 10.0
        self.key = np.concatenate([c + i * self.big for i, c in enumerate(cums)])
        self.cum_all = np.concatenate(cums)
        self.seg_all = np.append(np.linalg.norm(np.diff(self.poly, axis=0), axis=1), 0.0)

    def at(self, idx: NDArray[np.int64], s: NDArray[np.float64]) -> NDArray[np.float64]:
        """(m, 2): the point ``s[j]`` metres along walker ``idx[j]``'s polyline (clamped to it)."""
        k = np.searchsorted(self.key, s + idx * self.big, side="right") - 1
        k = np.clip(k, self.first[idx], self.first[idx] + self.sizes[idx] - 2)
        seg = self.seg_all[k]
        f = np.where(seg > 0, (s - self.cum_all[k]) / np.maximum(seg, 1e-300), 0.0)
        f = np.clip(f, 0.0, 1.0)[:, None]
        out: NDArray[np.float64] = self.poly[k] + f * (self.poly[k + 1] - self.poly[k])
        return out

    def cum(self, i: int) -> NDArray[np.float64]:
        """Walker ``i``'s cumulative lengths at its polyline's vertices."""
        lo = int(self.first[i])
        out: NDArray[np.float64] = self.cum_all[lo:lo + int(self.sizes[i])]
        return out


def _walk(lay: Layout, grid: WalkGrid, rng: np.random.Generator,
          plans: list[tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]],
          prm: _WalkParams) -> list[NDArray[np.float64]]:
    """Step every planned walker (start, goal, polyline) to its goal, in lockstep (module doc).

    Invariant: a walker is in plain sight of its anchor on the polyline, so moving back
    toward the anchor is always possible; any part of a free step is free.
    """
    lines = _Polylines([p[2] for p in plans])
    goal_pts = np.array([p[1] for p in plans])
    pos = np.array([p[0] for p in plans])
    s = np.zeros(len(plans))
    paths: list[list[NDArray[np.float64]]] = [[q.copy()] for q in pos]
    active = np.arange(len(plans))
    while active.size:
        a = active[~_finished(active, s, pos, goal_pts, lines.total, paths, prm.max_steps)]
        if not a.size:
            break
        s_next = np.minimum(s[a] + prm.step, lines.total[a])
        anchor = lines.at(a, s_next)                                        # (m, 2)
        last = s_next >= lines.total[a] - 1e-9
        frm, cand = _candidates(lay, rng, pos[a], anchor, last, goal_pts[a], prm)
        ok = _free_candidates(grid, frm, anchor, cand)
        has = ok.any(axis=1)
        pick = np.argmax(ok, axis=1)
        win = a[has]
        pos[win] = cand[np.flatnonzero(has), pick[has]]
        s[win] = s_next[has]
        for j in np.flatnonzero(~has):                  # rare: no noisy step is free
            i = int(a[j])

            def at_i(x: float, i: int = i) -> NDArray[np.float64]:
                return lines.at(np.array([i]), np.array([x]))[0]

            pos[i], s[i] = _fallback(grid, pos[i].copy(), float(s[i]), float(s_next[j]), lines.cum(i),
                                     at_i, prm.step)
        for i in a:
            paths[i].append(pos[i].copy())
        active = a
    return [np.asarray(p_) for p_ in paths]


def _finished(a: NDArray[np.int64], s: NDArray[np.float64], pos: NDArray[np.float64],
              goal_pts: NDArray[np.float64], total: NDArray[np.float64],
              paths: list[list[NDArray[np.float64]]], max_steps: int) -> NDArray[np.bool_]:
    """(m,) True for walkers ``a`` standing on their goal at the polyline's end, or out of steps."""
    done = (s[a] >= total[a] - 1e-9) & (np.linalg.norm(pos[a, :2] - goal_pts[a, :2], axis=1) <= 1e-9)
    done |= np.array([len(paths[i]) > max_steps for i in a])
    out: NDArray[np.bool_] = done
    return out


def _candidates(lay: Layout, rng: np.random.Generator, pos: NDArray[np.float64], anchor: NDArray[np.float64],
                last: NDArray[np.bool_], goal: NDArray[np.float64], prm: _WalkParams,
                ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(from, candidates), each (m, tries, 3): ``tries`` noisy steps toward each anchor, the noise
    shrinking with the try (none on the last step: the walk ends on the goal)."""
    m, tries = pos.shape[0], prm.tries
    scales = prm.noise * prm.step * (1.0 - np.arange(tries) / tries)
    off = rng.standard_normal((m, tries, 2)) * scales[None, :, None]
    off[last] = 0.0
    tgt = anchor[:, None, :] + off
    (bx0, by0), (bx1, by1) = lay.bbox
    tgt[..., 0] = np.clip(tgt[..., 0], bx0, bx1)
    tgt[..., 1] = np.clip(tgt[..., 1], by0, by1)
    if prm.dim == 3:
        cz = _z_candidates(rng, pos[:, 2:3], (m, tries), prm.z_step, prm.zr)
        near = last & (np.linalg.norm(pos[:, :2] - goal[:, :2], axis=1) <= prm.step)
        cz[near] = goal[near, 2:3]
    else:
        cz = np.full((m, tries), prm.zr[0])
    frm = np.repeat(pos[:, None, :], tries, axis=1)
    return frm, _toward(frm, np.concatenate([tgt, cz[..., None]], axis=2), prm.step)


def _free_candidates(grid: WalkGrid, frm: NDArray[np.float64], anchor: NDArray[np.float64],
                     cand: NDArray[np.float64]) -> NDArray[np.bool_]:
    """(m, tries) True where the step from ``frm`` is free and the anchor stays in sight."""
    m, tries = cand.shape[:2]
    anc3 = np.concatenate([np.repeat(anchor[:, None, :], tries, axis=1), cand[..., 2:3]], axis=2)
    p_all = np.concatenate([frm.reshape(-1, 3), anc3.reshape(-1, 3)])
    q_all = np.concatenate([cand.reshape(-1, 3), cand.reshape(-1, 3)])
    ok = grid.free(p_all, q_all).reshape(2, m, tries)
    out: NDArray[np.bool_] = ok[0] & ok[1]
    return out


def _fallback(grid: WalkGrid, pos: NDArray[np.float64], s: float, s_next: float,
              cum: NDArray[np.float64], at: Callable[[float], NDArray[np.float64]], step: float
              ) -> tuple[NDArray[np.float64], float]:
    """No noisy step is free: go to the farthest polyline vertex or point ahead in plain
    sight, or else back toward the anchor ``at(s)`` (in sight by the invariant)."""
    za = pos[2]
    ahead = [s_next] + [float(c) for c in cum[::-1] if s < c < s_next]
    pts = np.array([[*at(x), za] for x in ahead])
    vis = grid.free(np.repeat(pos[None], len(ahead), 0), pts)
    if vis.any():
        k = int(np.argmax(vis))
        return _toward(pos, pts[k], step), ahead[k]
    return _toward(pos, np.array([*at(s), za]), step), s


def random_positions(
    lay: Layout, n: int, rng: np.random.Generator, *, dim: int = 2, z: float | None = None,
    levels: Sequence[int] | None = None,
) -> NDArray[np.float64]:
    """``n`` receivers (n, 3) uniform over the plan; 2D at a fixed height, 3D within a storey.

    ``levels`` picks storeys (default: the first in 2D, all in 3D).
    """
    if not (isinstance(n, int | np.integer) and n >= 0):
        raise ValueError(f"n == {n!r}, must be an integer >= 0")
    lv = list(levels) if levels is not None else ([0] if dim == 2 else
                                                  list(range(lay.levels.shape[0])))
    (x0, y0), (x1, y1) = lay.bbox
    xy = rng.uniform([x0, y0], [x1, y1], size=(n, 2))
    which = np.asarray(lv)[rng.integers(len(lv), size=n)]
    zz = np.empty(n)
    for lvl in set(which.tolist()):
        m = which == lvl
        lo, hi = rx_height_range(lay, dim=dim, level=int(lvl), z=z)
        zz[m] = lo if dim == 2 else rng.uniform(lo, hi, int(m.sum()))
    return np.column_stack([xy, zz])
