"""replay on absurd files (issue 18): errors name the files replayed; --json never prints
Infinity (a 1e308 in ground_truth.csv made every ATE inf, written as 'Infinity')."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from deeplocnet.cli import main

ROWS = 60


def trial(tmp: Path, odom: np.ndarray, gt: np.ndarray | None = None) -> list[str]:
    (tmp / "aps.csv").write_text("column,name,bssid,x_m,y_m,z_m\n0,a,aa,0,0,0\n1,b,bb,5,0,0\n2,c,cc,0,5,0\n")
    wifi = np.random.default_rng(0).uniform(-80, -40, (ROWS, 3))
    np.savetxt(tmp / "wifi.csv", wifi, delimiter=",", fmt="%.1f")
    np.savetxt(tmp / "odom.csv", odom, delimiter=",")
    argv = ["replay", "--aps", str(tmp / "aps.csv"), "--wifi", str(tmp / "wifi.csv"),
            "--odom", str(tmp / "odom.csv"), "--json"]
    if gt is not None:
        np.savetxt(tmp / "gt.csv", gt, delimiter=",")
        argv += ["--ground-truth", str(tmp / "gt.csv")]
    return argv


def walk() -> np.ndarray:
    o = np.zeros((ROWS, 3))
    o[:, 0] = np.arange(ROWS) * 0.5
    o[:, 1] = np.sin(np.arange(ROWS) / 5)
    return o


def test_json_has_no_infinity(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    gt = walk()
    gt[7, 0] = 1e308
    assert main(trial(tmp_path, walk(), gt)) == 0
    text = capsys.readouterr().out
    assert "Infinity" not in text and "NaN" not in text
    out = json.loads(text)
    assert out["ate_m"] is None


def test_absurd_odometry_names_the_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    odom = walk()
    odom[5, 1] = 1e308
    assert main(trial(tmp_path, odom)) == 2
    err = capsys.readouterr().err.strip()
    assert "odom.csv" in err and len(err.splitlines()) == 1, err


def test_svd_failure_names_the_file(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                    monkeypatch: pytest.MonkeyPatch) -> None:
    import deeplocnet.experiments.replay as replay_mod

    def no_svd(*args: object, **kw: object) -> None:
        raise np.linalg.LinAlgError("SVD did not converge")

    monkeypatch.setattr(replay_mod, "umeyama", no_svd)
    assert main(trial(tmp_path, walk())) == 2
    err = capsys.readouterr().err.strip()
    assert "SVD did not converge" in err and "odom.csv" in err and "wifi.csv" in err, err
