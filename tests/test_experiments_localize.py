"""Simulated localisation trials: seeded accuracy bounds, pairing, presets, the grid runner."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from deeplocnet.experiments.grid import Cell, markdown_table, run_grid, summarise
from deeplocnet.experiments.localize import (
    LocalizeConfig,
    draw_trial,
    filter_extras,
    make_world,
    run_trial,
)
from deeplocnet.experiments.localize_models import ratio_rule_classifier
from deeplocnet.runtime import ParticleFilter
from deeplocnet.runtime.floormap import FloorMap


@pytest.fixture(scope="module")
def office(shared_data: Path) -> tuple[str, str]:
    d = shared_data / "layouts"
    return str(d / "TA-Office.lay"), str(d / "TA-Office.ini")


def test_seeded_short_run_is_accurate(office: tuple[str, str]) -> None:
    cfg = LocalizeConfig.from_preset("paper", algo="pf", mode="sc", dim=2, n_particles=500)
    world = make_world(*office, cfg)
    clf = ratio_rule_classifier()
    sc = [run_trial(world, cfg, trial=k, seed=3, classifier=clf).rmse_m for k in range(6)]
    nc = [run_trial(world, cfg.with_(mode="nc"), trial=k, seed=3, classifier=None).rmse_m
          for k in range(6)]
    # measured 0.97 m (SC) and 5.74 m (NC) on these six walks
    assert np.mean(sc) < 2.0
    assert np.mean(nc) > 1.8 * np.mean(sc)
    again = run_trial(world, cfg, trial=0, seed=3, classifier=clf).rmse_m
    assert again == pytest.approx(sc[0], rel=0, abs=0)      # seeded: bit-identical


def test_trials_are_paired_across_modes(office: tuple[str, str]) -> None:
    cfg = LocalizeConfig.from_preset("paper", dim=2, n_particles=100)
    world = make_world(*office, cfg)
    a = draw_trial(world, cfg.with_(algo="pf", mode="nc"), trial=4, seed=9)
    b = draw_trial(world, cfg.with_(algo="fastslam", mode="sc"), trial=4, seed=9)
    np.testing.assert_array_equal(a.path, b.path)
    np.testing.assert_array_equal(a.rssi, b.rssi)
    np.testing.assert_array_equal(a.odometry, b.odometry)
    c = draw_trial(world, cfg, trial=5, seed=9)
    assert not np.array_equal(a.path[:2], c.path[:2])
    # the paper's sensing range: nothing heard beyond 15 m
    d = np.linalg.norm(a.path[:, None, :2] - world.layout.ap_pos[None, :, :2], axis=2)
    assert np.all(np.isnan(a.rssi[d > 15.0]))
    lo, hi = cfg.measurement_std_range_m
    assert np.all((a.meas_std >= lo) & (a.meas_std <= hi))
    assert np.all(a.odo_std <= cfg.motion_std_max_m)


def test_fastslam_reports_ap_errors_and_realistic_preset(office: tuple[str, str]) -> None:
    cfg = LocalizeConfig.from_preset("realistic", algo="fastslam", mode="hc", dim=2, n_particles=300)
    assert not cfg.known_start and cfg.scan_every == 5
    world = make_world(*office, cfg)
    res = run_trial(world, cfg, trial=0, seed=2, classifier=ratio_rule_classifier())
    assert res.ap_error_prior_m is not None and 0.0 < res.ap_error_prior_m <= 0.8
    assert res.ap_error_final_m is not None and np.isfinite(res.ap_error_final_m)
    assert res.errors_m.shape == (res.truth.shape[0],)
    assert np.isfinite(res.crlb_m) and res.crlb_m > 0


def test_config_validation() -> None:
    with pytest.raises(ValueError, match="mode"):
        LocalizeConfig(mode="xx")
    with pytest.raises(ValueError, match="n_particles"):
        LocalizeConfig(n_particles=0)
    with pytest.raises(ValueError, match="preset"):
        LocalizeConfig.from_preset("fast")
    with pytest.raises(ValueError, match="measurement_std_range_m"):
        LocalizeConfig(measurement_std_range_m=(5.0, 1.0))
    with pytest.raises(ValueError, match="hc_nlos == 'keep'"):
        LocalizeConfig(hc_nlos="keep")


def test_grid_runner_two_processes_matches_one(office: tuple[str, str]) -> None:
    cfg = LocalizeConfig.from_preset("paper", n_particles=200)
    cells = [Cell(2, "pf", "nc"), Cell(2, "fastslam", "sc")]
    kw = dict(trials=3, seed=4, model="ratio-rule", progress=False)
    one = run_grid(*office, cfg, cells, jobs=1, **kw)
    two = run_grid(*office, cfg, cells, jobs=2, **kw)
    for key in one:
        assert [r["rmse_m"] for r in one[key]] == [r["rmse_m"] for r in two[key]]
    summary = summarise(two)
    assert set(summary) == {"2D PF-NC", "2D FS-SC"}
    assert summary["2D FS-SC"]["paper_rmse_m"] == pytest.approx(1.8169)
    assert "ap_error_m" in summary["2D FS-SC"] and "ap_error_m" not in summary["2D PF-NC"]
    table = markdown_table(summary, n_trials=3)
    assert "| 2D FS-SC |" in table and "1.82" in table


# -- issue 13: the realistic preset with the layout's walls and the pose state ----------------------

# The former realistic preset (now "realistic-nomap"), measured before issue 13's change on the
# Office, ratio-rule classifier, 300 particles, seed 2, trials 0 and 1 (repr of the floats).
FORMER_REALISTIC = {
    ("pf", "hc"): (2.791593833827308, 4.918010735776503),
    ("fastslam", "sc"): (6.575674113310939, 4.1666283476111134),
    ("pf", "nc"): (10.568796288645514, 5.927332521545443),
}


def test_realistic_nomap_is_the_former_preset_bit_for_bit(office: tuple[str, str]) -> None:
    clf = ratio_rule_classifier()
    world = None
    for (algo, mode), expected in FORMER_REALISTIC.items():
        cfg = LocalizeConfig.from_preset("realistic-nomap", algo=algo, mode=mode, dim=2, n_particles=300)
        assert not cfg.floor_map and not cfg.pose and cfg.likelihood == "range"
        assert filter_extras(make_world(*office, cfg), cfg) == {}
        world = world or make_world(*office, cfg)
        got = tuple(run_trial(world, cfg, trial=k, seed=2, classifier=clf).rmse_m for k in range(2))
        assert got == expected                      # exactly: not one number moved


def test_both_realistic_presets_draw_the_same_trials(office: tuple[str, str]) -> None:
    new = LocalizeConfig.from_preset("realistic", dim=2)
    old = LocalizeConfig.from_preset("realistic-nomap", dim=2)
    world = make_world(*office, new)
    a, b = draw_trial(world, new, trial=3, seed=1), draw_trial(world, old, trial=3, seed=1)
    for name in ("path", "rssi", "odometry", "ap_prior"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_realistic_preset_passes_the_map_and_the_pose(office: tuple[str, str]) -> None:
    cfg = LocalizeConfig.from_preset("realistic", algo="pf", mode="hc", dim=2, n_particles=400)
    assert cfg.floor_map and cfg.pose
    world = make_world(*office, cfg)
    kw = filter_extras(world, cfg)
    assert isinstance(kw["floor_map"], FloorMap) and kw["pose"] is True
    assert kw["floor_map"] is world.floor_map(cfg.map_resolution_m)     # built once per world
    np.testing.assert_array_equal(kw["bounds"][:, :2], kw["floor_map"].bounds)
    for algo in ("pf", "fastslam"):
        res = run_trial(world, cfg.with_(algo=algo), trial=0, seed=2, classifier=ratio_rule_classifier())
        assert np.all(np.isfinite(res.errors_m)) and np.isfinite(res.rmse_m)
    # 3D: the map acts on x, y; z keeps the world's bounds
    cfg3 = cfg.with_(dim=3)
    world3 = make_world(*office, cfg3)
    kw3 = filter_extras(world3, cfg3)
    np.testing.assert_array_equal(kw3["bounds"][:, 2], world3.bounds[:, 2])
    assert np.isfinite(run_trial(world3, cfg3, trial=0, seed=2, classifier=ratio_rule_classifier()).rmse_m)


def test_hard_walls_no_particle_ends_inside_a_wall(office: tuple[str, str]) -> None:
    """Hard mode, the preset's trial loop by hand: after every predict no particle is in an
    occupied cell (unless every particle died and the runtime's recovery rule ran)."""
    cfg = LocalizeConfig.from_preset("realistic", algo="pf", mode="hc", dim=2, n_particles=500,
                                     wall_penalty=math.inf)
    world = make_world(*office, cfg)
    tw = draw_trial(world, cfg, trial=1, seed=2)
    kw = filter_extras(world, cfg)
    fm = kw["floor_map"]
    pf = ParticleFilter(world.ap_true, n_particles=500, mode="hc", classifier=ratio_rule_classifier(),
                        ranging=world.ranging, measurement_std=tw.meas_std, motion_std=0.3, seed=5, **kw)
    hit = np.empty(500, dtype=bool)
    checked = 0
    for t in range(tw.path.shape[0]):
        if t:
            before = pf.n_recoveries
            pf.predict(tw.odometry[t - 1])
            if pf.n_recoveries == before:
                p = pf.particles
                assert not fm.occupied_at(p[:, 0].copy(), p[:, 1].copy(), out=hit).any()
                checked += 1
        if tw.scan_rows[t]:
            pf.update(tw.rssi[t])
    assert checked >= tw.path.shape[0] // 2


def test_unheard_evidence_against_a_closed_form() -> None:
    """An all-NaN scan: each particle loses penalty x ramp(R - margin - d) per AP, nothing else."""
    aps = np.array([[0.0, 0.0], [30.0, 0.0]])
    PF = ParticleFilter
    pf = PF(aps, n_particles=4, sensing_range=15.0, unheard_penalty=2.0, unheard_margin_m=1.0,
            bounds=[[-50.0, -50.0], [50.0, 50.0]], seed=0, resample_threshold=1e-9)
    xy = np.array([[3.0, 0.0], [13.5, 0.0], [15.0, 0.0], [27.0, 0.0]])
    pf._pos[...] = xy.T                               # planted positions (internal layout: (dim, N))
    pf._sync32()
    assert pf.update([np.nan, np.nan]) == 0
    d = np.linalg.norm(xy[:, None, :] - aps[None], axis=2)
    pen = 2.0 * np.clip(15.0 - 1.0 - d, 0.0, 1.0).sum(axis=1)
    ref = np.exp(-(pen - pen.min()))
    np.testing.assert_allclose(pf.w, ref / ref.sum(), rtol=1e-12)
    with pytest.raises(ValueError, match="unheard_penalty"):
        PF(aps, n_particles=4, unheard_penalty=-1.0)


def test_pf_on_the_prior_map_and_the_spread(office: tuple[str, str]) -> None:
    # pf_map="prior" builds the PF on FastSLAM's prior: the same run when the prior is exact (the
    # paper preset with no prior error), another when it is off (realistic: a 0.8 m ball)
    clf = ratio_rule_classifier()
    exact = LocalizeConfig.from_preset("paper", algo="pf", mode="hc", dim=2, n_particles=200,
                                       ap_noise_max_m=0.0)
    world = make_world(*office, exact)
    a = run_trial(world, exact, trial=1, seed=4, classifier=clf)
    b = run_trial(world, exact, trial=1, seed=4, classifier=clf, pf_map="prior")
    np.testing.assert_array_equal(a.estimate, b.estimate)
    off = LocalizeConfig.from_preset("realistic", algo="pf", mode="hc", dim=2, n_particles=200)
    c = run_trial(world, off, trial=1, seed=4, classifier=clf)
    d = run_trial(world, off, trial=1, seed=4, classifier=clf, pf_map="prior")
    assert not np.array_equal(c.estimate, d.estimate)
    # the spread: sqrt(trace cov) per waypoint, wide at an unknown start, narrow at a known one
    assert c.spread_m is not None and c.spread_m.shape == (c.truth.shape[0],)
    assert a.spread_m is not None and a.spread_m[0] < 1e-6 and c.spread_m[0] > 1.0
    with pytest.raises(ValueError, match="pf_map"):
        run_trial(world, off, trial=1, seed=4, classifier=clf, pf_map="truth")


def test_realistic_hc_weighs_its_nlos_calls_by_the_branch(office: tuple[str, str]) -> None:
    cfg = LocalizeConfig.from_preset("realistic", algo="fastslam", mode="hc", dim=2, n_particles=300)
    assert cfg.hc_nlos == "branch"
    old = LocalizeConfig.from_preset("realistic-hcdrop", algo="fastslam", mode="hc", dim=2, n_particles=300)
    assert old == cfg.with_(preset="realistic-hcdrop", hc_nlos="drop")    # the former set, all else equal
    for name in ("realistic-noterm", "realistic-walls"):                   # measured with "drop"
        assert LocalizeConfig.from_preset(name).hc_nlos == "drop"
    world = make_world(*office, cfg)
    clf = ratio_rule_classifier()
    for algo in ("fastslam", "pf"):                                        # both filters' hc
        a, b = (run_trial(world, c.with_(algo=algo), trial=0, seed=2, classifier=clf) for c in (cfg, old))
        assert a.rmse_m != b.rmse_m and np.isfinite(a.rmse_m)
    # every other mode is the same filter under both names
    for algo, mode in (("pf", "sc"), ("fastslam", "sc"), ("pf", "nc")):
        x, y = (run_trial(world, c.with_(algo=algo, mode=mode), trial=0, seed=2, classifier=clf).rmse_m
                for c in (cfg, old))
        assert x == y
    # the range likelihood has no NLOS branch: the option is not passed
    rng_cfg = cfg.with_(likelihood="range", wall_loss_learn=False)
    assert np.isfinite(run_trial(world, rng_cfg, trial=0, seed=2, classifier=clf).rmse_m)
