"""Real-trial replay: file reading, Umeyama alignment, stale scans, one pose per row."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from deeplocnet.experiments.alignment import ate, umeyama
from deeplocnet.experiments.replay import ReplayConfig, replay
from deeplocnet.sites.robot_trial import Trial, fresh_readings, load_trial, new_scan_rows

PAPER_FS_NC_1000_ATE = 13.987599052564546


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
    res = replay(trial1, ReplayConfig.from_preset("paper", algo="fastslam", mode="nc", n_particles=1000),
                 seed=0)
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


def test_real_preset_on_the_map_beats_odometry_many_times(trial1: Trial, shared_data: Path) -> None:
    """Trial 1 on its laser map with a given registration (near the one `replay --map` finds:
    280 deg, (-12.39, 56.95) m) and the NLOS branch `replay --map` fits there (10 / 2 dB): PF-HC,
    3000 particles, seed 0 (4 restarts, the first the most probable). Measured: online 1.29 m,
    smoothed 0.89 m (Sim(2), reported; hc
    dropping its NLOS calls: 1.76 / 0.86); the odometry alone 15.63 m."""
    from deeplocnet.runtime import Classifier
    from deeplocnet.sites.floorplans import floor_map_from_ros
    from deeplocnet.sites.registration import Registration

    fm = floor_map_from_ros(shared_data / "name-building" / "map" / "NAME.yaml", coarsen=2)
    reg = Registration(math.radians(280.0), (-12.391, 56.954))
    cfg = ReplayConfig(algo="pf", mode="hc", nlos_db=(10.0, 2.0))
    res = replay(trial1, cfg, classifier=Classifier.load_default(), seed=0, floor_map=fm, registration=reg,
                 n_particles=3000)
    assert res.frame == "map" and res.extra["height_m"] == 2.4
    assert res.ate_m is not None and round(res.ate_m, 4) == res.extra["smoothed_ate_m"] < 1.3   # reported
    assert res.extra["online_ate_m"] < 0.15 * res.odometry_ate_m
    assert math.isfinite(res.log_evidence)


def test_paper_preset_keeps_the_former_numbers(trial1: Trial) -> None:
    """FS-NC, 1000 particles, seed 0 (the paper preset runs the former code path: FS-SC seed 0
    gives docs/results/replay_trial1_fs_sc.json's 13.9183 m to the digit)."""
    cfg = ReplayConfig.from_preset("paper", algo="fastslam", mode="nc", n_particles=1000)
    assert replay(trial1, cfg, seed=0).ate_m == pytest.approx(PAPER_FS_NC_1000_ATE, abs=1e-9)


def _cli(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    from deeplocnet.cli import main

    rc = main(["replay", *args])
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_cli_map_replay_writes_csv_and_tum(shared_data: Path, tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    d = shared_data / "name-building"
    base = ["--aps", str(d / "aps.csv"), "--wifi", str(d / "trial1" / "wifi.csv"),
            "--odom", str(d / "trial1" / "odom.csv")]
    rc, out, _ = _cli([*base, "--map", str(d / "map" / "NAME.yaml"), "--registration", "280,-12.391,56.954",
                       "--algo", "pf", "--mode", "nc", "--map-particles", "1500",
                       "--out", str(tmp_path / "t.csv"), "--json"], capsys)
    assert rc == 0
    got = json.loads(out)
    assert got["frame"] == "map" and len(got["trajectory"]) == 48 and "ate_m" not in got   # no truth
    rows = (tmp_path / "t.csv").read_text().splitlines()
    tum = (tmp_path / "t.tum").read_text().splitlines()
    assert rows[0] == "t_s,x_m,y_m,heading_rad" and len(rows) == 49 and len(tum) == 48
    x, y = (float(v) for v in rows[1].split(",")[1:3])
    t, tx, ty, _z, qx, qy, qz, qw = (float(v) for v in tum[0].split())
    assert (t, tx, ty) == (0.0, x, y) and qx == qy == 0.0 and qz**2 + qw**2 == pytest.approx(1.0, abs=1e-5)
    rc, _, err = _cli([*base, "--map", str(tmp_path / "missing.yaml")], capsys)
    assert rc == 2 and "missing.yaml" in err and len(err.strip().splitlines()) == 1
    rc, _, err = _cli([*base, "--registration", "1,2"], capsys)
    assert rc == 2 and "--registration" in err


@pytest.mark.parametrize(("resolution", "cell"), [(0.05, 0.1), (0.2, 0.2), (0.025, 0.1)])
def test_replay_map_cells_follow_the_maps_resolution(tmp_path: Path, resolution: float, cell: float) -> None:
    """``replay --map`` works on cells of about 0.1 m: a finer map is merged, a coarser one kept."""
    from deeplocnet.experiments.replay import load_floor_map

    (tmp_path / "m.pgm").write_bytes(b"P5\n8 8\n255\n" + bytes([254]) * 64)
    (tmp_path / "m.yaml").write_text(f"image: m.pgm\nresolution: {resolution}\norigin: [0.0, 0.0, 0.0]\n"
                                     "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n")
    assert load_floor_map(str(tmp_path / "m.yaml")).resolution == pytest.approx(cell)


def test_cli_map_search_reports_its_margin_and_warns_with_two_scans(
        shared_data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Rows 22-47 of trial 1 hold 2 fresh scans (rows 22 and 34): two fixes fit any rotation
    and offset, so the search's answer goes unchecked, and the CLI says so."""
    d = shared_data / "name-building"
    for name in ("wifi.csv", "odom.csv"):
        lines = (d / "trial1" / name).read_text().splitlines()
        (tmp_path / name).write_text("\n".join(lines[22:]) + "\n")
    rc, out, err = _cli(["--aps", str(d / "aps.csv"), "--wifi", str(tmp_path / "wifi.csv"),
                         "--odom", str(tmp_path / "odom.csv"), "--map", str(d / "map" / "NAME.yaml"),
                         "--algo", "pf", "--mode", "nc", "--map-particles", "1500", "--json"], capsys)
    assert rc == 0, err
    got = json.loads(out)
    assert got["n_scans_used"] == 2
    assert len(got["warnings"]) == 1 and "2 fresh scans" in got["warnings"][0]
    gap = got["registration_gap_nats"]
    assert gap is None or (math.isfinite(gap) and gap >= 0.0)


def test_runner_up_gap_counts_only_registrations_elsewhere() -> None:
    from deeplocnet.experiments.register import runner_up_gap
    from deeplocnet.sites.registration import Registration

    aps = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    best = Registration(0.0, (0.0, 0.0), -10.0)
    table = [{"rotation_deg": 0.0, "offset_m": [0.0, 0.0], "log_evidence": -10.0},
             {"rotation_deg": 0.0, "offset_m": [2.0, 0.0], "log_evidence": -10.5},   # a refinement
             {"rotation_deg": 0.0, "offset_m": [0.0, 9.0], "log_evidence": -13.0},   # elsewhere
             {"rotation_deg": 180.0, "offset_m": [10.0, 10.0], "log_evidence": -float("inf")}]
    assert runner_up_gap(table, aps, best) == pytest.approx(3.0)
    assert runner_up_gap(table[:2], aps, best) is None


def test_trace_back_follows_the_final_particles_ancestors() -> None:
    """Two steps, three particles: after step 1 particle 0 was copied to slots 0 and 1 (slot 2
    kept its own); the final weights sit on slots 1 and 2."""
    from deeplocnet.experiments.smoothing import trace_back, weighted_mean

    hist = np.array([[[0.0, 0.0], [5.0, 5.0], [9.0, 0.0]],
                     [[1.0, 0.0], [1.0, 2.0], [9.0, 1.0]]])
    parent = np.array([[0, 1, 2], [0, 0, 2]])
    w = np.array([0.0, 0.5, 0.5])
    np.testing.assert_allclose(trace_back(hist, parent, w, weighted_mean), [[4.5, 0.0], [5.0, 1.5]])
