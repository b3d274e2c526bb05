"""The floor map in the filters: hard walls no live particle ends across, soft penalties, map
bounds and the stratified start, recovery over free cells, and the start that keeps its
hypotheses (two symmetric corridors)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from deeplocnet.runtime import FastSLAM, ParticleFilter
from deeplocnet.runtime.floormap import FloorMap

RES = 0.2


def raster(w: float, h: float, rooms: list[tuple[float, float, float, float]]) -> NDArray[np.bool_]:
    """Occupied everywhere but the given free boxes (x0, x1, y0, y1), metres."""
    occ = np.ones((round(h / RES), round(w / RES)), dtype=bool)
    for x0, x1, y0, y1 in rooms:
        occ[round(y0 / RES):round(y1 / RES), round(x0 / RES):round(x1 / RES)] = False
    return occ


def two_rooms() -> FloorMap:
    """20 m x 10 m, a full-height wall at x in [10, 10.2): two rooms, no door."""
    return FloorMap(raster(20, 10, [(0.4, 10.0, 0.4, 9.6), (10.2, 19.6, 0.4, 9.6)]), resolution=RES,
                    origin=(0.0, 0.0))


@pytest.mark.parametrize("cls", [ParticleFilter, FastSLAM])
def test_hard_wall_no_live_particle_ever_ends_across(cls: type[ParticleFilter]) -> None:
    fm = two_rooms()
    aps = np.array([[2.0, 2.0], [8.0, 8.0], [15.0, 5.0]])
    f = cls(aps, n_particles=1500, floor_map=fm, wall_penalty=math.inf, initial_position=[8.5, 5.0],
            initial_std=0.3, motion_std=0.4, seed=3, pose=True, heading_std=0.05)
    assert np.all(f.particles[:, 0] < 10.0)
    rng = np.random.default_rng(0)
    blocked_total = 0
    for t in range(150):
        # a random walk in the left room, every tenth step long enough to jump the wall
        f.predict([rng.uniform(-1.0, 1.0) if t % 10 else 2.5, rng.normal(0, 0.5)])
        blocked_total += int(f._blocked.sum())
        assert np.all(f.particles[:, 0] < 10.0), t          # every particle, not only the live ones
        assert np.all(np.isfinite(f.w)) and np.all(f.w > 0)
        if t % 7 == 0:
            f.update(np.array([-60.0, -55.0, np.nan]))
    assert blocked_total > 1000 and f.n_recoveries == 0
    assert f.estimate()[0][0] < 10.0


def test_soft_penalty_weighs_crossers_down_by_exp_penalty() -> None:
    fm = two_rooms()
    pf = ParticleFilter(np.array([[5.0, 5.0]]), n_particles=2000, floor_map=fm, wall_penalty=3.0,
                        initial_position=[9.6, 5.0], initial_std=0.2, motion_std=0.05,
                        resample_threshold=1e-9, seed=1)
    start = pf.particles.copy()
    pf.predict([0.8, 0.0])
    crossed = (pf.particles[:, 0] >= 10.0) | (start[:, 0] >= 10.0) | (pf.particles[:, 0] + 1e-9 >= 9.999)
    inside = pf._blocked
    assert inside.any() and (~inside).any()
    ratio = pf.w[inside].mean() / pf.w[~inside].mean()
    assert ratio == pytest.approx(math.exp(-3.0), rel=1e-9)
    assert crossed[inside].all()                           # only particles at or past the wall


def test_map_bounds_stratified_start_and_recovery_over_free_cells() -> None:
    fm = two_rooms()
    aps = np.array([[5.0, 5.0], [15.0, 5.0]])
    pf = ParticleFilter(aps, n_particles=4000, floor_map=fm, seed=2)
    np.testing.assert_allclose(pf.bounds, fm.bounds)
    occupied = np.empty(4000, dtype=bool)
    fm.occupied_at(np.ascontiguousarray(pf.particles[:, 0]), np.ascontiguousarray(pf.particles[:, 1]),
                   out=occupied)
    assert not occupied.any()
    left = float(np.mean(pf.particles[:, 0] < 10.0))
    assert left == pytest.approx(9.6 / 19.0, abs=0.01)      # stratified: to within a particle per cell
    pf.logw.fill(-np.inf)
    pf._recover()
    fm.occupied_at(np.ascontiguousarray(pf.particles[:, 0]), np.ascontiguousarray(pf.particles[:, 1]),
                   out=occupied)
    assert not occupied.any() and pf.n_recoveries == 1
    # 3D: the map's x, y, the z bound as without a map
    aps3 = np.array([[5.0, 5.0, 1.0], [15.0, 5.0, 7.0]])
    f3 = ParticleFilter(aps3, n_particles=100, floor_map=fm, sensing_range=4.0, seed=0)
    np.testing.assert_allclose(f3.bounds, [[*fm.bounds[0], -3.0], [*fm.bounds[1], 11.0]])
    assert pf.nbytes - ParticleFilter(aps, n_particles=4000, seed=2).nbytes >= fm.nbytes


# -- the start that keeps its hypotheses -------------------------------------------------------

CORRIDORS = FloorMap(raster(40, 12, [(1, 39, 1, 3), (1, 39, 9, 11)]), resolution=RES, origin=(0, 0))
# four APs on the centre line (every reading the same from both corridors), one in the upper
AP_SYM = np.array([[5, 6], [15, 6], [25, 6], [35, 6], [20, 10.5]], dtype=float)


def corridor_run(seed: int, **kw: Any) -> tuple[list[float], float]:
    """Six symmetric scans walking the upper corridor, then one that hears the upper AP.
    Returns the upper corridor's weight after each symmetric scan and after the decisive one."""
    rng = np.random.default_rng(100 + seed)
    pf = ParticleFilter(AP_SYM, n_particles=1000, likelihood="db", ref_dbm=-40.0, path_loss_exponent=2.0,
                        db_std=1.0, floor_map=CORRIDORS, motion_std=0.2, seed=seed, **kw)
    truth = np.array([8.0, 10.0])

    def scan(heard_upper: bool) -> NDArray[np.float64]:
        d = np.maximum(np.linalg.norm(AP_SYM - truth, axis=1), 1.0)
        r = -40 - 20 * np.log10(d) + rng.normal(0, 2.0, 5)   # noisier than the model says
        if not heard_upper:
            r[4] = np.nan
        return r

    shares = []
    for _ in range(6):
        for _ in range(2):
            truth = truth + [1.0, 0.0]
            pf.predict([1.0, 0.0])
        pf.update(scan(False))
        shares.append(float(pf.w[pf.particles[:, 1] > 6].sum()))
    pf.update(scan(True))
    return shares, float(pf.w[pf.particles[:, 1] > 6].sum())


def test_two_symmetric_corridors_keep_both_modes_until_a_reading_decides() -> None:
    """Measured over 20 seeds (a 1 dB model, 2 dB readings, 1000 particles, the default wall
    penalty): without tempering a mode fell below 20 % in 3 runs (worst 14 %), with the
    default (5 tempered scans, ESS >= 0.5 x the prior's) in none (worst 25 %); harder (0.5 dB
    model, 500 particles): 19 of 20 against 2 of 20, and the decisive scan then picked the
    wrong corridor in some untempered runs, in no tempered one."""
    for seed in range(6):
        shares, final = corridor_run(seed)
        assert min(shares) >= 0.2 and max(shares) <= 0.8, (seed, shares)
        assert final > 0.95, (seed, final)
    collapsed = [min(min(s), 1 - max(s)) < 0.2 for s, _ in (corridor_run(seed, temper_scans=0)
                                                          for seed in range(6))]
    assert any(collapsed)   # the case is hard enough that the untempered start loses a mode


def test_tempering_beta_and_its_defaults() -> None:
    pf = ParticleFilter(AP_SYM, n_particles=500, likelihood="db", floor_map=CORRIDORS, seed=0,
                        db_std=1.0)
    assert pf._temper_left == 5
    pf.update(np.array([-50.0, -55.0, -60.0, -65.0, np.nan]))
    assert 0.0 < pf.temper_beta < 1.0 and pf._temper_left == 4
    placed = ParticleFilter(AP_SYM, n_particles=500, floor_map=CORRIDORS, initial_position=[5, 2], seed=0)
    assert placed._temper_left == 0                          # a known start is not tempered
    plain = ParticleFilter(AP_SYM, n_particles=500, seed=0)
    assert plain._temper_left == 0                           # nor one without a map (as it always was)
    explicit = ParticleFilter(AP_SYM, n_particles=500, seed=0, temper_scans=2)
    assert explicit._temper_left == 2
    explicit.reset(initial_position=None)
    assert explicit._temper_left == 2


@pytest.mark.parametrize("kw, frag", [
    ({"floor_map": "map.yaml"}, "floor_map == 'map.yaml'"), ({"wall_penalty": 0.0}, "wall_penalty == 0.0"),
    ({"wall_penalty": math.nan}, "wall_penalty == nan"), ({"temper_scans": -1}, "temper_scans == -1"),
    ({"temper_ess": 0.0}, "temper_ess == 0.0"),
])
def test_map_bad_arguments(kw: dict[str, Any], frag: str) -> None:
    with pytest.raises(ValueError, match=frag):
        ParticleFilter(np.zeros((2, 2)), n_particles=5, **kw)
