"""Simulated localisation trials: seeded accuracy bounds, pairing, presets, the grid runner."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from deeplocnet.experiments.grid import Cell, markdown_table, run_grid, summarise
from deeplocnet.experiments.localize import LocalizeConfig, draw_trial, make_world, run_trial
from deeplocnet.experiments.localize_models import ratio_rule_classifier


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
