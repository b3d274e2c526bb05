"""Replay's ``hc_nlos``: hc's NLOS calls on the NLOS branch (the real preset's default) or dropped."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from deeplocnet.experiments.replay import ReplayConfig, replay
from deeplocnet.runtime import Classifier
from deeplocnet.sites.robot_trial import Trial


def test_config_checks_hc_nlos_and_the_paper_preset_keeps_drop() -> None:
    assert ReplayConfig().hc_nlos == "branch"
    assert ReplayConfig(hc_nlos="drop").hc_nlos == "drop"
    assert ReplayConfig.from_preset("paper").hc_nlos == "drop"
    with pytest.raises(ValueError, match="hc_nlos"):
        ReplayConfig(hc_nlos="keep")
    with pytest.raises(ValueError, match="hc_nlos == 'branch' needs likelihood='db'"):
        ReplayConfig.from_preset("paper", hc_nlos="branch")


@pytest.mark.parametrize("algo", ["pf", "fastslam"])
def test_branch_changes_hc_only(trial1: Trial, algo: str) -> None:
    """The branch acts in hc alone: sc (what the registration of an hc replay runs) gives the
    same track and evidence bit for bit, hc another."""
    clf = Classifier.load_default()

    def run(mode: str, hc_nlos: str) -> tuple[np.ndarray, float]:
        res = replay(trial1, ReplayConfig(algo=algo, mode=mode, hc_nlos=hc_nlos, n_particles=400),
                     classifier=clf, seed=3)
        assert res.online is not None
        return res.online, res.log_evidence

    sc_drop, sc_branch = run("sc", "drop"), run("sc", "branch")
    np.testing.assert_array_equal(sc_drop[0], sc_branch[0])
    assert sc_drop[1] == sc_branch[1]
    hc_drop, hc_branch = run("hc", "drop"), run("hc", "branch")
    assert not np.array_equal(hc_drop[0], hc_branch[0])


def test_cli_flag_reaches_the_config(shared_data: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from deeplocnet.cli import main

    d = shared_data / "name-building"
    base = ["replay", "--aps", str(d / "aps.csv"), "--wifi", str(d / "trial1" / "wifi.csv"),
            "--odom", str(d / "trial1" / "odom.csv"), "--algo", "pf", "--mode", "hc", "--particles", "300",
            "--json"]
    assert main([*base, "--hc-nlos", "drop"]) == 0
    assert json.loads(capsys.readouterr().out)["config"]["hc_nlos"] == "drop"
    assert main(base) == 0
    assert json.loads(capsys.readouterr().out)["config"]["hc_nlos"] == "branch"
    assert main([*base, "--preset", "paper", "--hc-nlos", "branch"]) == 2
    err = capsys.readouterr().err
    assert "hc_nlos" in err and len(err.strip().splitlines()) == 1
