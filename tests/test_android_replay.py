"""Replays through the bridge: the real trial 1 (full and throttled) and a synthetic walk."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from deeplocnet.android_stub import Bridge
from deeplocnet.bench.bridge import bench_bridge, synthetic_session
from deeplocnet.experiments.android_replay import replay, sim2_rmse, trial_lines
from deeplocnet.experiments.replay import ReplayConfig, initial_pose
from deeplocnet.sites.robot_trial import load_trial


@pytest.fixture(scope="module")
def building(shared_data: Path) -> Path:
    path = shared_data / "name-building"
    if not (path / "trial1" / "wifi.csv").is_file():
        pytest.skip(f"trial 1 not found under {path}")
    return path


def _check_poses(answers: list[dict[str, object]], n: int) -> None:
    assert len(answers) == n
    for a in answers:
        assert all(math.isfinite(float(a[k])) for k in ("t", "x", "y"))  # type: ignore[arg-type]
        cov = np.array(a["cov"], dtype=float)
        assert cov.shape == (2, 2) and np.all(np.isfinite(cov))
        assert np.all(np.linalg.eigvalsh(cov) > -1e-9)
    assert [a["t"] for a in answers] == sorted(a["t"] for a in answers)  # type: ignore[type-var]


def _xyz(path: Path) -> np.ndarray:
    return np.loadtxt(path, delimiter=",", ndmin=2)


def test_trial1_replay_gives_one_finite_pose_per_scan(building: Path) -> None:
    lines = trial_lines(building, mode="nc", n_particles=1000, seed=0)
    n_scans = sum(json.loads(line)["type"] == "scan" for _, line in lines)
    assert n_scans == len(_xyz(building / "trial1" / "odom.csv")) == 48
    res = replay(lines)
    assert res.errors == []
    _check_poses(res.answers, n_scans)
    assert all(a["n_used"] >= 6 and a["n_unknown"] == 0 for a in res.answers)


@pytest.mark.parametrize("every", [4, 8])
def test_trial1_throttled_replay_with_many_motion_lines(building: Path, every: int) -> None:
    """A scan every ``every`` waypoints (30 s at 7.5 s a waypoint for 4), 10 motion lines each."""
    lines = trial_lines(building, every=every, motion_lines=10, mode="nc", seed=0)
    kinds = [json.loads(line)["type"] for _, line in lines]
    assert kinds.count("motion") == 47 * 10 and kinds.count("scan") == math.ceil(48 / every)
    res = replay(lines)
    assert res.errors == []
    _check_poses(res.answers, math.ceil(48 / every))
    # the trajectory spans the building rather than sitting still
    assert np.ptp(res.positions[:, 0]) > 10.0


def test_trial1_sc_replay_if_a_default_model_ships(building: Path) -> None:
    from deeplocnet.runtime import Classifier
    try:
        Classifier.load_default()
    except (OSError, ValueError) as exc:
        pytest.skip(f"no shipped default model yet: {exc}")
    res = replay(trial_lines(building, every=4, motion_lines=10, mode="sc", seed=0))
    assert res.errors == []
    _check_poses(res.answers, 12)


@pytest.mark.parametrize("algo", ["pf", "fastslam"])
def test_trial1_throttled_replay_with_a_classifier_file(building: Path, tmp_path: Path,
                                                        algo: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """sc through a model file given in the config (a smooth test LUT, not a trained one),
    in the bridge's models folder (DEEPLOCNET_BRIDGE_MODELS)."""
    monkeypatch.setenv("DEEPLOCNET_BRIDGE_MODELS", str(tmp_path))
    axis = np.expm1(np.linspace(0.0, np.log1p(100.0), 33))
    g_de, g_dr = np.meshgrid(axis, axis, indexing="ij")
    p_los = (1.0 / (1.0 + np.exp(np.abs(g_dr - g_de) - 5.0))).astype(np.float32)
    meta = {"schema": 1, "kind": "lut", "axis_transform": "log1p", "max_error": 0.0, "source": {}}
    lut = tmp_path / "lut.npz"
    np.savez(lut, de_axis=axis, dr_axis=axis, p_los=p_los, meta=np.array(json.dumps(meta)))
    res = replay(trial_lines(building, every=4, motion_lines=10, mode="sc", algo=algo,
                             model=str(lut), seed=1))
    assert res.errors == []
    _check_poses(res.answers, 12)


def test_trial1_throttled_replay_in_the_ap_frame_keeps_up_with_odometry(building: Path) -> None:
    """With the odometry placed in the AP frame (heading and start from WiFi alone, by
    ``deeplocnet.experiments.replay.initial_pose``) and the shipped classifier (sc), a scan every 4
    waypoints with 40 motion lines between scans beats the odometry alone and is no worse
    than scanning at every waypoint. Scanning at every waypoint stays within 10 % of the
    odometry: trial 1's WiFi rows repeat in blocks, so fresh information is scarce (nc, with
    no classifier, is about 1-2 m worse than odometry here and is not asserted)."""
    trial = load_trial(building / "aps.csv", building / "trial1" / "wifi.csv",
                       building / "trial1" / "odom.csv")
    heading, start, _ = initial_pose(trial, ReplayConfig.from_preset("paper"))
    kw = {"odom_rotation_rad": heading, "initial_position": [float(start[0]), float(start[1])],
          "initial_std": 3.0, "measurement_std": 10.0, "mode": "sc"}
    gt = _xyz(building / "trial1" / "ground_truth.csv")[:, :2]
    odom = _xyz(building / "trial1" / "odom.csv")[:, :2]
    rmse: dict[int, float] = {}
    odom_rmse: dict[int, float] = {}
    for every in (1, 4):
        runs = []
        for seed in range(5):
            res = replay(trial_lines(building, every=every, motion_lines=10, seed=seed, **kw))
            assert res.errors == []
            runs.append(sim2_rmse(res.positions, gt[res.waypoints]))
        rmse[every] = float(np.median(runs))
        odom_rmse[every] = sim2_rmse(odom[res.waypoints], gt[res.waypoints])
    assert rmse[4] < odom_rmse[4]
    assert rmse[1] < 1.1 * odom_rmse[1]
    assert rmse[4] < rmse[1] + 1.0


def test_sim2_rmse_undoes_a_similarity() -> None:
    rng = np.random.default_rng(3)
    ref = rng.uniform(-10, 10, (30, 2))
    c, s = math.cos(0.7), math.sin(0.7)
    est = 2.5 * ref @ np.array([[c, -s], [s, c]]).T + [4.0, -1.0]
    assert sim2_rmse(est, ref) == pytest.approx(0.0, abs=1e-9)
    noisy = est + rng.normal(0, 0.1, est.shape)
    assert 0.0 < sim2_rmse(noisy, ref) < 0.1


def test_throttled_synthetic_walk_beats_dead_reckoning() -> None:
    """Scans every 30 s (the Android 9+ budget), 60 step lines between them."""
    rmse, pdr = [], []
    for seed in range(4):
        lines, truth, scans = synthetic_session(seed=seed, scan_period_s=30.0)
        assert np.all(np.diff(scans) >= 60)
        b = Bridge()
        out = [b.handle(line) for line in lines]
        est = np.array([[json.loads(out[k] or "")[c] for c in "xy"] for k in scans])
        rmse.append(float(np.sqrt(((est - truth[scans]) ** 2).sum(axis=1).mean())))
        # dead reckoning from the same step lines
        steps = [json.loads(line) for line in lines]
        d = np.array([[s["length"] * math.cos(s["heading_rad"]), s["length"] * math.sin(s["heading_rad"])]
                      if s["type"] == "step" else [0.0, 0.0] for s in steps])
        d[0] = truth[0]
        dead = np.cumsum(d, axis=0)[scans]
        pdr.append(float(np.sqrt(((dead - truth[scans]) ** 2).sum(axis=1).mean())))
    assert np.median(rmse) < 3.0
    assert np.median(rmse) < 0.8 * np.median(pdr)


def test_bench_bridge_reports_medians() -> None:
    out = bench_bridge(n_particles=200, repeats=1, duration_s=60.0)
    for key in ("scan_ms", "motion_us", "step_us", "config_ms"):
        assert out[key] > 0 and math.isfinite(out[key])
    assert out["n_particles"] == 200 and out["nbytes"] > 0 and out["n_scans"] >= 10
