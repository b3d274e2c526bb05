"""sites/apmap_calibration.py: planted APs recovered from a simulated survey; robust loss vs NLOS."""

from __future__ import annotations

import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from deeplocnet.runtime.apmap import APMap
from deeplocnet.sites.apmap_calibration import (
    CalibrationConfig,
    fit_apmap,
    interpolate_positions,
    residuals,
    survey_readings,
)

W, H = 80.0, 50.0


def _survey(seed: int, n_traces: int = 12, m: int = 25, nlos_share: float = 0.25):
    """Random-walk survey traces (PhoneTrace-like) hearing m planted log-distance APs.

    Waypoints every 3 s, scans every 2 s; readings = A - 10 n log10(d) + N(0, 3^2),
    a share of them weakened by U(5, 20) dB (NLOS), heard when above -95 dBm;
    a third of each scan's readings marked cached with a wrong value (must be ignored).
    """
    rng = np.random.default_rng(seed)
    q = np.stack([rng.uniform(5, W - 5, m), rng.uniform(5, H - 5, m)], axis=1)
    a = rng.uniform(-45, -30, m)
    n = rng.uniform(2.0, 3.5, m)
    bssids = [f"02:00:00:00:{i // 256:02x}:{i % 256:02x}" for i in range(m)]
    traces = []
    for k in range(n_traces):
        n_wp = 40
        p = np.empty((n_wp, 2))
        p[0] = rng.uniform([5, 5], [W - 5, H - 5])
        heading = rng.uniform(0, 2 * np.pi)
        for i in range(1, n_wp):
            heading += rng.normal(0, 0.6)
            step = 4.0 * np.array([np.cos(heading), np.sin(heading)])
            nxt = p[i - 1] + step
            if not (0 < nxt[0] < W and 0 < nxt[1] < H):
                heading += np.pi
                nxt = np.clip(p[i - 1] - step, 1, [W - 1, H - 1])
            p[i] = nxt
        t0 = 1000.0 * k
        wp = np.column_stack([t0 + 3.0 * np.arange(n_wp), p])
        ts = t0 + np.arange(0.5, 3.0 * (n_wp - 1), 2.0)
        pos, _ = interpolate_positions(wp, ts)
        d = np.maximum(np.hypot(pos[:, None, 0] - q[None, :, 0], pos[:, None, 1] - q[None, :, 1]), 1.0)
        r = a - 10 * n * np.log10(d) + rng.normal(0, 3.0, d.shape)
        r -= (rng.random(d.shape) < nlos_share) * rng.uniform(5, 20, d.shape)
        heard = r > -95
        s_idx, b_idx = np.nonzero(heard)
        cached = rng.random(s_idx.shape[0]) < 0.33
        rssi = np.where(cached, -30.0, r[s_idx, b_idx])  # cached lines hold a stale, wrong value
        wifi = SimpleNamespace(t=ts, bssids=bssids, scan=s_idx, bssid=b_idx, rssi=rssi,
                               freq=np.full(s_idx.shape[0], 2437.0), cached=cached)
        traces.append(SimpleNamespace(waypoints=wp, wifi=wifi))
    return traces, q, a, n, bssids


def test_interpolate_positions():
    wp = np.array([[0.0, 0.0, 0.0], [10.0, 10.0, 0.0], [20.0, 10.0, 20.0]])
    xy, ok = interpolate_positions(wp, np.array([-1.0, 5.0, 15.0, 20.0, 21.0]))
    np.testing.assert_allclose(xy[1:4], [[5, 0], [10, 10], [10, 20]])
    assert ok.tolist() == [False, True, True, True, False]


def test_recovers_planted_aps():
    traces, q, a, n, bssids = _survey(0, nlos_share=0.1)
    rd = survey_readings(traces)
    assert rd.n > 5000 and (rd.rssi != -30.0).all()  # cached readings dropped
    t0 = time.perf_counter()
    amap = fit_apmap(rd, CalibrationConfig())
    assert time.perf_counter() - t0 < 5.0
    rows = amap.indices(bssids)
    assert (rows >= 0).all()
    err = np.hypot(*(amap.positions[rows] - q).T)
    # stated error (10 % NLOS, 3 dB noise, readings cut at -95 dBm): position median < 1 m, worst < 4 m;
    # level at 1 m median error < 3.5 dB, exponent < 0.3 (the cut-off biases both low a little)
    assert np.median(err) < 1.0 and err.max() < 4.0, err
    assert np.median(np.abs(amap.ref_dbm[rows] - a)) < 3.5
    assert np.median(np.abs(amap.exponent[rows] - n)) < 0.3
    assert all(amap.quality[i] == "ok" for i in rows)
    # the residual std sees through the NLOS share: near the 3 dB of the LOS noise
    assert np.median(amap.residual_std_db[rows]) < 4.0


def test_robust_loss_beats_least_squares_under_nlos():
    traces, q, a, n, bssids = _survey(1, nlos_share=0.35)
    rd = survey_readings(traces)
    errs = {}
    for loss in ("ls", "huber"):
        amap = fit_apmap(rd, CalibrationConfig(loss=loss))
        rows = amap.indices(bssids)
        errs[loss] = (np.median(np.hypot(*(amap.positions[rows] - q).T)),
                      np.median(np.abs(amap.ref_dbm[rows] - a)))
    # NLOS readings drag the least-squares level down; the Huber fit's level is closer
    assert errs["huber"][1] < errs["ls"][1], errs
    assert errs["huber"][0] < 1.5, errs


def test_held_out_residuals_and_flags():
    traces, q, a, n, bssids = _survey(2)
    amap = fit_apmap(survey_readings(traces[:8]), CalibrationConfig())
    res = residuals(amap, survey_readings(traces[8:]))
    ok = np.isfinite(res)
    assert ok.mean() > 0.8
    assert 1.5 < np.median(np.abs(res[ok])) < 4.5
    # an AP heard only twice is flagged few_readings and kept in the file
    tr = traces[0]
    few = SimpleNamespace(t=tr.wifi.t[:2], bssids=["ff:ff:ff:ff:ff:ff"], scan=np.array([0, 1]),
                          bssid=np.array([0, 0]), rssi=np.array([-60.0, -62.0]),
                          freq=np.array([5180.0, 5180.0]), cached=np.array([False, False]))
    amap2 = fit_apmap(survey_readings(traces[:8] + [SimpleNamespace(waypoints=tr.waypoints, wifi=few)]))
    i = amap2.index("ff:ff:ff:ff:ff:ff")
    assert amap2.quality[i] == "few_readings" and amap2.count[i] == 2 and amap2.freq_mhz[i] == 5180.0
    assert np.isfinite(amap2.positions).all()


def test_saves_and_loads(tmp_path):
    traces, *_ = _survey(3, n_traces=4, m=8)
    amap = fit_apmap(survey_readings(traces), CalibrationConfig(), floor="synthetic")
    amap.save(tmp_path / "m.json")
    b = APMap.load(tmp_path / "m.json")
    assert b.bssids == amap.bssids and b.floor == "synthetic" and b.meta["config"]["loss"] == "huber"


def test_bad_config_and_empty():
    with pytest.raises(ValueError, match="loss == 'l1'"):
        fit_apmap(survey_readings(_survey(4, n_traces=1, m=3)[0]), CalibrationConfig(loss="l1"))
    empty = SimpleNamespace(waypoints=np.zeros((0, 3)), wifi=SimpleNamespace(
        t=np.zeros(0), bssids=[], scan=np.zeros(0, int), bssid=np.zeros(0, int), rssi=np.zeros(0),
        freq=np.zeros(0), cached=np.zeros(0, bool)))
    with pytest.raises(ValueError, match="no usable readings"):
        fit_apmap(survey_readings([empty]))


F1 = Path("/work/shared/data/ilc2020/site1/F1")


@pytest.mark.skipif(not F1.is_dir(), reason="site1/F1 data not present")
def test_cli_calibrate(tmp_path, capsys):
    import json

    from deeplocnet.sites import cli_calibrate
    from deeplocnet.sites.apmap_calibration import _trace_id, trace_paths

    ids = [_trace_id(p) for p in trace_paths(F1)][:3]
    out = tmp_path / "apmap.json"
    assert cli_calibrate.main(["--floor", str(F1), "--traces", *ids, "--out", str(out), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    amap = APMap.load(out)
    assert res["bssids"] == amap.n_aps > 50 and res["traces"] == 3
    assert sum(res["quality"].values()) == amap.n_aps and res["quality"]["ok"] == int(amap.usable.sum())
    assert amap.floor == "site1/F1" and amap.meta["trace_ids"] == ids
    # errors: one line, exit 2
    assert cli_calibrate.main(["--floor", str(F1), "--traces", "nope", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "'nope' is not a trace" in err and "\n" not in err
    assert cli_calibrate.main(["--floor", str(tmp_path / "none"), "--out", str(out)]) == 2
    assert "no such folder" in capsys.readouterr().err
