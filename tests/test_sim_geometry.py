"""Exact wall crossings against a brute-force per-wall loop; doors, floors, walking."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from deeplocnet.sim.geometry import (
    crossing_counts,
    floors_crossed,
    los_exact,
    ray_wall_hits,
    segment_blocked,
)
from deeplocnet.sim.layout import Layout, load_layout
from deeplocnet.sim.propagation import Propagator
from deeplocnet.sim.trajectory import random_positions


def _orient(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    return float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))


def brute_force_count(lay: Layout, p: np.ndarray, q: np.ndarray) -> int:
    """Per wall: proper 2D intersection by orientation signs, then the height where the ray
    meets the wall's line (by similar triangles) against the wall's z span."""
    n = 0
    for k in range(lay.n_walls):
        if lay.is_opening[k]:
            continue
        a, b = lay.seg_xy[k]
        o1, o2 = _orient(p, q, a), _orient(p, q, b)
        o3, o4 = _orient(a, b, p), _orient(a, b, q)
        if not (o1 * o2 <= 0 and o3 * o4 < 0):     # the ray's ends strictly on both sides
            continue
        frac = abs(o3) / (abs(o3) + abs(o4))       # where along p -> q the wall line is met
        z = p[2] + frac * (q[2] - p[2])
        if lay.seg_z[k, 0] <= z <= lay.seg_z[k, 1]:
            n += 1
    return n


@pytest.mark.parametrize("name", ["TA-Office", "11Dbibli", "defstr", "TC1_METIS", "homeK_vf"])
def test_crossings_match_brute_force(shared_data: Path, name: str) -> None:
    d = shared_data / "layouts"
    lay = load_layout(d / f"{name}.lay", d / f"{name}.ini")
    rng = np.random.default_rng(7)
    rx = random_positions(lay, 150, rng, dim=3)
    fast = crossing_counts(lay, rx, lay.ap_pos)
    slow = np.array([[brute_force_count(lay, r, a) for a in lay.ap_pos] for r in rx])
    np.testing.assert_array_equal(fast, slow)
    # The propagator's own kernel agrees too, and so does the paired form.
    np.testing.assert_array_equal(Propagator(lay).links(rx).n_walls, slow)
    paired = crossing_counts(lay, rx, np.repeat(lay.ap_pos[:1], len(rx), 0), pairwise=False)
    np.testing.assert_array_equal(paired, slow[:, 0])


def test_single_wall_cases() -> None:
    seg = np.array([[[0.0, -1.0], [0.0, 1.0]]])
    z = np.array([[0.0, 2.0]])
    h = ray_wall_hits(np.array([[-1, 0, 1.0], [-1, 0, 3.0], [-1, 0, 1], [-1, 0, 1], [0, 0, 1]]),
                      np.array([[1, 0, 1.0], [1, 0, 3.0], [-0.5, 0, 1], [1, 5, 1], [1, 0, 1]]),
                      seg, z)[:, 0]
    # through; above the wall; stops short; passes beside the end; starts on the wall
    assert h.tolist() == [True, False, False, False, False]
    # A sloped ray that is above the wall where it crosses it.
    assert not ray_wall_hits(np.array([-1, 0, 1.0]), np.array([1, 0, 4.0]), seg, z)[0]
    assert ray_wall_hits(np.array([-1, 0, 1.0]), np.array([1, 0, 2.9]), seg, z)[0]


def test_ray_through_door_opening_is_los(shared_data: Path) -> None:
    d = shared_data / "layouts"
    lay = load_layout(d / "defstr.lay", d / "defstr.ini")
    # defstr: a wooden door at x = 5, y 3..4, with an AIR gap at z 2.7..2.8.
    p_gap = np.array([[3.0, 3.5, 2.75]])
    q_gap = np.array([[7.0, 3.5, 2.75]])
    assert los_exact(lay, p_gap, q_gap)[0, 0]
    assert not los_exact(lay, p_gap - [0, 0, 1.5], q_gap - [0, 0, 1.5])[0, 0]   # the wood
    assert not los_exact(lay, [[3.0, 1.0, 1.2]], [[7.0, 1.0, 1.2]])[0, 0]      # the brick wall


def test_ray_through_air_gap_is_los(tmp_path: Path, shared_data: Path) -> None:
    from test_sim_layout import write_small

    for db in ("slabDB.ini", "matDB.ini"):
        (tmp_path / db).write_text((shared_data / "layouts" / db).read_text())
    lay = load_layout(*write_small(tmp_path))
    a = np.array([[2.0, 3.0, 1.2], [2.0, 1.0, 1.2]])
    b = np.array([[8.0, 3.0, 1.2], [8.0, 1.0, 1.2]])
    assert los_exact(lay, a, b, pairwise=False).tolist() == [True, False]
    assert crossing_counts(lay, a, b, pairwise=False).tolist() == [0, 1]
    assert crossing_counts(lay, a, b, pairwise=False, include_openings=True).tolist() == [1, 1]
    # Walking: the gap is passable, the partition is not.
    assert segment_blocked(lay, a, b).tolist() == [False, True]


def test_floors_between_levels(shared_data: Path) -> None:
    d = shared_data / "layouts"
    lay = load_layout(d / "11Dbibli.lay", d / "11Dbibli.ini")
    assert floors_crossed(lay, np.array([1.0, 1.0, 4.0]), np.array([2.0, 5.0, 6.0])).tolist() \
        == [0, 1, 0]
    a, b = np.array([[3.0, 2.0, 1.2]]), np.array([[3.0, 2.0, 5.0]])
    assert not los_exact(lay, a, b)[0, 0]
    links = Propagator(lay).links(np.vstack([a, b]))
    assert links.n_floors[:, 0].tolist() == [0, 1]
    assert segment_blocked(lay, a, b)[0]
