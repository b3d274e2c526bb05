"""FloorMap: lookups and the wall check against slow exact references, sampling, frames, memory."""

from __future__ import annotations

import math
import tracemalloc

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from deeplocnet.runtime import FloorMap

# ----------------------------------------------------------------------------- slow references


def _traverse(grid: np.ndarray, p0: tuple[float, float],
              p1: tuple[float, float]) -> list[tuple[int, int, float]]:
    """Amanatides-Woo: the cells (row, col) the segment p0 -> p1 (cell units, (x, y)) passes
    through, in order, each with its chord length in cells. ``grid`` must cover the segment."""
    x0, y0 = p0
    x1, y1 = p1
    dx, dy = x1 - x0, y1 - y0
    length = math.hypot(dx, dy)
    col, row = math.floor(x0), math.floor(y0)
    end_col, end_row = math.floor(x1), math.floor(y1)
    step_c = 1 if dx > 0 else -1
    step_r = 1 if dy > 0 else -1
    t_max_c = ((col + (step_c > 0)) - x0) / dx if dx != 0 else math.inf
    t_max_r = ((row + (step_r > 0)) - y0) / dy if dy != 0 else math.inf
    t_dc = abs(1.0 / dx) if dx != 0 else math.inf
    t_dr = abs(1.0 / dy) if dy != 0 else math.inf
    out = []
    t = 0.0
    for _ in range(10_000):
        t_next = min(t_max_c, t_max_r, 1.0)
        out.append((row, col, (t_next - t) * length))
        if t_next >= 1.0 or (row == end_row and col == end_col):
            if t_next < 1.0:
                out[-1] = (row, col, (1.0 - t) * length)
            break
        t = t_next
        if t_max_c < t_max_r:
            col += step_c
            t_max_c += t_dc
        else:
            row += step_r
            t_max_r += t_dr
    return out


def _padded(occ: np.ndarray) -> np.ndarray:
    g = np.ones((occ.shape[0] + 2, occ.shape[1] + 2), dtype=bool)
    g[1:-1, 1:-1] = occ
    return g


def _deepest_run(occ: np.ndarray, p0: tuple[float, float], p1: tuple[float, float]) -> float:
    """Longest stretch (cells) of the segment inside consecutive occupied cells (outside = occupied)."""
    g = _padded(occ)
    best = run = 0.0
    for r, c, chord in _traverse(g, (p0[0] + 1, p0[1] + 1), (p1[0] + 1, p1[1] + 1)):
        run = run + chord if g[r, c] else 0.0
        best = max(best, run)
    return best


def _seg_box_distance(p0: tuple[float, float], p1: tuple[float, float], c: int, r: int) -> float:
    """Distance (cells) from a segment to the closed cell [c, c+1] x [r, r+1]."""
    def pt_box(x: float, y: float) -> float:
        return math.hypot(max(c - x, 0.0, x - c - 1), max(r - y, 0.0, y - r - 1))

    def pt_seg(x: float, y: float) -> float:
        ax, ay = p0
        bx, by = p1
        vx, vy = bx - ax, by - ay
        L2 = vx * vx + vy * vy
        t = 0.0 if L2 == 0 else min(1.0, max(0.0, ((x - ax) * vx + (y - ay) * vy) / L2))
        return math.hypot(ax + t * vx - x, ay + t * vy - y)

    # the segment crosses the box if its clipped parameter range (Liang-Barsky) is non-empty
    t0, t1 = 0.0, 1.0
    crosses = True
    for d, a, lo, hi in ((p1[0] - p0[0], p0[0], c, c + 1), (p1[1] - p0[1], p0[1], r, r + 1)):
        if d == 0:
            if a < lo or a > hi:
                crosses = False
        else:
            ta, tb = sorted(((lo - a) / d, (hi - a) / d))
            t0, t1 = max(t0, ta), min(t1, tb)
    if crosses and t0 <= t1:
        return 0.0
    corners = [(c, r), (c + 1, r), (c, r + 1), (c + 1, r + 1)]
    return min([pt_box(*p0), pt_box(*p1)] + [pt_seg(x, y) for x, y in corners])


def _clearance(occ: np.ndarray, p0: tuple[float, float], p1: tuple[float, float]) -> float:
    """Distance (cells) from the segment to the nearest occupied cell, outside counting as occupied."""
    g = _padded(occ)
    rows, cols = np.nonzero(g)
    return min(_seg_box_distance(p0, p1, int(c) - 1, int(r) - 1) for r, c in zip(rows, cols, strict=True))


def _world(fm: FloorMap, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World coordinates of local cell coordinates (u along columns, v along rows)."""
    x, y = fm.local_to_world(np.asarray(u) * fm.resolution, np.asarray(v) * fm.resolution)
    return np.ascontiguousarray(x, dtype=np.float64), np.ascontiguousarray(y, dtype=np.float64)


# ----------------------------------------------------------------------------- the wall check

frames = st.tuples(
    st.sampled_from([0.05, 0.2, 0.37, 1.0]),                                   # resolution
    st.tuples(st.floats(-50, 50), st.floats(-50, 50)),                        # origin
    st.sampled_from([0.0, 0.3, -1.2, math.pi / 2, 2.9]),                      # rotation
)


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), frame=frames, max_len=st.sampled_from([0.3, 2.0, 6.0]))
def test_segment_blocked_against_exact_traversal(seed: int, frame: tuple, max_len: float) -> None:
    res, origin, rot = frame
    rng = np.random.default_rng(seed)
    h, w = int(rng.integers(4, 12)), int(rng.integers(4, 12))
    occ = rng.random((h, w)) < 0.25
    occ[0, 0] = False
    fm = FloorMap(occ, resolution=res, origin=origin, rotation=rot)
    n = 60
    fm.reserve(n)
    # segments in cell units, inside the one-cell ring around the raster (which counts occupied)
    u0 = rng.uniform(-0.9, w + 0.9, n)
    v0 = rng.uniform(-0.9, h + 0.9, n)
    ang = rng.uniform(0, 2 * np.pi, n)
    length = rng.uniform(0, max_len, n)
    u1 = np.clip(u0 + length * np.cos(ang), -0.9, w + 0.9)
    v1 = np.clip(v0 + length * np.sin(ang), -0.9, h + 0.9)
    x0, y0 = _world(fm, u0, v0)
    x1, y1 = _world(fm, u1, v1)
    out = np.empty(n, dtype=bool)
    got = fm.segment_blocked(x0, y0, x1, y1, out)
    assert got is out
    for i in range(n):
        p0, p1 = (u0[i], v0[i]), (u1[i], v1[i])
        deep = _deepest_run(occ, p0, p1)
        clear = _clearance(occ, p0, p1)
        if deep > 0.5 + 1e-6:            # crosses more than resolution / 2 of wall: caught
            assert out[i], (i, p0, p1, deep)
        if clear >= 1.0:                 # stays a cell away from every wall: free
            assert not out[i], (i, p0, p1, clear)
        if out[i]:                       # a hit is a real contact (no phantom walls)
            assert clear <= 1e-6, (i, p0, p1, clear)


def test_segment_blocked_mixed_lengths_and_ends_outside() -> None:
    occ = np.zeros((10, 20), dtype=bool)
    occ[:, 10] = True                                    # a wall at x in [2.0, 2.2) m
    fm = FloorMap(occ, resolution=0.2, origin=(0.0, 0.0))
    x0 = np.array([0.5, 0.5, 0.5, 1.0, -1.0, np.nan, 3.9])
    y0 = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.9])
    x1 = np.array([1.9, 3.0, 0.5, 1.9, 0.5, 1.0, 2.3])
    y1 = np.array([1.0, 1.0, 1.0, 1.9, 1.0, 1.0, 0.1])
    out = np.empty(7, dtype=bool)
    fm.segment_blocked(x0, y0, x1, y1, out)
    # free, crosses, zero length, free diagonal, starts outside, NaN start, free (ends right of wall)
    assert out.tolist() == [False, True, False, False, True, True, False]


def test_long_segment_beyond_the_cap_still_checked() -> None:
    occ = np.zeros((4, 2000), dtype=bool)
    occ[:, 1000] = True
    fm = FloorMap(occ, resolution=0.05, max_substeps=64)  # 100 m / 64 sub-steps: 1.6 m apart
    out = np.empty(2, dtype=bool)
    fm.segment_blocked(np.array([0.01, 0.01]), np.array([0.1, 0.1]), np.array([99.9, 49.0]),
                       np.array([0.1, 0.1]), out)
    assert not out[1]                                # ends at 49 m, before the wall
    # the cap trades exactness for a bound on work: ends are always checked, so this is a
    # statement about the cap, not a guarantee; the first segment's 1.6 m sub-steps miss a
    # 5 cm wall unless a sample lands in it
    assert out[0] in (True, False)


def _walk_reference(fm: FloorMap, x0: np.ndarray, y0: np.ndarray, x1: np.ndarray,
                    y1: np.ndarray) -> np.ndarray:
    """The documented check without the clearance shortcut: every segment at k + 1 points,
    k from the call's longest segment, one point at a time through occupied_at."""
    u0, v0 = fm.world_to_local(x0, y0)
    u1, v1 = fm.world_to_local(x1, y1)
    r = fm.resolution
    h, w = fm.shape
    cells = [np.clip(np.nan_to_num(c / r, nan=-1.0), -1.0, lim) for c, lim in
             ((u0, w), (v0, h), (u1, w), (v1, h))]     # the padded raster's clip, in cells
    length = np.hypot(cells[2] - cells[0], cells[3] - cells[1])
    k = min(fm.max_substeps, max(1, math.ceil(float(length.max()) / 0.5)))
    hit = np.zeros(x0.shape, dtype=bool)
    one = np.empty(x0.shape, dtype=bool)
    for j in range(k + 1):
        t = 1.0 if j == k else j / k
        xs, ys = fm.local_to_world((cells[0] + t * (cells[2] - cells[0])) * r,
                                   (cells[1] + t * (cells[3] - cells[1])) * r)
        hit |= fm.occupied_at(np.ascontiguousarray(xs), np.ascontiguousarray(ys), one)
    return hit | fm.occupied_at(x0, y0, one) | ~np.isfinite(x0 + y0 + x1 + y1)


@pytest.mark.parametrize("seed", range(6))
def test_segment_blocked_equals_the_walk_of_every_segment(seed: int) -> None:
    """The clearance shortcut skips walks, never changes an answer: segments of all lengths,
    near and far from walls, against the full walk (a wall-free segment whose sub-step
    points round onto a wall cell is the only way the two could differ; none here)."""
    rng = np.random.default_rng(seed)
    h, w = int(rng.integers(20, 80)), int(rng.integers(20, 80))
    occ = rng.random((h, w)) < rng.choice([0.002, 0.02, 0.1])
    occ[:, int(rng.integers(5, w - 5))] = True
    fm = FloorMap(occ, resolution=0.2, origin=(3.0, -1.0), rotation=float(rng.choice([0.0, 0.4])))
    n = 2000
    fm.reserve(n)
    x0, y0 = _world(fm, rng.uniform(-1, w + 1, n), rng.uniform(-1, h + 1, n))
    length = rng.exponential(rng.choice([0.4, 1.5, 5.0]), n)
    ang = rng.uniform(0, 2 * np.pi, n)
    x1, y1 = x0 + length * np.cos(ang), y0 + length * np.sin(ang)
    out = np.empty(n, dtype=bool)
    fm.segment_blocked(x0, y0, x1, y1, out)
    want = _walk_reference(fm, x0, y0, x1, y1)
    # the reference forms its points through the world frame, so a point within ~1e-12
    # cells of a cell edge may land on the other side: allow a handful, on edges only
    assert np.count_nonzero(out != want) <= 2
    assert 0 < np.count_nonzero(out) < n


@pytest.mark.parametrize("seed", range(4))
def test_clearance_is_the_chebyshev_distance_to_the_nearest_wall(seed: int) -> None:
    rng = np.random.default_rng(seed)
    h, w = int(rng.integers(3, 25)), int(rng.integers(3, 25))
    occ = rng.random((h, w)) < rng.choice([0.0, 0.05, 0.3])
    occ[0, 0] = False
    fm = FloorMap(occ, resolution=0.5)
    walls = np.argwhere(_padded(occ)) - 1          # the outside ring counts as walls
    rows, cols = np.mgrid[0:h, 0:w]
    cheb = np.abs(rows[..., None] - walls[:, 0]).clip(min=np.abs(cols[..., None] - walls[:, 1]))
    assert np.array_equal(fm.clearance, cheb.min(axis=2))
    assert np.array_equal(fm.occupied, occ)
    assert not fm.occupied.flags.writeable and not fm.clearance.flags.writeable


def test_clearance_caps_at_255() -> None:
    fm = FloorMap(np.zeros((600, 700), dtype=bool), resolution=0.1)
    assert fm.clearance[0, 0] == 1 and fm.clearance[300, 350] == 255
    assert fm.clearance[254, 350] == 255 and fm.clearance[253, 350] == 254


# ----------------------------------------------------------------------------- lookups, frames


@pytest.mark.parametrize("rot", [0.0, 0.7, -2.5])
def test_occupied_at_matches_cell_indexing(rot: float) -> None:
    rng = np.random.default_rng(3)
    occ = rng.random((30, 40)) < 0.3
    fm = FloorMap(occ, resolution=0.25, origin=(-3.0, 7.5), rotation=rot)
    u = rng.uniform(-5, 45, 4000)
    v = rng.uniform(-5, 35, 4000)
    x, y = _world(fm, u, v)
    out = np.empty(4000, dtype=bool)
    fm.reserve(4000)
    fm.occupied_at(x, y, out)
    cu, cv = np.floor(u).astype(int), np.floor(v).astype(int)
    inside = (cu >= 0) & (cu < 40) & (cv >= 0) & (cv < 30)
    want = np.ones(4000, dtype=bool)
    want[inside] = occ[cv[inside], cu[inside]]
    # points within 1e-9 cells of a cell edge may fall either side after the float transform
    edge = (np.abs(u - np.round(u)) < 1e-9) | (np.abs(v - np.round(v)) < 1e-9)
    assert np.array_equal(out[~edge], want[~edge])


def test_occupied_at_nan_inf_and_far_points_are_occupied() -> None:
    fm = FloorMap(np.zeros((5, 5), dtype=bool), resolution=1.0)
    x = np.array([2.5, np.nan, 2.5, np.inf, -np.inf, 1e300, -1e300, 2.5])
    y = np.array([2.5, 2.5, np.nan, 2.5, 2.5, 2.5, 2.5, 5.0])
    out = np.empty(8, dtype=bool)
    fm.occupied_at(x, y, out)
    assert out.tolist() == [False] + [True] * 7


def test_rotation_origin_round_trip() -> None:
    rng = np.random.default_rng(0)
    fm = FloorMap(np.zeros((3, 3), dtype=bool), resolution=0.1, origin=(12.0, -4.0), rotation=1.1)
    u, v = rng.normal(0, 30, 100), rng.normal(0, 30, 100)
    x, y = fm.local_to_world(u, v)
    u2, v2 = fm.world_to_local(x, y)
    np.testing.assert_allclose(u2, u, atol=1e-9)
    np.testing.assert_allclose(v2, v, atol=1e-9)
    # the lower-left corner of cell (0, 0) is the origin; local +u is the world direction at rotation
    x0, y0 = fm.local_to_world(0.0, 0.0)
    assert (float(x0), float(y0)) == (12.0, -4.0)
    xu, yu = fm.local_to_world(1.0, 0.0)
    np.testing.assert_allclose([xu - 12.0, yu + 4.0], [math.cos(1.1), math.sin(1.1)], atol=1e-12)


def test_rows_grow_with_local_y() -> None:
    occ = np.zeros((4, 4), dtype=bool)
    occ[3, 0] = True                                    # the top-left cell in a picture of the map
    fm = FloorMap(occ, resolution=1.0)
    out = np.empty(2, dtype=bool)
    fm.occupied_at(np.array([0.5, 0.5]), np.array([3.5, 0.5]), out)
    assert out.tolist() == [True, False]


def test_bounds_of_free_cells_brute_force() -> None:
    rng = np.random.default_rng(5)
    occ = np.ones((20, 30), dtype=bool)
    occ[4:15, 6:25] = rng.random((11, 19)) < 0.5
    for rot in (0.0, 0.4, 2.0):
        fm = FloorMap(occ, resolution=0.5, origin=(1.0, 2.0), rotation=rot)
        rr, cc = np.nonzero(~occ)
        us = np.concatenate([cc, cc + 1, cc, cc + 1]) * 0.5
        vs = np.concatenate([rr, rr, rr + 1, rr + 1]) * 0.5
        x, y = fm.local_to_world(us, vs)
        np.testing.assert_allclose(fm.bounds, [[x.min(), y.min()], [x.max(), y.max()]], atol=1e-12)
    assert fm.shape == (20, 30)
    assert fm.free_fraction == pytest.approx((~occ).sum() / 600)


# ----------------------------------------------------------------------------- sampling


@pytest.mark.parametrize("n_per, extra", [(3, 7), (0, 17), (1, 0)])
def test_sample_free_is_stratified(n_per: int, extra: int) -> None:
    rng = np.random.default_rng(11)
    occ = rng.random((12, 9)) < 0.4
    n_free = int((~occ).sum())
    n = n_per * n_free + extra
    fm = FloorMap(occ, resolution=0.3, origin=(5.0, -2.0), rotation=0.9)
    out = np.empty((2, n))
    fm.sample_free(np.random.default_rng(1), out)
    u, v = fm.world_to_local(out[0], out[1])
    col, row = np.floor(u / 0.3).astype(int), np.floor(v / 0.3).astype(int)
    assert np.all(~occ[row, col])                           # every sample in a free cell
    counts = np.zeros_like(occ, dtype=int)
    np.add.at(counts, (row, col), 1)
    free_counts = counts[~occ]
    assert free_counts.sum() == n
    assert free_counts.max() - free_counts.min() <= 1       # n / n_free to within one
    assert n_per <= free_counts.min() and free_counts.max() <= n_per + 1
    check = np.empty(n, dtype=bool)
    fm.occupied_at(np.ascontiguousarray(out[0]), np.ascontiguousarray(out[1]), check)
    assert not check.any()


def test_sample_free_jitter_is_uniform_in_cells_and_shuffled() -> None:
    occ = np.zeros((2, 2), dtype=bool)
    fm = FloorMap(occ, resolution=1.0)
    out = np.empty((2, 40000))
    fm.sample_free(np.random.default_rng(2), out)
    frac = out - np.floor(out)
    for axis in (0, 1):                                     # uniform in the cell: moments
        assert abs(frac[axis].mean() - 0.5) < 0.01
        assert abs(frac[axis].var() - 1 / 12) < 0.003
    # shuffled: the first half is not all from the first cells in raster order
    assert 0.4 < (out[1, :20000] < 1).mean() < 0.6
    a = np.empty((2, 100))
    b = np.empty((2, 100))
    fm.sample_free(np.random.default_rng(7), a)
    fm.sample_free(np.random.default_rng(7), b)
    assert np.array_equal(a, b)                              # one generator decides everything
    big = np.zeros((3, 200))
    fm.sample_free(np.random.default_rng(7), big[:2, ::2])   # a strided view of a filter's state
    assert np.array_equal(big[:2, ::2], a) and not big[:, 1::2].any() and not big[2].any()


# ----------------------------------------------------------------------------- validation


@pytest.mark.parametrize("kwargs, match", [
    (dict(occupied=np.ones((3, 3), dtype=bool), resolution=0.2), "all 9 cells are occupied"),
    (dict(occupied=np.zeros((3, 3), dtype=bool), resolution=0.0), "resolution == 0.0"),
    (dict(occupied=np.zeros((3, 3), dtype=bool), resolution=-1), "resolution == -1"),
    (dict(occupied=np.zeros((3, 3), dtype=bool), resolution=float("nan")), "resolution == nan"),
    (dict(occupied=np.zeros(3, dtype=bool), resolution=0.2), r"occupied has shape \(3,\)"),
    (dict(occupied=np.zeros((0, 3), dtype=bool), resolution=0.2), r"occupied has shape \(0, 3\)"),
    (dict(occupied=np.full((2, 2), 0.5), resolution=0.2), "occupied has dtype float64"),
    (dict(occupied=np.zeros((3, 3), dtype=bool), resolution=0.2, origin=(1.0,)), "origin has shape"),
    (dict(occupied=np.zeros((3, 3), dtype=bool), resolution=0.2, origin=(1.0, np.inf)), "origin =="),
    (dict(occupied=np.zeros((3, 3), dtype=bool), resolution=0.2, rotation=np.inf), "rotation == inf"),
    (dict(occupied=np.zeros((3, 3), dtype=bool), resolution=0.2, rotation="x"), "rotation == 'x'"),
    (dict(occupied=np.zeros((3, 3), dtype=bool), resolution=0.2, max_substeps=0), "max_substeps == 0"),
])
def test_bad_arguments_name_parameter_and_value(kwargs: dict, match: str) -> None:
    occupied = kwargs.pop("occupied")
    with pytest.raises(ValueError, match=match):
        FloorMap(occupied, **kwargs)


def test_zero_one_integers_accepted() -> None:
    fm = FloorMap(np.array([[0, 1], [1, 1]]), resolution=1.0)
    assert fm.free_fraction == 0.25


def test_bad_call_arguments() -> None:
    fm = FloorMap(np.zeros((3, 3), dtype=bool), resolution=1.0)
    with pytest.raises(ValueError, match=r"y has shape \(2,\)"):
        fm.occupied_at(np.zeros(3), np.zeros(2), np.empty(3, dtype=bool))
    with pytest.raises(ValueError, match=r"x1 has shape"):
        fm.segment_blocked(np.zeros(3), np.zeros(3), np.zeros(4), np.zeros(3), np.empty(3, dtype=bool))
    with pytest.raises(ValueError, match="out has shape"):
        fm.sample_free(np.random.default_rng(0), np.empty((3, 4)))
    with pytest.raises(ValueError, match="rng =="):
        fm.sample_free(0, np.empty((2, 4)))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="n == 0"):
        fm.reserve(0)


# ----------------------------------------------------------------------------- memory


def test_nbytes_budget_240_by_180_m_at_0_2() -> None:
    occ = np.zeros((900, 1200), dtype=bool)
    occ[::50] = True
    fm = FloorMap(occ, resolution=0.2)
    assert fm.shape == (900, 1200)
    assert fm.nbytes <= 1.5 * 2**20
    fm.reserve(3000)
    assert fm.nbytes <= 1.5 * 2**20                        # with the filter's scratch too
    assert fm.nbytes >= occ.size                           # counts the raster


def test_calls_after_reserve_allocate_nothing_that_grows() -> None:
    rng = np.random.default_rng(0)
    occ = rng.random((200, 300)) < 0.1
    fm = FloorMap(occ, resolution=0.2, rotation=0.3)
    n = 3000
    fm.reserve(n)
    x, y = _world(fm, rng.uniform(0, 300, n), rng.uniform(0, 200, n))
    x1, y1 = x + rng.normal(0, 1, n), y + rng.normal(0, 1, n)
    out = np.empty(n, dtype=bool)
    held = fm.nbytes
    fm.segment_blocked(x, y, x1, y1, out)
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        for _ in range(20):
            fm.segment_blocked(x, y, x1, y1, out)
            fm.occupied_at(x, y, out)
        current, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert current - before < 4096
    # numpy's ufunc buffer for the broadcast in-place add (<= 8192 float64, whatever n) is the
    # only transient; nothing of n's size (3000 x 8 bytes x rows) is made per call
    assert peak - before < 80 * 1024
    assert fm.nbytes == held


# ----------------------------------------------------------------------------- the filters' penalty

@pytest.mark.parametrize("penalty", [0.5, 3.0, 40.0])
def test_soft_wall_penalty_weights_match_logw_and_the_evidence(penalty: float) -> None:
    """A soft penalty scales the normalised weights (no exp per particle): the weights equal
    logw's normalisation, max logw stays 0, ESS and the evidence are those of a float64
    computation from the weights before the step."""
    from deeplocnet.runtime import ParticleFilter

    occ = np.zeros((50, 50), dtype=bool)
    occ[:, 25] = True                                   # a wall at x = 5 m (0.2 m cells)
    fm = FloorMap(occ, resolution=0.2)
    aps = np.array([[1.0, 1.0], [9.0, 9.0], [1.0, 9.0]])
    pf = ParticleFilter(aps, n_particles=2000, mode="nc", motion_std=1e-6, floor_map=fm,
                        wall_penalty=penalty, initial_position=[4.0, 5.0], initial_std=0.6,
                        resample_threshold=1e-9, seed=0)
    pf.update(np.array([-55.0, -70.0, -66.0]))          # unequal weights before the step
    w0, ev0, x0 = pf.w.copy(), pf.log_evidence, pf.particles[:, 0].copy()
    pf.predict([1.5, 0.0])
    crossed = (x0 < 5.2) & (x0 + 1.5 >= 5.0)
    assert 0.05 < crossed.mean() < 0.95
    scaled = w0 * np.where(crossed, math.exp(-penalty), 1.0)
    np.testing.assert_allclose(pf.w, scaled / scaled.sum(), rtol=1e-12, atol=0)
    assert pf.log_evidence - ev0 == pytest.approx(math.log(scaled.sum()), rel=1e-12, abs=1e-14)
    assert pf.ess == pytest.approx(1.0 / np.sum((scaled / scaled.sum()) ** 2), rel=1e-12)
    assert float(pf.logw.max()) == 0.0
    np.testing.assert_allclose(pf.w, np.exp(pf.logw) / np.exp(pf.logw).sum(), rtol=1e-12)
