"""Random walks: never through a wall, through doors, seeded, 2D and 3D."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from deeplocnet.sim.geometry import segment_blocked
from deeplocnet.sim.layout import load_layout, shared_layouts
from deeplocnet.sim.trajectory import WalkGrid, random_positions, random_walk, rx_height_range


@pytest.mark.parametrize("dim", [2, 3])
def test_walks_never_cross_a_blocking_wall(shared_data: Path, dim: int) -> None:
    rng = np.random.default_rng(dim)
    for lay_path, ini_path in shared_layouts(shared_data / "layouts"):
        lay = load_layout(lay_path, ini_path)
        grid = WalkGrid(lay, z_range=rx_height_range(lay, dim=dim))
        lo, hi = rx_height_range(lay, dim=dim)
        steps_all: list[np.ndarray] = []
        for _ in range(5):
            w = random_walk(lay, rng, dim=dim, grid=grid)
            assert w.ndim == 2 and w.shape[1] == 3 and len(w) >= 1
            if len(w) > 1:
                assert not segment_blocked(lay, w[:-1], w[1:]).any(), lay.name
                steps = np.linalg.norm(np.diff(w[:, :2], axis=0), axis=1)
                assert np.max(steps) <= 2.0 + 1e-9
                steps_all.append(steps)
            assert np.all((w[:, 2] >= lo - 1e-9) & (w[:, 2] <= hi + 1e-9))
            (x0, y0), (x1, y1) = lay.bbox
            e = 1e-9
            assert np.all((w[:, 0] >= x0 - e) & (w[:, 0] <= x1 + e))
            assert np.all((w[:, 1] >= y0 - e) & (w[:, 1] <= y1 + e))
        if steps_all and lay.name in ("TA-Office", "Luebbers", "TC2_METIS"):
            assert np.median(np.concatenate(steps_all)) == pytest.approx(2.0, abs=0.05)


def test_walk_through_office_doors_reaches_the_goal(shared_data: Path) -> None:
    d = shared_data / "layouts"
    lay = load_layout(d / "TA-Office.lay", d / "TA-Office.ini")
    rng = np.random.default_rng(0)
    start, goal = (2.5, 2.5), (24.0, 12.5)        # a south room to a north room, via doors
    w = random_walk(lay, rng, start=start, goal=goal, step=2.0)
    np.testing.assert_allclose(w[0, :2], start)
    np.testing.assert_allclose(w[-1, :2], goal)
    assert np.all(w[:, 2] == pytest.approx(1.2))
    assert not segment_blocked(lay, w[:-1], w[1:]).any()
    assert np.any((w[:, 1] > 5.0) & (w[:, 1] < 10.0))   # it went through the corridor
    # With the doors shut (treated as walls) the goal cannot be reached.
    shut = load_layout(d / "TA-Office.lay", d / "TA-Office.ini")
    shut.is_door[:] = False
    with pytest.raises(ValueError, match="not reachable"):
        random_walk(shut, rng, start=start, goal=goal)


def test_walk_is_seeded_and_3d_changes_height(shared_data: Path) -> None:
    d = shared_data / "layouts"
    lay = load_layout(d / "defstr.lay", d / "defstr.ini")
    a = random_walk(lay, np.random.default_rng(5), dim=3)
    b = random_walk(lay, np.random.default_rng(5), dim=3)
    np.testing.assert_array_equal(a, b)
    assert np.ptp(a[:, 2]) > 0
    lo, hi = lay.levels[0]
    assert np.all((a[:, 2] > lo) & (a[:, 2] < hi))


def test_positions_and_validation(shared_data: Path) -> None:
    d = shared_data / "layouts"
    lay = load_layout(d / "11Dbibli.lay", d / "11Dbibli.ini")
    rng = np.random.default_rng(1)
    p2 = random_positions(lay, 1000, rng, dim=2)
    assert np.all(p2[:, 2] == pytest.approx(1.2))
    p3 = random_positions(lay, 4000, rng, dim=3)
    in_level = [(p3[:, 2] > a) & (p3[:, 2] < b) for a, b in lay.levels]
    assert np.all(in_level[0] | in_level[1]) and in_level[1].mean() > 0.3   # both storeys
    with pytest.raises(ValueError, match="step == 0"):
        random_walk(lay, rng, step=0.0)
    with pytest.raises(ValueError, match="dim == 4"):
        random_walk(lay, rng, dim=4)


@pytest.mark.parametrize("dim", [2, 3])
def test_batched_walks_obey_the_same_rules(shared_data: Path, dim: int) -> None:
    from deeplocnet.sim.trajectory import random_walks

    rng = np.random.default_rng(10 + dim)
    for name in ("TA-Office", "TC1_METIS", "homeK_vf", "11Dbibli"):
        lay = load_layout(shared_data / "layouts" / f"{name}.lay",
                          shared_data / "layouts" / f"{name}.ini")
        grid = WalkGrid(lay, z_range=rx_height_range(lay, dim=dim))
        goals = random_positions(lay, 4, rng, dim=dim)
        walks = random_walks(lay, 60, rng, dim=dim, grid=grid, goals=goals)
        assert len(walks) == 60
        lo, hi = rx_height_range(lay, dim=dim)
        lengths = []
        for w in walks:
            assert w.ndim == 2 and w.shape[1] == 3
            if len(w) > 1:
                assert not segment_blocked(lay, w[:-1], w[1:]).any(), name
                steps = np.linalg.norm(np.diff(w[:, :2], axis=0), axis=1)
                assert steps.max() <= 2.0 + 1e-9
                lengths.append(steps)
            assert np.all((w[:, 2] >= lo - 1e-9) & (w[:, 2] <= hi + 1e-9))
        if name == "TA-Office":
            assert np.median(np.concatenate(lengths)) == pytest.approx(2.0, abs=0.05)
    a = random_walks(lay, 5, np.random.default_rng(1), dim=dim, grid=grid, goals=goals)
    b = random_walks(lay, 5, np.random.default_rng(1), dim=dim, grid=grid, goals=goals)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert random_walks(lay, 0, rng) == []


@pytest.mark.parametrize("dim", [2, 3])
def test_one_walker_in_lockstep_is_the_single_walk(shared_data: Path, dim: int) -> None:
    """One walk (issue 15): random_walks of one walker draws what random_walk draws, in order."""
    from deeplocnet.sim.trajectory import random_walks

    lay = load_layout(shared_data / "layouts" / "TA-Office.lay", shared_data / "layouts" / "TA-Office.ini")
    grid = WalkGrid(lay, z_range=rx_height_range(lay, dim=dim))
    for seed in range(3):
        (batch,) = random_walks(lay, 1, np.random.default_rng(seed), dim=dim, grid=grid)
        single = random_walk(lay, np.random.default_rng(seed), dim=dim, grid=grid)
        assert len(single) > 2
        np.testing.assert_array_equal(batch, single)
