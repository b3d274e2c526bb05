"""LOS labels on a three-storey plan against an independent test, and the grid's end cells.

Issue 18: labels were only compared with the exact test on single-storey plans, so a label
that ignored floor plates passed; and no test put an AP on a wall, so a grid test that
counted the start cell (an AP on a wall blocking itself) passed. The reference here is a
slow per-pair loop written from the plan's description, not from sim/geometry.py: a ray
is NLOS when it properly crosses a blocking wall below the wall's top, or when its two
ends stand on different storeys (the floor plates cover the whole plan).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from deeplocnet.sim.geometry import los_exact
from deeplocnet.sim.labels import OccupancyGrid
from deeplocnet.sim.layout import Layout, load_layout
from deeplocnet.sim.propagation import Propagator
from deeplocnet.sim.simulate import simulate_pairs
from deeplocnet.sim.trajectory import random_positions

STOREYS = [(0.0, 3.0), (3.4, 6.4), (6.8, 9.8)]          # 40 cm floor plates between them

POINTS = """[points]
-1 = (0.0, 0.0)
-2 = (10.0, 0.0)
-3 = (10.0, 6.0)
-4 = (0.0, 6.0)
-5 = (5.0, 0.0)
-6 = (5.0, 2.5)
-7 = (5.0, 3.5)
-8 = (5.0, 6.0)
"""
ROOM = [("WALL", -1, -2), ("WALL", -2, -3), ("WALL", -3, -4), ("WALL", -4, -1),
        ("PARTITION", -5, -6), ("AIR", -6, -7), ("PARTITION", -7, -8)]   # a door gap at y 2.5..3.5
APS = [(2.0, 3.0, 1.5), (8.0, 1.0, 1.2), (8.0, 5.0, 4.9), (2.0, 1.0, 5.5), (7.0, 3.0, 8.3),
       (5.0, 1.2, 1.5)]                                  # the last one is mounted on the partition


def write_tower(tmp: Path, shared_data: Path) -> Layout:
    """The 10 x 6 m room of tests/test_sim_layout.py, stacked three storeys high."""
    for db in ("slabDB.ini", "matDB.ini"):
        (tmp / db).write_text((shared_data / "layouts" / db).read_text())
    segs = []
    for k, (z0, z1) in enumerate(STOREYS):
        for i, (slab, a, b) in enumerate(ROOM):
            segs.append(f"{k * len(ROOM) + i + 1} = {{'name': '{slab}', 'connect': [{a}, {b}], "
                        f"'z': ({z0}, {z1})}}")
    (tmp / "tower.lay").write_text("[info]\nformat = cart\ntype = indoor\n\n" + POINTS
                                   + "\n[segments]\n" + "\n".join(segs) + "\n")
    aps = [f"{i} = {{'name':'AP{i}','wstd':'ieee80211b','p':{p},'PtdBm':0,'chan':[11],'on':True}}"
           for i, p in enumerate(APS)]
    (tmp / "tower.ini").write_text("[layout]\nfilename = tower.lay\n\n[ap]\n" + "\n".join(aps) + "\n")
    lay = load_layout(tmp / "tower.lay", tmp / "tower.ini")
    np.testing.assert_allclose(lay.levels, STOREYS)     # the plan really has three storeys
    return lay


@pytest.fixture
def tower(tmp_path: Path, shared_data: Path) -> Layout:
    return write_tower(tmp_path, shared_data)


def storey(z: float) -> int:
    hits = [k for k, (z0, z1) in enumerate(STOREYS) if z0 <= z <= z1]
    assert len(hits) == 1, z                            # no point inside a floor plate
    return hits[0]


def crosses_wall(p: NDArray[np.float64], q: NDArray[np.float64], a: NDArray[np.float64],
                 b: NDArray[np.float64], z0: float, z1: float) -> bool:
    """p -> q properly crosses the vertical rectangle over a -> b at a height within [z0, z1]:
    solve p + t (q - p) = a + u (b - a) in the plan by Cramer's rule."""
    r, s, d = q[:2] - p[:2], b - a, a - p[:2]
    den = r[0] * s[1] - r[1] * s[0]
    if den == 0.0:
        return False
    t = (d[0] * s[1] - d[1] * s[0]) / den
    u = (d[0] * r[1] - d[1] * r[0]) / den
    if not (1e-9 < t < 1 - 1e-9 and 0.0 <= u <= 1.0):   # an end touching a wall is not a crossing
        return False
    return bool(z0 <= p[2] + t * (q[2] - p[2]) <= z1)


def reference_los(lay: Layout, p: NDArray[np.float64], q: NDArray[np.float64]) -> bool:
    if storey(float(p[2])) != storey(float(q[2])):
        return False
    return not any(crosses_wall(p, q, lay.seg_xy[w, 0], lay.seg_xy[w, 1], *lay.seg_z[w])
                   for w in range(lay.n_walls) if not lay.is_opening[w])


def test_exact_labels_see_the_floor_plates(tower: Layout) -> None:
    rx = random_positions(tower, 300, np.random.default_rng(1), dim=3)
    got = los_exact(tower, rx, tower.ap_pos)
    want = np.array([[reference_los(tower, r, a) for a in tower.ap_pos] for r in rx])
    np.testing.assert_array_equal(got, want)
    # the case a floor-blind label gets wrong is common here: other storey, no wall between
    other = np.array([[storey(r[2]) != storey(a[2]) for a in tower.ap_pos] for r in rx])
    no_wall = np.array([[reference_los(tower, np.r_[r[:2], a[2]], a) for a in tower.ap_pos] for r in rx])
    assert (other & no_wall).mean() > 0.2 and want.mean() > 0.1


def test_simulated_pairs_are_labelled_across_storeys(tower: Layout) -> None:
    """The dataset's labels (the propagator's links) on a three-storey plan, pair by pair."""
    pairs = simulate_pairs(tower, 3000, np.random.default_rng(2), dim=3)
    want = np.array([reference_los(tower, r, a) for r, a in zip(pairs.rx, pairs.ap, strict=True)])
    np.testing.assert_array_equal(pairs.los, want)
    across = np.array([storey(r[2]) != storey(a[2]) for r, a in zip(pairs.rx, pairs.ap, strict=True)])
    assert across.mean() > 0.2 and not pairs.los[across].any()
    links = Propagator(tower).links(pairs.rx[:200])
    np.testing.assert_array_equal(
        links.los[np.arange(200), pairs.ap_index[:200]], want[:200])


def test_voxel_grid_blocks_every_pair_across_a_floor(tower: Layout) -> None:
    rx = random_positions(tower, 200, np.random.default_rng(3), dim=3)
    grid = OccupancyGrid(tower, dim=3)
    got = grid.los(rx, tower.ap_pos)
    across = np.array([[storey(r[2]) != storey(a[2]) for a in tower.ap_pos] for r in rx])
    assert across.mean() > 0.3
    assert not got[across].any()
    # on one storey the voxel labels mostly agree with the reference (a coarse cell may not)
    want = np.array([[reference_los(tower, r, a) for a in tower.ap_pos] for r in rx])
    assert (got[~across] == want[~across]).mean() > 0.9


# -- the grid test must not count its end cells ------------------------------------------

@pytest.mark.parametrize("dim", [2, 3])
def test_an_ap_on_a_wall_does_not_block_itself(tower: Layout, dim: int) -> None:
    grid = OccupancyGrid(tower, resolution=0.25, dim=dim)
    on_wall = np.array([5.0, 1.2, 1.5])                  # APS[-1], on the partition
    assert grid.occ[grid.cells(on_wall)]                 # its cell is a wall cell
    right, left, through = [8.0, 1.2, 1.5], [2.0, 0.8, 1.5], [8.0, 0.8, 1.5]
    # from the wall into either room, nothing in between: LOS, whichever end the AP is
    assert grid.los_pairs([on_wall, on_wall], [right, left]).tolist() == [True, True]
    assert grid.los_pairs([right, left], [on_wall, on_wall]).tolist() == [True, True]
    assert los_exact(tower, [right, left], [on_wall]).ravel().tolist() == [True, True]
    # and a ray across the partition is still blocked on the grid
    assert grid.los_pairs([left], [through]).tolist() == [False]
    # the AP as the simulator sees it: every receiver of its room on its storey is LOS
    rx = np.column_stack([np.linspace(5.6, 9.4, 9), np.linspace(0.4, 5.6, 9), np.full(9, 1.5)])
    assert grid.los(rx, tower.ap_pos)[:, -1].all()
