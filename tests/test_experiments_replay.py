"""Real-trial replay: file reading, Umeyama alignment, stale scans, one pose per row."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from deeplocnet.experiments.alignment import ate, umeyama
from deeplocnet.experiments.replay import ReplayConfig, replay
from deeplocnet.sites.robot_trial import Trial, fresh_readings, load_trial, new_scan_rows


@pytest.fixture(scope="module")
def trial1(shared_data: Path) -> Trial:
    d = shared_data / "name-building"
    return load_trial(d / "aps.csv", d / "trial1" / "wifi.csv", d / "trial1" / "odom.csv",
                      d / "trial1" / "ground_truth.csv")


def test_umeyama_recovers_a_similarity() -> None:
    rng = np.random.default_rng(0)
    src = rng.uniform(-10, 10, (30, 2))
    th = 0.7
    rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    dst = 1.7 * src @ rot.T + np.array([3.0, -4.0])
    s, r, t = umeyama(src, dst)
    assert s == pytest.approx(1.7)
    np.testing.assert_allclose(r, rot, atol=1e-12)
    np.testing.assert_allclose(t, [3.0, -4.0], atol=1e-10)
    err, aligned = ate(src, dst)
    assert err == pytest.approx(0.0, abs=1e-9)
    # a reflection is not a rotation: the fit stays proper (det +1)
    _, r2, _ = umeyama(src, src * np.array([1.0, -1.0]))
    assert np.linalg.det(r2) == pytest.approx(1.0)


def test_trial1_reads_and_flags_cached_scans(trial1: Trial) -> None:
    assert trial1.rssi.shape == (48, 45) and trial1.odom.shape == (48, 3)
    assert np.isnan(trial1.rssi[0, 0]) and trial1.rssi[0, 39] == -81.5   # 0 = not heard
    assert list(np.flatnonzero(new_scan_rows(trial1.rssi))) == [0, 7, 19, 22, 34]
    fresh = fresh_readings(trial1.rssi)
    assert list(np.flatnonzero(fresh.any(axis=1))) == [0, 7, 22, 34]   # row 19 repeats row 7
    assert fresh[7].sum() == 15


def test_replay_one_pose_per_row_and_beats_odometry(trial1: Trial) -> None:
    res = replay(trial1, ReplayConfig(algo="fastslam", mode="nc", n_particles=1000), seed=0)
    assert res.trajectory.shape == (48, 2)
    assert np.all(np.isfinite(res.trajectory))
    assert res.ate_m is not None and res.odometry_ate_m is not None
    assert res.odometry_ate_m == pytest.approx(15.63, abs=0.01)
    assert res.ate_m <= res.odometry_ate_m
    out = res.to_json()
    assert out["n_rows"] == 48 and len(out["trajectory"]) == 48 and out["n_scans_used"] == 4


def test_bad_files_raise_one_line_errors(tmp_path: Path) -> None:
    aps = tmp_path / "aps.csv"
    aps.write_text("column,name,bssid,x_m,y_m,z_m\n0,a,aa,0,0,0\n1,b,bb,5,0,0\n")
    wifi = tmp_path / "wifi.csv"
    wifi.write_text("-50, 0\n-60, -70, -80\n")
    odom = tmp_path / "odom.csv"
    odom.write_text("0,0,0\n1,0,0\n")
    with pytest.raises(ValueError, match="columns"):
        load_trial(aps, wifi, odom)
    with pytest.raises(OSError, match="does not exist"):
        load_trial(aps, tmp_path / "missing.csv", odom)
    with pytest.raises(ValueError, match="algo"):
        ReplayConfig(algo="ekf")
