"""Replay's restarts: the smoothed track from the most probable of several seeds, the online the first's."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from deeplocnet.experiments import register as reg_mod
from deeplocnet.experiments.replay import ReplayConfig, ReplayResult, replay, restart_seeds
from deeplocnet.runtime import Classifier
from deeplocnet.sites.robot_trial import Trial


def test_config_and_seeds() -> None:
    assert ReplayConfig().restarts == 4 and ReplayConfig.from_preset("paper").restarts == 1
    for bad in (0, -1, 2.5, True):
        with pytest.raises(ValueError, match="restarts"):
            ReplayConfig(restarts=bad)  # type: ignore[arg-type]
    assert restart_seeds(7, 1) == [7]
    seeds = restart_seeds(7, 3)
    assert seeds[0] == 7 and all(isinstance(g, np.random.Generator) for g in seeds[1:])
    draws = [g.random() for g in seeds[1:]] + [g.random() for g in restart_seeds(7, 3)[1:]]
    assert draws[0] != draws[1] and draws[:2] == draws[2:]        # independent, and reproducible
    with pytest.raises(ValueError, match="seed == -1, must be an int >= 0"):
        restart_seeds(-1, 4)
    gen = np.random.default_rng(1)
    assert restart_seeds(gen, 2)[0] is gen and len(restart_seeds(None, 3)) == 3


@pytest.mark.parametrize("algo", ["pf", "fastslam"])
def test_online_is_the_first_run_and_smoothed_the_most_probable(trial1: Trial, algo: str) -> None:
    clf = Classifier.load_default()

    def run(restarts: int, seed: object = 5) -> ReplayResult:
        return replay(trial1, ReplayConfig(algo=algo, mode="sc", n_particles=300, restarts=restarts),
                      classifier=clf, seed=seed)

    one, four = run(1), run(4)
    np.testing.assert_array_equal(one.online, four.online)           # what one device would show
    np.testing.assert_array_equal(one.headings, four.headings)
    ev = four.extra["restarts"]["log_evidence"]
    best = four.extra["restarts"]["smoothed_from"]
    assert len(ev) == 4 and best == int(np.argmax(ev)) > 0              # seed 5: a restart wins
    assert four.log_evidence == pytest.approx(max(ev), abs=1e-4)
    assert ev[0] == pytest.approx(one.log_evidence, abs=1e-4) and "restarts" not in one.extra
    alone = run(1, restart_seeds(5, 4)[best])                        # that restart replayed alone
    assert alone.log_evidence == pytest.approx(ev[best], abs=1e-4)
    np.testing.assert_array_equal(alone.smoothed, four.smoothed)


def test_the_searches_run_one_replay_per_seed(monkeypatch: pytest.MonkeyPatch, trial1: Trial) -> None:
    seen: list[int] = []

    def fake(trial, cfg, **kw):  # type: ignore[no-untyped-def]
        seen.append(cfg.restarts)

        class R:
            log_evidence = 0.0
        return R()

    monkeypatch.setattr(reg_mod, "replay", fake)
    reg_mod._evidence(trial1, None, ReplayConfig(restarts=4), None, None, 10, (1, 2))  # type: ignore[arg-type]
    assert seen == [1, 1]


def test_cli_names_the_run_it_reports(shared_data: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from deeplocnet.cli import main

    d = shared_data / "name-building"
    base = ["replay", "--aps", str(d / "aps.csv"), "--wifi", str(d / "trial1" / "wifi.csv"),
            "--odom", str(d / "trial1" / "odom.csv"), "--algo", "pf", "--mode", "sc", "--particles", "300"]
    assert main([*base, "--restarts", "3"]) == 0
    assert "3 restarts, log evidence " in capsys.readouterr().out
    assert main([*base, "--restarts", "1"]) == 0
    assert "restarts" not in capsys.readouterr().out
    assert main([*base, "--restarts", "0"]) == 2
    err = capsys.readouterr().err
    assert "restarts" in err and len(err.strip().splitlines()) == 1
