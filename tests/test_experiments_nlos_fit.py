"""The NLOS branch fitted on the map from the run's own evidence (``experiments.register.fit_nlos``)."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from deeplocnet.experiments import register as reg_mod
from deeplocnet.experiments.replay import ReplayConfig, _make_filter
from deeplocnet.sites.registration import Registration
from deeplocnet.sites.robot_trial import Trial
from tests.test_sites_registration import APS_MAP, PLANTED, _l_corridor, _walk, plan_aps


def test_config_checks_nlos_db() -> None:
    assert ReplayConfig().nlos_db is None
    assert ReplayConfig(nlos_db=(10.0, 2.0)).nlos_db == (10.0, 2.0)
    for bad in ((-1.0, 2.0), (3.0, 0.0), (math.nan, 2.0), (3.0,)):
        with pytest.raises(ValueError, match="nlos_db"):
            ReplayConfig(nlos_db=bad)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="needs likelihood='db'"):
        ReplayConfig.from_preset("paper", nlos_db=(10.0, 2.0))


def test_nlos_db_reaches_the_filter() -> None:
    from deeplocnet.experiments.localize_models import resolve_classifier

    trial = _synthetic_trial(np.random.default_rng(0))
    kw = dict(aps=trial.ap_pos, height=0.0, start=np.array([1.0, 1.0]),
              classifier=resolve_classifier("ratio-rule", needed=True)[0], seed=0,
              floor_map=None, n_particles=50, trial=trial)
    for algo in ("pf", "fastslam"):
        default = _make_filter(ReplayConfig(algo=algo, mode="sc"), **kw)   # type: ignore[arg-type]
        fitted = _make_filter(ReplayConfig(algo=algo, mode="sc", nlos_db=(12.0, 2.0)), **kw)  # type: ignore[arg-type]
        assert (default.db.nlos_loss_db, default.db.nlos_var) == (6.0, 64.0)     # the runtime's
        assert (fitted.db.nlos_loss_db, fitted.db.nlos_var) == (12.0, 4.0)


def test_which_modes_fit() -> None:
    assert reg_mod.needs_nlos_fit(ReplayConfig(mode="sc"))
    assert reg_mod.needs_nlos_fit(ReplayConfig(mode="mix"))
    assert reg_mod.needs_nlos_fit(ReplayConfig(mode="hc"))                  # on the branch (default)
    assert not reg_mod.needs_nlos_fit(ReplayConfig(mode="hc", hc_nlos="drop"))   # no branch
    assert not reg_mod.needs_nlos_fit(ReplayConfig(mode="nc"))
    assert not reg_mod.needs_nlos_fit(ReplayConfig(mode="sc", nlos_db=(6.0, 8.0)))   # given
    assert not reg_mod.needs_nlos_fit(ReplayConfig.from_preset("paper", mode="sc"))  # range likelihood


def test_register_and_fit_takes_the_highest_evidence(monkeypatch: pytest.MonkeyPatch) -> None:
    """The search is the argmax of the evidence over the grid, run as the registration's PF (sc for
    hc on the branch), and hc's drop is left unfitted."""
    seen: list[tuple[str, str, tuple[float, float] | None]] = []

    def fake(trial, floor_map, cfg, reg, classifier, particles, seeds):  # type: ignore[no-untyped-def]
        seen.append((cfg.algo, cfg.mode, cfg.nlos_db))
        return 0.0 if cfg.nlos_db is None else -abs(cfg.nlos_db[0] - 10.0) - abs(cfg.nlos_db[1] - 3.0)

    monkeypatch.setattr(reg_mod, "_evidence", fake)
    trial, fm = _synthetic_trial(np.random.default_rng(0)), _l_corridor()
    reg, cfg, searches = reg_mod.register_and_fit(trial, fm, ReplayConfig(algo="fastslam", mode="sc"),
                                                  classifier=None)
    assert cfg.nlos_db == (10.0, 3.0) and cfg.algo == "fastslam"
    assert len(searches["nlos_fit"]) == len(reg_mod.NLOS_GRID) and searches["registration_search"]
    assert {s[:2] for s in seen} == {("pf", "sc")}
    given, cfg, searches = reg_mod.register_and_fit(trial, fm, ReplayConfig(mode="sc"), classifier=None,
                                                    registration=PLANTED)
    assert given is PLANTED and searches["registration_search"] is None and cfg.nlos_db == (10.0, 3.0)
    _, cfg, searches = reg_mod.register_and_fit(trial, fm, ReplayConfig(mode="hc", hc_nlos="drop"),
                                                classifier=None)
    assert cfg.nlos_db is None and searches["nlos_fit"] is None
    seen.clear()
    nlos, table = reg_mod.fit_nlos(trial, fm, ReplayConfig(mode="hc"), reg, classifier=None,
                                   grid=((0.0, 8.0), (10.0, 3.0)))
    assert nlos == (10.0, 3.0) and [row["log_evidence"] for row in table] == [-15.0, 0.0]
    assert {s[:2] for s in seen} == {("pf", "sc")}
    with pytest.raises(ValueError, match="grid"):
        reg_mod.fit_nlos(trial, fm, ReplayConfig(), reg, classifier=None, grid=())


def _synthetic_trial(rng: np.random.Generator, nlos_aps: tuple[int, ...] = ()) -> Trial:
    """The registration tests' L-corridor walk (test_sites_registration), readings from -40 dBm at
    1 m, n = 2, 3 dB noise, a scan every 3 waypoints; the APs in ``nlos_aps`` read 12 dB weaker
    with 1.5 dB more noise. The AP plan is the planted transform's inverse, odometry exact."""
    path = _walk()
    plan = plan_aps()
    d = np.linalg.norm(path[:, None, :] - APS_MAP[None, :, :], axis=2)
    rssi = -40.0 - 20.0 * np.log10(np.maximum(d, 1.0)) + rng.normal(0.0, 3.0, d.shape)
    for j in nlos_aps:
        rssi[:, j] += -12.0 + rng.normal(0.0, 1.5, len(path))
    rssi[np.arange(len(path)) % 3 != 0] = np.nan
    m = len(APS_MAP)
    z = np.zeros(len(path))
    return Trial([f"ap{i}" for i in range(m)], [f"00:00:00:00:00:{i:02x}" for i in range(m)],
                 np.column_stack([plan, np.zeros(m)]), rssi, np.column_stack([path - path[0], z]),
                 np.column_stack([path, z]))


def test_fit_prefers_a_planted_weak_branch() -> None:
    """Four of ten APs read 12 dB weaker, tightly: the evidence prefers a 10-15 dB branch with a
    small std to no loss or the runtime's broad 6 / 8 (real evidence, 4 seeds x 600 particles,
    the ratio rule as classifier). Measured: evidence -379.1 (12 / 3) against -443.8 (6 / 8) and
    -501.2 (0 / 8); without the weak APs 0 / 8 wins, -374.2 against -410.5."""
    from deeplocnet.experiments.localize_models import resolve_classifier

    clf, _ = resolve_classifier("ratio-rule", needed=True)
    trial, fm = _synthetic_trial(np.random.default_rng(1), nlos_aps=(1, 3, 5, 7)), _l_corridor()
    reg = Registration(PLANTED.rotation_rad, PLANTED.offset)
    cfg = ReplayConfig(algo="pf", mode="sc", db_std_db=3.0, offset_std_db=3.0, map_particles=600)
    grid = ((0.0, 8.0), (6.0, 8.0), (12.0, 3.0))
    nlos, table = reg_mod.fit_nlos(trial, fm, cfg, reg, classifier=clf, grid=grid, particles=600,
                                   seeds=(0, 1, 2, 3))
    ev = {(row["nlos_loss_db"], row["nlos_db_std"]): row["log_evidence"] for row in table}
    assert nlos == (12.0, 3.0), ev
    assert ev[(12.0, 3.0)] > ev[(6.0, 8.0)] + 20.0, ev
    clean, _ = reg_mod.fit_nlos(replace(trial, rssi=_synthetic_trial(np.random.default_rng(1)).rssi), fm, cfg,
                                reg, classifier=clf, grid=((0.0, 8.0), (12.0, 3.0)), particles=600,
                                seeds=(0, 1, 2, 3))
    assert clean == (0.0, 8.0)           # no weak APs: the loss-free branch explains the readings better


def test_cli_prints_the_fit_and_takes_a_given_branch(shared_data: Path, capsys: pytest.CaptureFixture[str],
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    from deeplocnet.cli import main

    d = shared_data / "name-building"
    base = ["replay", "--aps", str(d / "aps.csv"), "--wifi", str(d / "trial1" / "wifi.csv"),
            "--odom", str(d / "trial1" / "odom.csv"), "--map", str(d / "map" / "NAME.yaml"),
            "--registration", "281,-13.949,58.837", "--algo", "pf", "--mode", "sc", "--map-particles", "800"]
    def fake(trial, floor_map, cfg, reg, classifier, particles, seeds):  # type: ignore[no-untyped-def]
        assert reg.to_json()["offset_m"] == [-13.949, 58.837]     # the given registration
        return -abs(cfg.nlos_db[0] - 10.0) - abs(cfg.nlos_db[1] - 2.0)

    monkeypatch.setattr(reg_mod, "_evidence", fake)      # the search's replays; the run itself is real
    assert main([*base, "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["config"]["nlos_db"] == [10.0, 2.0] and len(got["nlos_fit"]) == len(reg_mod.NLOS_GRID)
    assert main(base) == 0
    assert "NLOS branch: 10 dB extra loss, 2 dB std (fitted on the map, best of 20 by evidence)" in \
        capsys.readouterr().out
    assert main([*base, "--nlos-db", "9,4"]) == 0
    assert "NLOS branch: 9 dB extra loss, 4 dB std (given)" in capsys.readouterr().out
    assert main([*base, "--nlos-db", "9"]) == 2
    err = capsys.readouterr().err
    assert "--nlos-db" in err and len(err.strip().splitlines()) == 1
    assert main([*base, "--nlos-db", "9,-1"]) == 2
    assert "nlos_db" in capsys.readouterr().err
    assert main([*base, "--start", "1,2,3"]) == 2         # the flags' shared parser counts the numbers
    assert "--start == '1,2,3', must be 'x,y' in metres" in capsys.readouterr().err
