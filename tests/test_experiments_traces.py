"""experiments/wknn.py, apmodel.py, traces.py: WKNN against a brute-force loop; a small real evaluation."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
import pytest

from deeplocnet.experiments.apmodel import APModelLocator
from deeplocnet.experiments.traces import (
    Track,
    fold_assignment,
    waypoint_errors,
)
from deeplocnet.experiments.wknn import EPS_DB, WKNN
from deeplocnet.runtime.apmap import APMap

F1 = Path(__file__).resolve().parents[2] / "shared" / "data" / "ilc2020" / "site1" / "F1"
if not F1.is_dir():
    F1 = Path("/work/shared/data/ilc2020/site1/F1")


def _brute_wknn(fp, pos, q, k, missing):
    out = []
    for row in q:
        if np.all(np.isnan(row)):
            out.append([np.nan, np.nan])
            continue
        d = []
        for f in range(fp.shape[0]):
            s = 0.0
            for v in range(fp.shape[1]):
                a = missing if math.isnan(row[v]) else row[v]
                b = missing if math.isnan(fp[f, v]) else fp[f, v]
                s += (a - b) ** 2
            d.append((math.sqrt(s), f))
        d.sort()
        wsum, x, y = 0.0, 0.0, 0.0
        for dist, f in d[:k]:
            w = 1.0 / (dist + EPS_DB)
            wsum += w
            x += w * pos[f, 0]
            y += w * pos[f, 1]
        out.append([x / wsum, y / wsum])
    return np.array(out)


def test_wknn_matches_brute_force():
    rng = np.random.default_rng(0)
    fp = rng.uniform(-95, -40, (30, 7))
    fp[rng.random(fp.shape) < 0.4] = np.nan
    pos = rng.uniform(0, 50, (30, 2))
    q = rng.uniform(-95, -40, (9, 7))
    q[rng.random(q.shape) < 0.4] = np.nan
    q[3] = np.nan            # hears nothing: NaN estimate
    q[4] = np.where(np.isnan(fp[5]), np.nan, fp[5])  # an exact fingerprint: its position dominates
    model = WKNN(fp, pos, [f"b{i}" for i in range(7)], k=5, missing_dbm=-100.0)
    got = model.locate(q)
    ref = _brute_wknn(fp, pos, q, 5, -100.0)
    np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-9)
    assert np.isnan(got[3]).all()
    np.testing.assert_allclose(got[4], pos[5], atol=1e-3)
    with pytest.raises(ValueError, match="k == 0"):
        WKNN(fp, pos, [f"b{i}" for i in range(7)], k=0)


def test_apmodel_finds_noise_free_position():
    rng = np.random.default_rng(1)
    m = 12
    amap = APMap(bssids=[f"b{i}" for i in range(m)], positions=rng.uniform(0, 40, (m, 2)),
                 ref_dbm=np.full(m, -40.0), exponent=np.full(m, 2.5), residual_std_db=np.full(m, 4.0),
                 count=np.full(m, 50), quality=["ok"] * m)
    truth = np.array([[12.3, 7.7], [30.1, 33.3]])
    z = amap.predict_dbm(truth)
    z[1, :4] = np.nan
    z[0, 0] -= 15.0  # one NLOS reading: the Huber loss keeps the fix
    loc = APModelLocator(amap, [[0, 0], [40, 40]], grid_m=2.0)
    got = loc.locate(z)
    err = np.hypot(*(got - truth).T)
    # exact without noise up to the last patch step (0.125 m); a 15 dB NLOS loss moves it < 1.5 m
    assert err[1] < 0.1 and err[0] < 1.5, err
    assert np.isnan(loc.locate(np.full((1, m), np.nan))).all()


def test_waypoint_errors_and_folds():
    wp = np.array([[0.0, 0, 0], [10.0, 10, 0], [20.0, 10, 10]])
    tr = Track(np.array([0.0, 5.0, 15.0, np.nan]), np.array([[0, 0], [5, 0], [10, 5], [1, 1]], dtype=float))
    e, miss = waypoint_errors(tr, wp, np.zeros(2))
    # at t=10: halfway between (5,0) and (10,5) = (7.5, 2.5); at t=20: held at (10, 5)
    np.testing.assert_allclose(e, [math.hypot(2.5, 2.5), 5.0])
    assert not miss
    e2, miss2 = waypoint_errors(Track(np.zeros(0), np.zeros((0, 2))), wp, np.zeros(2))
    assert miss2 and np.allclose(e2, [10.0, math.hypot(10, 10)])
    f = fold_assignment(11, 5, 0)
    assert sorted(np.bincount(f).tolist()) == [2, 2, 2, 2, 3]
    assert (fold_assignment(11, 5, 0) == f).all()


def test_strongest_keeps_k_per_row():
    from deeplocnet.experiments.trace_filters import strongest

    z = np.array([[-50.0, np.nan, -70.0, -60.0, -90.0], [np.nan, np.nan, -80.0, np.nan, np.nan]])
    got = strongest(z, 2)
    np.testing.assert_array_equal(np.isfinite(got), [[True, False, False, True, False],
                                                     [False, False, True, False, False]])
    assert got[0, 0] == -50.0 and got[1, 2] == -80.0


def test_strongest_ties_do_not_depend_on_unheard_columns():
    """Among equal levels the lower column is kept, with or without unheard columns around
    (the former argpartition picked among ties by the row's length: a trimmed AP map changed
    which readings a scan used)."""
    from deeplocnet.experiments.trace_filters import strongest

    rng = np.random.default_rng(3)
    z = rng.choice([-50.0, -60.0, -70.0, np.nan], size=(40, 60))
    padded = np.full((40, 250), np.nan)
    cols = np.sort(rng.choice(250, size=60, replace=False))
    padded[:, cols] = z
    got, got_padded = strongest(z, 12), strongest(padded, 12)
    np.testing.assert_array_equal(got_padded[:, cols], got)
    assert np.isnan(np.delete(got_padded, cols, axis=1)).all()
    tie = strongest(np.array([[-60.0, -50.0, -60.0, -60.0]]), 2)
    np.testing.assert_array_equal(np.isfinite(tie), [[True, True, False, False]])


@pytest.mark.skipif(not F1.is_dir(), reason="site1/F1 data not present")
def test_evaluate_six_real_traces(tmp_path, capsys):
    """The CLI on 6 real traces, 2 folds, every method: JSON shape, finite numbers, < 60 s."""
    from deeplocnet.experiments import cli_evaluate_traces
    from deeplocnet.experiments.traces import METHODS
    from deeplocnet.sites.apmap_calibration import _trace_id, trace_paths

    ids = [_trace_id(p) for p in trace_paths(F1)][:6]
    t0 = time.perf_counter()
    rc = cli_evaluate_traces.main(["--floor", str(F1), "--traces", *ids, "--folds", "2", "--seed", "0",
                                   "--particles", "300", "--plot-dir", str(tmp_path), "--json"])
    assert rc == 0
    assert time.perf_counter() - t0 < 60
    out = json.loads(capsys.readouterr().out)
    assert out["traces"] == 6 and out["waypoints"] > 6
    assert set(out["methods"]) == set(METHODS) and not out["skipped_methods"]
    for m, s in out["methods"].items():
        assert s["n"] == out["waypoints"], m
        for key in ("mean_m", "median_m", "p90_m"):
            assert math.isfinite(s[key]) and 0 < s[key] < 100, (m, key, s[key])
    assert out["config"]["folds"] == 2 and out["config"]["seed"] == 0
    assert (tmp_path / "error_cdf.png").stat().st_size > 0 and (tmp_path / "tracks.png").stat().st_size > 0


def test_cli_errors(tmp_path, capsys):
    from deeplocnet.experiments import cli_evaluate_traces, cli_track

    assert cli_evaluate_traces.main(["--floor", str(tmp_path / "nope"), "--json"]) == 2
    assert "no such folder" in capsys.readouterr().err
    (tmp_path / "f").mkdir()
    rc = cli_track.main(["--floor", str(tmp_path / "f"), "--apmap", str(tmp_path / "m.json"),
                         "--trace", "x.txt", "--out", str(tmp_path / "t.csv")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "m.json: no such file" in err and "\n" not in err


def test_cli_floor_repeated_keeps_every_floor(tmp_path, capsys):
    """``--floor A --floor B`` (trace_table's form) scores both, as ``--floor A B`` does: the
    former parser kept only B. Checked through the folder test, which names the first missing."""
    from deeplocnet.experiments import cli_evaluate_traces

    (tmp_path / "b").mkdir()
    for argv in (["--floor", str(tmp_path / "a"), "--floor", str(tmp_path / "b")],
                 ["--floor", str(tmp_path / "a"), str(tmp_path / "b")]):
        assert cli_evaluate_traces.main([*argv, "--json"]) == 2
        assert "a: no such folder" in capsys.readouterr().err


def test_gyro_heading_on_a_synthetic_turn():
    """A phone held flat turning at 0.5 rad/s after 4 s, compass reading 0.3 rad off throughout:
    the gyro heading follows the turn and takes the compass's offset from the first 3 s."""
    from types import SimpleNamespace

    from deeplocnet.experiments.gyro_heading import gyro_heading, with_gyro_heading

    t = np.arange(0, 10, 0.02)
    true_h = np.where(t < 4, 0.0, 0.5 * (t - 4))
    rate = np.where(t < 4, 0.0, 0.5)
    # compass: Android azimuth = pi/2 - heading; rotation vector about z by -azimuth (quaternion)
    comp = true_h + 0.3
    az = np.pi / 2 - comp
    rv = np.column_stack([t, np.zeros_like(t), np.zeros_like(t), np.sin(-az / 2), np.zeros_like(t)])
    tr = SimpleNamespace(gyro=np.column_stack([t, 0 * t, 0 * t, rate, 0 * t]),
                         accel=np.column_stack([t, 0 * t, 0 * t, 9.81 + 0 * t, 0 * t]), rotvec=rv)
    tg, h = gyro_heading(tr)
    np.testing.assert_allclose(h, true_h + 0.3, atol=0.02)
    steps = np.column_stack([[1.0, 6.0], [0.7, 0.7], [9.0, 9.0]])
    np.testing.assert_allclose(with_gyro_heading(steps, tr)[:, 2], [0.3, 1.3], atol=0.02)
    assert gyro_heading(SimpleNamespace(gyro=np.zeros((0, 5)), accel=tr.accel, rotvec=rv)) is None


@pytest.mark.skipif(not F1.is_dir(), reason="site1/F1 data not present")
def test_cli_track_real_trace(tmp_path, capsys):
    from deeplocnet.experiments import cli_track
    from deeplocnet.sites import cli_calibrate
    from deeplocnet.sites.apmap_calibration import _trace_id, trace_paths

    paths = trace_paths(F1)[:5]
    amap = tmp_path / "apmap.json"
    assert cli_calibrate.main(["--floor", str(F1), "--traces", *[_trace_id(p) for p in paths[1:]],
                               "--out", str(amap), "--json"]) == 0
    capsys.readouterr()
    for algo, out in (("pf", "traj.csv"), ("fastslam", "traj_fs.csv")):
        rc = cli_track.main(["--floor", str(F1), "--apmap", str(amap), "--trace", str(paths[0]),
                             "--algo", algo, "--particles", "300", "--out", str(tmp_path / out), "--json"])
        assert rc == 0
        res = json.loads(capsys.readouterr().out)
        assert res["algo"] == algo and res["estimates"] > 10
        assert math.isfinite(res["waypoint_errors"]["mean_m"]) and res["waypoint_errors"]["mean_m"] < 30
    rows = (tmp_path / "traj.csv").read_text().splitlines()
    assert rows[0] == "t_s,x_m,y_m,heading_rad" and len(rows) > 10
    for name in ("traj.tum", "traj_fs.tum"):     # the TUM beside each CSV (trajectory_io)
        tum = (tmp_path / name).read_text().splitlines()
        assert len(tum) == len(rows) - 1 if name == "traj.tum" else len(tum) > 10
        assert len(tum[0].split()) == 8


@pytest.mark.skipif(not F1.is_dir(), reason="site1/F1 data not present")
def test_calibrate_fingerprints_and_track_an_unknown_start(tmp_path, capsys):
    """``calibrate --fingerprints`` writes the survey's fingerprints; ``track --start unknown``
    weighs its first scans by them (from the file, or by default from the floor's other traces),
    with no estimate before the first scan."""
    from deeplocnet.experiments import cli_track
    from deeplocnet.sites import cli_calibrate
    from deeplocnet.sites.apmap_calibration import _trace_id, trace_paths
    from deeplocnet.sites.phone_trace import load_trace

    paths = trace_paths(F1)[:5]
    amap, fps = tmp_path / "apmap.json", tmp_path / "fp.npz"
    assert cli_calibrate.main(["--floor", str(F1), "--traces", *[_trace_id(p) for p in paths[1:]],
                               "--out", str(amap), "--fingerprints", str(fps), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    fp = WKNN.load(fps)
    assert res["fingerprints"]["fingerprints"] == fp.positions.shape[0] > 20
    assert res["fingerprints"]["bssids"] == len(fp.vocab)
    assert fps.stat().st_size == res["fingerprints"]["bytes"]
    base = ["--floor", str(F1), "--apmap", str(amap), "--trace", str(paths[0]), "--start", "unknown",
            "--particles", "100", "--json"]
    rc = cli_track.main([*base, "--fingerprints", str(fps), "--out", str(tmp_path / "u.csv")])
    assert rc == 0
    res = json.loads(capsys.readouterr().out)
    assert res["fingerprints"] == str(fps) and res["estimates"] > 10
    assert math.isfinite(res["waypoint_errors"]["mean_m"])
    t = [float(r.split(",")[0]) for r in (tmp_path / "u.csv").read_text().splitlines()[1:]]
    tr = load_trace(paths[0])
    assert t[0] >= float(tr.wifi.t[0])          # no estimate before the first scan
    assert cli_track.main([*base, "--out", str(tmp_path / "o.csv")]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["fingerprints"] == f"{len(trace_paths(F1)) - 1} other traces of the floor"
    assert cli_calibrate.main(["--floor", str(F1), "--traces", _trace_id(paths[1]), "--out",
                               str(tmp_path / "m2.json"), "--fingerprints", str(tmp_path / "fp.txt")]) == 2
    err = capsys.readouterr().err.strip()
    assert "fp.txt: must end in .npz" in err and "\n" not in err
    assert not (tmp_path / "m2.json").exists()


def test_track_unknown_start_skips_an_unreadable_survey_walk(tmp_path, capsys):
    """A damaged neighbour trace costs its fingerprints, not the command (a new floor's folder
    may hold one)."""
    import shutil

    from deeplocnet.experiments import cli_track
    from deeplocnet.sites import cli_calibrate
    from deeplocnet.sites.apmap_calibration import _trace_id, trace_paths

    if not F1.is_dir():
        pytest.skip("site1/F1 data not present")
    floor = tmp_path / "F1"
    (floor / "path_data_files").mkdir(parents=True)
    for f in F1.iterdir():
        if f.is_file():
            shutil.copy(f, floor / f.name)
    paths = trace_paths(F1)[:4]
    for p in paths:
        shutil.copy(p, floor / "path_data_files" / p.name)
    (floor / "path_data_files" / "broken.txt.gz").write_bytes(b"\x1f\x8b not really gzip")
    amap = tmp_path / "apmap.json"
    assert cli_calibrate.main(["--floor", str(floor), "--traces", *[_trace_id(p) for p in paths[1:]],
                               "--out", str(amap), "--json"]) == 0
    capsys.readouterr()
    rc = cli_track.main(["--floor", str(floor), "--apmap", str(amap), "--trace", str(paths[0]), "--start",
                         "unknown", "--particles", "50", "--out", str(tmp_path / "u.csv"), "--json"])
    out = capsys.readouterr()
    assert rc == 0, out.err
    res = json.loads(out.out)
    assert res["fingerprints"] == "3 other traces of the floor (1 unreadable, skipped)"
    assert "broken.txt.gz" in out.err


def test_one_per_radio_matches_a_loop():
    from deeplocnet.experiments.trace_filters import one_per_radio, radio_groups

    rng = np.random.default_rng(0)
    g = rng.integers(0, 7, 20)
    z = rng.integers(-90, -40, (15, 20)).astype(float)   # whole dB: ties happen, the first column wins
    z[rng.random(z.shape) < 0.4] = np.nan
    ref = np.full_like(z, np.nan)
    for r in range(15):
        for gg in range(7):
            cols = [j for j in range(20) if g[j] == gg and np.isfinite(z[r, j])]
            if cols:
                best = max(cols, key=lambda j: (z[r, j], -j))
                ref[r, best] = z[r, best]
    np.testing.assert_array_equal(one_per_radio(z, g), ref)
    ids = radio_groups(["02:11:22:33:44:55", "06:11:22:33:44:55", "0a:11:22:33:44:55", "02:11:22:33:44:56"],
                       np.array([2437.0, 2437.0, 5180.0, 2437.0]))
    assert ids.tolist() == [0, 0, 1, 2]   # same radio; other band; other box


def test_unknown_start_takes_the_first_placeable_scans_wknn_fix() -> None:
    """first_fix: WKNN on the survey's fingerprints when there are any, else the AP model."""
    from types import SimpleNamespace

    from deeplocnet.experiments.traces import first_fix

    nan = np.nan
    z = np.array([[-60.0, nan, nan], [-60.0, -70.0, -80.0], [-50.0, -55.0, -65.0]])   # scan 0: 1 AP
    wifi = SimpleNamespace(n_scans=3, t=np.array([10.0, 11.0, 12.0]), matrix=lambda vocab, fresh_only: z)
    trace = SimpleNamespace(wifi=wifi)
    wknn = SimpleNamespace(vocab=["a", "b", "c"], locate=lambda q: np.array([[1.0, 2.0]]) + q[:, :1] * 0)
    loc = SimpleNamespace(amap=SimpleNamespace(bssids=["a", "b", "c"]), min_aps=3,
                          locate=lambda q: np.array([[7.0, 8.0]]))
    survey = SimpleNamespace(wknn=wknn, locator=lambda: loc)
    t, xy = first_fix(trace, survey)
    assert t == 11.0 and xy.tolist() == [1.0, 2.0]
    survey.wknn = None
    t, xy = first_fix(trace, survey)
    assert t == 11.0 and xy.tolist() == [7.0, 8.0]
