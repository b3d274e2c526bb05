"""The bridge's apmap config runs the real-phone filter (runtime/phone.py) on the shipped trace.

The demo trace (experiments/phone_demo_data) goes through the bridge as an app would send it:
step lines (the trace's PDR steps, gyro headings) and scan lines (each scan's fresh readings),
from the first waypoint on, with a config naming the shipped AP map and a floor-map file
written from the shipped GeoJSON floor. The construction and the random stream are those of
``experiments.trace_filters.filter_track`` (``runtime.phone.filter_kwargs``, one generator from
the seed, the same calls in the same order), so the track is identical, bit for bit.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from deeplocnet.android_stub.bridge import Bridge
from deeplocnet.android_stub.floor_map import write_floor_map
from deeplocnet.runtime import phone

DEMO = Path(__file__).resolve().parents[1] / "experiments" / "phone_demo_data"
SEED = 1    # deeplocnet demo's
# the scan answers alone, interpolated at the waypoints, against the demo's track (an estimate
# after every step too): measured 4.023 m against 4.052 m (seed 1)
SCAN_ONLY_TOLERANCE_M = 0.1


@pytest.fixture(scope="module")
def session(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    from deeplocnet.experiments.phone_demo import run_phone_demo
    from deeplocnet.experiments.traces import steps_of
    from deeplocnet.sites.phone_trace import load_trace

    folder = tmp_path_factory.mktemp("files")
    shutil.copy(DEMO / "apmap.json", folder / "apmap.json")
    write_floor_map(str(DEMO), str(folder / "floor_map.npz"))
    tr = load_trace(DEMO / "trace.txt.gz")
    steps = steps_of(tr, "gyro")
    t0 = float(tr.waypoints[0, 0])
    w = tr.wifi
    events: list[tuple[float, int, dict[str, Any]]] = []
    for j in np.flatnonzero(w.t >= t0).tolist():
        rows = np.flatnonzero((w.scan == j) & ~w.cached)
        results = [{"bssid": w.bssids[w.bssid[r]], "level": float(w.rssi[r]), "frequency": float(w.freq[r])}
                   for r in rows]
        events.append((float(w.t[j]), 1, {"type": "scan", "t": float(w.t[j]), "results": results}))
    for s in steps[steps[:, 0] > t0]:
        events.append((float(s[0]), 0, {"type": "step", "t": float(s[0]), "length": float(s[1]),
                                        "heading": float(s[2])}))
    events.sort(key=lambda e: (e[0], e[1]))      # a step before a scan at the same time, as filter_track
    demo = run_phone_demo(seed=SEED)
    config = {"type": "config", "apmap": "apmap.json", "floor_map": "floor_map.npz", "seed": SEED,
              "initial_position": tr.waypoints[0, 1:].tolist()}
    return {"folder": folder, "trace": tr, "lines": [json.dumps(e[2]) for e in events],
            "kinds": [e[1] for e in events], "config": json.dumps(config), "demo": demo}


def run(b: Bridge, lines: list[str]) -> list[dict[str, Any]]:
    out = [b.handle(line) for line in lines]
    return [json.loads(a) for a in out if a is not None]


def test_the_demo_trace_through_the_bridge_is_filter_track(session: dict[str, Any]) -> None:
    from deeplocnet.experiments.traces import Track, waypoint_errors

    b = Bridge(model_dir=session["folder"])
    ok = json.loads(b.handle(session["config"]) or "")
    assert ok["ok"] == "config" and ok["n_aps"] == 347 and ok["pose"] is True and ok["dim"] == 2
    tr, pf = session["trace"], session["demo"]["_tracks"]["pf"]
    t0 = float(tr.waypoints[0, 0])
    ts, xy, answers = [t0], [phone.mode_mean(b.filter.particles[:, :2], b.filter.w)], []
    for line, kind in zip(session["lines"], session["kinds"], strict=True):
        a = b.handle(line)
        if kind == 0:
            assert a is None
            xy.append(phone.mode_mean(b.filter.particles[:, :2], b.filter.w))
        else:
            ans = json.loads(a or "")
            assert "error" not in ans, ans
            answers.append(ans)
            if ans["n_used"] == 0:
                continue         # filter_track skips a scan with no mapped reading: no event
            xy.append(np.array([ans["x"], ans["y"]]))
        ts.append(json.loads(line)["t"])
    # every estimate, after every step and every scan, is filter_track's, bit for bit
    assert np.array_equal(np.array(ts), pf.t)
    assert np.array_equal(np.array(xy), pf.xy)
    # the app sees the scan answers only: their waypoint error is the demo's PF error within the tolerance
    scan_track = Track(np.array([t0] + [a["t"] for a in answers]),
                       np.array([tr.waypoints[0, 1:]] + [[a["x"], a["y"]] for a in answers]))
    mean = float(waypoint_errors(scan_track, tr.waypoints, tr.waypoints[0, 1:])[0].mean())
    assert abs(mean - session["demo"]["methods"]["pf"]["mean_m"]) < SCAN_ONLY_TOLERANCE_M, mean
    assert all(a["n_used"] <= phone.MAX_APS_PER_SCAN for a in answers)
    assert sum(a["n_unknown"] for a in answers) > 0    # the trace hears BSSIDs the map lacks


def test_reset_and_the_object_form_of_readings(session: dict[str, Any]) -> None:
    b = Bridge(model_dir=session["folder"])
    b.handle(session["config"])
    first = run(b, session["lines"])
    assert json.loads(b.handle('{"type":"reset"}') or "") == {"ok": "reset"}
    assert run(b, session["lines"]) == first            # reset: the same stream again
    compact = []
    for line in session["lines"]:
        m = json.loads(line)
        if m["type"] == "scan":
            levels: dict[str, float] = {}
            for r in m["results"]:           # {bssid: dBm}; a BSSID heard twice keeps its strongest
                levels[r["bssid"]] = max(r["level"], levels.get(r["bssid"], -np.inf))
            m["results"] = levels
        compact.append(json.dumps(m))
    b.handle('{"type":"reset"}')
    again = run(b, compact)

    def pose(a: dict[str, Any]) -> dict[str, Any]:   # n_unknown counts readings: a list repeats some
        return {k: v for k, v in a.items() if k != "n_unknown"}
    assert [pose(a) for a in again] == [pose(a) for a in first]


def test_invalid_levels_take_no_slot(session: dict[str, Any]) -> None:
    """A reading no chip reports is counted in n_rejected and does not push a real one out of
    the strongest 30."""
    b = Bridge(model_dir=session["folder"])
    b.handle(session["config"])
    scan = next(json.loads(x) for x in session["lines"] if json.loads(x)["type"] == "scan"
                and len(json.loads(x)["results"]) > 40)
    clean = json.loads(b.handle(json.dumps(scan)) or "")
    b.handle('{"type":"reset"}')
    amap_bssids = json.loads((DEMO / "apmap.json").read_text())["bssids"]
    scan["results"] += [{"bssid": bssid, "level": 5} for bssid in amap_bssids[:40]]
    noisy = json.loads(b.handle(json.dumps(scan)) or "")
    assert noisy["n_rejected"] == 40 and clean["n_rejected"] == 0
    keys = ("x", "y", "cov", "n_used")
    assert {k: noisy[k] for k in keys} == {k: clean[k] for k in keys}


def test_fastslam_unknown_start_and_motion_lines(session: dict[str, Any]) -> None:
    """FastSLAM over the map (AP std phone.AP_STD_M), the unknown start (no initial_position:
    the cloud over the floor map's free cells) and motion lines all answer finite poses."""
    b = Bridge(model_dir=session["folder"])
    cfg = json.loads(session["config"])
    for extra in ({"algo": "fastslam", "n_particles": 200}, {"n_particles": 500, "initial_position": None}):
        ok = json.loads(b.handle(json.dumps({**cfg, **extra})) or "")
        assert ok["ok"] == "config", ok
        answers = run(b, session["lines"][:80])
        assert answers and all(np.isfinite([a["x"], a["y"]]).all() for a in answers)
    t = json.loads(session["lines"][80])["t"]
    before = b.filter.particles.copy()
    assert b.handle(json.dumps({"type": "motion", "t": t, "dx": 0.5, "dy": 0.0})) is None
    assert np.array_equal(b.filter.particles, before)         # summed, applied at the next scan
    run(b, [json.dumps({"type": "scan", "t": t, "results": {}})])
    assert not np.array_equal(b.filter.particles, before)


def test_trace_filters_reads_the_one_declaration() -> None:
    """The experiments' filter is the bridge's: trace_filters holds no copy of the settings."""
    from deeplocnet.experiments import trace_filters as tf

    for name in ("MIN_DB_STD", "DB_STD_SCALE", "UNKNOWN_DB_STD_SCALE", "MAX_APS_PER_SCAN", "DB_DOF",
                 "START_STD_M", "MOTION_STD_M", "HEADING_STD", "INITIAL_HEADING_STD",
                 "INITIAL_SCALE_STD", "WALL_PENALTY", "AP_STD_M", "filter_options", "radio_groups",
                 "one_per_radio", "strongest", "mode_mean"):
        assert getattr(tf, name) is getattr(phone, name), name


# -- config errors: one error line, the previous session untouched ----------------------------

def config_with(session: dict[str, Any], **change: Any) -> str:
    cfg = {**json.loads(session["config"]), **change}
    return json.dumps({k: v for k, v in cfg.items() if v is not None})


@pytest.mark.parametrize(("change", "message"), [
    ({"apmap": "missing.json"}, "apmap 'missing.json' is not a file in the bridge's models folder"),
    ({"apmap": "../apmap.json"}, "apmap '../apmap.json' is not a file in the bridge's models folder"),
    ({"apmap": "link.json"}, "apmap 'link.json' is not a file in the bridge's models folder"),
    ({"apmap": "."}, "apmap '.' is not a file"),
    ({"apmap": ""}, "apmap == '', must be a file name"),
    ({"apmap": 3}, "apmap == 3, must be a file name"),
    ({"apmap": "broken.json"}, "apmap 'broken.json' is not a readable AP map"),
    ({"apmap": "floor_map.npz"}, "apmap 'floor_map.npz' is not a readable AP map"),
    ({"apmap": "unusable.json"}, "apmap 'unusable.json' has no usable AP"),
    ({"floor_map": "missing.npz"}, "floor_map 'missing.npz' is not a file in the bridge's models folder"),
    ({"floor_map": "../outside.npz"}, "floor_map '../outside.npz' is not a file"),
    ({"floor_map": "apmap.json"}, "floor_map 'apmap.json' is not a readable floor-map file"),
    ({"aps": [{"bssid": "a", "x": 0, "y": 0}]}, "give aps or apmap, not both"),
    ({"tx_power_dbm": -30, "path_loss_exponent": 3},
     "tx_power_dbm, path_loss_exponent does not apply with apmap"),
    ({"model": "lut.npz"}, "model does not apply with apmap"),
    ({"mode": "sc"}, "mode == 'sc', an apmap config takes mode 'nc'"),
    ({"dim": 3}, "dim == 3, an apmap config is 2D"),
    ({"bounds": [[0, 0], [10, 10]]}, "bounds does not apply with floor_map"),
    ({"n_particles": 60000}, "n_particles == 60000 x 30 readings per scan is 1800000 particle-AP pairs, "
                             "at most 1500000"),
    ({"n_particles": 5000, "algo": "fastslam"},
     "n_particles == 5000 x 347 APs (FastSLAM: a map per particle) is 1735000 particle-AP pairs, "
     "at most 1500000"),
    ({"pose": "yes"}, "pose == 'yes', must be true or false"),
    ({"initial_position": [1.0]}, "initial_position"),
])
def test_config_errors(session: dict[str, Any], tmp_path: Path, change: dict[str, Any], message: str) -> None:
    folder = tmp_path / "files"
    shutil.copytree(session["folder"], folder)
    (folder / "broken.json").write_text('{"schema": 1, "bssids": ["a"]')
    amap = json.loads((DEMO / "apmap.json").read_text())
    (folder / "unusable.json").write_text(json.dumps({**amap, "quality": ["edge"] * len(amap["quality"])}))
    shutil.copy(folder / "floor_map.npz", tmp_path / "outside.npz")
    os.symlink(DEMO / "apmap.json", folder / "link.json")      # a real AP map, outside the folder
    b = Bridge(model_dir=folder)
    b.handle(session["config"])
    expected = run(Bridge(model_dir=folder), [session["config"], *session["lines"][:60]])[1:]
    err = json.loads(b.handle(config_with(session, **change)) or "")
    assert set(err) == {"error", "line"} and message in err["error"], err
    assert run(b, session["lines"][:60]) == expected           # nothing lost: the old session goes on


def test_pose_flag_with_aps() -> None:
    """``pose`` also switches the runtime's pose states on for an aps config (off by default)."""
    aps = [{"bssid": "a", "x": 0, "y": 0}, {"bssid": "b", "x": 8, "y": 0}]
    for flag, expected in ((None, False), (True, True), (False, False)):
        b = Bridge()
        cfg = {"type": "config", "aps": aps, "n_particles": 50, "seed": 0, "pose": flag}
        assert json.loads(b.handle(json.dumps({k: v for k, v in cfg.items() if v is not None})) or "")["ok"]
        assert b.filter is not None and (b.filter.heading_offsets is not None) is expected


def test_floor_map_needs_apmap(session: dict[str, Any]) -> None:
    b = Bridge(model_dir=session["folder"])
    err = json.loads(b.handle(json.dumps({"type": "config", "floor_map": "floor_map.npz",
                                          "aps": [{"bssid": "a", "x": 0, "y": 0}]})) or "")
    assert "floor_map needs apmap" in err["error"]
    err = json.loads(b.handle('{"type":"config"}') or "")
    assert "aps must be a non-empty list" in err["error"] and "apmap" in err["error"]


def test_a_scan_object_with_a_bad_level(session: dict[str, Any]) -> None:
    b = Bridge(model_dir=session["folder"])
    b.handle(session["config"])
    for results, message in (({"aa:bb": "x"}, "results.aa:bb == 'x', must be a number"),
                             ({"aa:bb": None}, "results.aa:bb is missing"),
                             ({" ": -60}, "results.bssid == ' ', must be a non-empty string"),
                             (7, "must be a list or a {bssid: dBm} object")):
        err = json.loads(b.handle(json.dumps({"type": "scan", "t": 1e10, "results": results})) or "")
        assert message in err["error"], err
