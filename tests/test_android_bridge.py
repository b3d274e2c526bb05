"""The JSON-lines bridge: answers, bad lines, motion accumulation, the console script."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from deeplocnet.android_stub import Bridge
from deeplocnet.android_stub.protocol import ProtocolError, Scan, Step, parse_line
from deeplocnet.runtime import RangingModel

APS = [(0.0, 0.0), (10.0, 0.0), (0.0, 10.0), (10.0, 10.0), (5.0, 12.0)]
BSSIDS = [f"aa:bb:cc:00:00:{i:02x}" for i in range(len(APS))]


def config(**kw: Any) -> str:
    aps = [{"bssid": b, "x": x, "y": y} for b, (x, y) in zip(BSSIDS, APS, strict=True)]
    return json.dumps({"type": "config", "aps": aps, "seed": 7, "n_particles": 500, **kw})


def scan(t: float, pos: tuple[float, float] = (4.0, 6.0), extra: list[Any] | None = None) -> str:
    rm = RangingModel()
    results: list[Any] = [
        {"bssid": b, "level": float(rm.rssi(math.dist(pos, p))), "frequency": 2437}
        for b, p in zip(BSSIDS, APS, strict=True)
    ]
    return json.dumps({"type": "scan", "t": t, "results": results + (extra or [])})


def answers(bridge: Bridge, lines: list[str]) -> list[dict[str, Any]]:
    out = [bridge.handle(line) for line in lines]
    return [json.loads(a) for a in out if a is not None]


def test_scan_answers_a_finite_pose_near_the_truth() -> None:
    """Five noiseless scans at (4, 6), seed 7: 0.137 m off measured; allowed 1.3x that."""
    b = Bridge()
    ok = json.loads(b.handle(config()) or "")
    assert ok["ok"] == "config" and ok["dim"] == 2 and ok["n_aps"] == 5 and ok["nbytes"] > 0
    poses = answers(b, [scan(float(t)) for t in range(1, 6)])
    assert len(poses) == 5
    last = poses[-1]
    assert set(last) >= {"t", "x", "y", "z", "cov", "n_used"}
    assert last["z"] is None and last["n_used"] == 5 and last["n_unknown"] == 0
    assert math.dist((last["x"], last["y"]), (4.0, 6.0)) < 1.3 * 0.137
    cov = np.array(last["cov"])
    assert cov.shape == (2, 2) and np.all(np.linalg.eigvalsh(cov) >= 0)


def test_three_d_config_answers_z() -> None:
    aps = [{"bssid": b, "x": x, "y": y, "z": float(i % 2) * 3}
           for i, (b, (x, y)) in enumerate(zip(BSSIDS, APS, strict=True))]
    b = Bridge()
    assert json.loads(b.handle(json.dumps({"type": "config", "aps": aps, "seed": 1})) or "")["dim"] == 3
    b.handle('{"type":"motion","t":0.5,"dx":0.1,"dy":0.0,"dz":0.0}')
    pose = json.loads(b.handle(scan(1.0)) or "")
    assert math.isfinite(pose["z"]) and np.array(pose["cov"]).shape == (3, 3)


def test_unknown_bssids_are_ignored_and_counted_case_insensitively() -> None:
    b = Bridge()
    b.handle(config())
    extra = [{"bssid": "de:ad:be:ef:00:01", "level": -40, "frequency": 2412},
             {"bssid": "DE:AD:BE:EF:00:02", "level": -41}]
    pose = json.loads(b.handle(scan(1.0, extra=extra)) or "")
    assert pose["n_unknown"] == 2 and pose["n_used"] == 5
    upper = json.dumps({"type": "scan", "t": 2.0, "results": [
        {"bssid": BSSIDS[0].upper(), "level": -50, "frequency": 5180}]})
    assert json.loads(b.handle(upper) or "")["n_used"] == 1


def test_each_reading_sets_its_aps_frequency() -> None:
    b = Bridge()
    b.handle(config())
    line = json.dumps({"type": "scan", "t": 1.0, "results": [
        {"bssid": BSSIDS[0], "level": -50, "frequency": 5180},
        {"bssid": BSSIDS[1], "level": -50}]})
    b.handle(line)
    assert b.filter is not None
    np.testing.assert_array_equal(b.filter.ranging.frequency_mhz, [5180, 2437, 2437, 2437, 2437])
    # FSPL at 5180 MHz: the same level means a shorter range than at 2437 MHz
    d = b.filter.ranging.distance(np.full(5, -50.0))
    assert d[0] < d[1] and d[0] == pytest.approx(d[1] * 2437 / 5180)


def test_invalid_levels_are_rejected_by_the_runtime_and_counted() -> None:
    b = Bridge()
    b.handle(config())
    line = json.dumps({"type": "scan", "t": 1.0, "results": [
        {"bssid": BSSIDS[0], "level": 20}, {"bssid": BSSIDS[1], "level": -60}]})
    pose = json.loads(b.handle(line) or "")
    assert pose["n_rejected"] == 1 and pose["n_used"] == 1


def test_duplicate_readings_keep_the_strongest() -> None:
    b = Bridge()
    b.handle(config())
    line = json.dumps({"type": "scan", "t": 1.0, "results": [
        {"bssid": BSSIDS[0], "level": -70}, {"bssid": BSSIDS[0], "level": -50},
        {"bssid": BSSIDS[0], "level": -60}]})
    assert json.loads(b.handle(line) or "")["n_used"] == 1


def test_step_line_moves_along_its_heading() -> None:
    step = parse_line('{"type":"step","t":1,"length":2.0,"heading_rad":1.5707963267948966}')
    assert isinstance(step, Step)
    b = Bridge()
    b.handle(config(initial_position=[5.0, 5.0], initial_std=0.01, motion_floor_std=0.01,
                    motion_std=0.01))
    for k in range(3):
        assert b.handle(json.dumps({"type": "step", "t": k, "length": 1.0,
                                    "heading_rad": math.pi / 2})) is None
    pose = json.loads(b.handle('{"type":"scan","t":5,"results":[]}') or "")
    assert pose["n_used"] == 0
    assert pose["x"] == pytest.approx(5.0, abs=0.05) and pose["y"] == pytest.approx(8.0, abs=0.05)


def test_many_motion_lines_equal_their_sum() -> None:
    """Accumulation makes the result independent of the motion line rate (same seed)."""
    fine, coarse = Bridge(), Bridge()
    fine.handle(config())
    coarse.handle(config())
    t = 0.0
    for k in range(6):
        for _ in range(50):   # 50 lines of 4 cm ...
            t += 0.02
            fine.handle(json.dumps({"type": "motion", "t": t, "dx": 0.04, "dy": 0.0}))
        coarse.handle(json.dumps({"type": "motion", "t": t, "dx": 2.0, "dy": 0.0}))  # ... or one
        a = json.loads(fine.handle(scan(t + 0.01, pos=(1.0 + 1.5 * k, 5.0))) or "")
        c = json.loads(coarse.handle(scan(t + 0.01, pos=(1.0 + 1.5 * k, 5.0))) or "")
        assert a["x"] == pytest.approx(c["x"], abs=1e-9) and a["y"] == pytest.approx(c["y"], abs=1e-9)


BAD_LINES = {
    "not json": "{not json",
    "not an object": "[1, 2, 3]",
    "unknown type": '{"type":"teleport","t":3}',
    "no type": '{"t":3}',
    "t is a string": '{"type":"motion","t":"3","dx":0,"dy":0}',
    "t is NaN": '{"type":"motion","t":NaN,"dx":0,"dy":0}',
    "dx is a bool": '{"type":"motion","t":3,"dx":true,"dy":0}',
    "dy missing": '{"type":"motion","t":3,"dx":0.1}',
    "negative step": '{"type":"step","t":3,"length":-1,"heading_rad":0}',
    "huge motion": '{"type":"motion","t":3,"dx":1e300,"dy":0}',
    "heading is null": '{"type":"step","t":3,"length":1,"heading_rad":null}',
    "results not a list": '{"type":"scan","t":3,"results":{"bssid":"x"}}',
    "level is a string": '{"type":"scan","t":3,"results":[{"bssid":"aa","level":"-60"}]}',
    "bssid is a number": '{"type":"scan","t":3,"results":[{"bssid":12,"level":-60}]}',
    "result not an object": '{"type":"scan","t":3,"results":[-60]}',
    "out-of-order time": '{"type":"scan","t":1.5,"results":[]}',
    "out-of-order motion": '{"type":"motion","t":0.5,"dx":0,"dy":0}',
    "config typo": config().replace('"n_particles"', '"n_particle"'),
    "config no aps": '{"type":"config","aps":[]}',
    "config bad algo": config(algo="ekf"),
    "config bad mode": config(mode="soft"),
    "config bool particles": config(n_particles=True),
    "config duplicate bssid": json.dumps({"type": "config", "aps": [
        {"bssid": "aa", "x": 0, "y": 0}, {"bssid": "AA", "x": 1, "y": 1}]}),
    "config z for some": json.dumps({"type": "config", "dim": 3, "aps": [
        {"bssid": "aa", "x": 0, "y": 0, "z": 1}, {"bssid": "bb", "x": 1, "y": 1}]}),
    "config bad bounds": config(bounds=[[0, 0], [-1, 1]]),
    "config missing model": config(mode="sc", model="/nonexistent/lut.npz"),
}


@pytest.mark.parametrize("kind", sorted(BAD_LINES))
def test_every_bad_line_answers_an_error_and_changes_nothing(kind: str) -> None:
    prefix = [config(), scan(1.0), '{"type":"motion","t":2.0,"dx":0.5,"dy":0.2}']
    suffix = [scan(3.0), '{"type":"step","t":4,"length":0.7,"heading_rad":0.3}', scan(5.0)]
    clean = answers(Bridge(), prefix + suffix)
    b = Bridge()
    got = answers(b, [*prefix, BAD_LINES[kind], *suffix])
    errors = [a for a in got if "error" in a]
    assert len(errors) == 1, got
    assert isinstance(errors[0]["error"], str) and errors[0]["error"] and errors[0]["line"] == 4
    # the stream goes on exactly as if the bad line had never come
    assert [a for a in got if "error" not in a] == clean
    assert b.errors == 1 and b.scans == 3


def test_lines_before_any_config_are_errors() -> None:
    b = Bridge()
    for line in (scan(1.0), '{"type":"motion","t":1,"dx":0,"dy":0}', '{"type":"reset"}'):
        assert "config" in json.loads(b.handle(line) or "")["error"]
    assert "ok" in json.loads(b.handle(config()) or "")


def test_reset_replays_identically() -> None:
    lines = [scan(1.0), '{"type":"motion","t":2,"dx":1,"dy":0}', scan(3.0)]
    b = Bridge()
    b.handle(config())
    first = answers(b, lines)
    assert json.loads(b.handle('{"type":"reset"}') or "") == {"ok": "reset"}
    assert answers(b, lines) == first  # time restarts too: t = 1.0 is accepted again


@pytest.mark.parametrize("shipped", [False, True])
def test_classified_modes_without_a_model_say_so_and_nc_still_works(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, shipped: bool
) -> None:
    """Both branches, whatever this checkout ships: no default model (a clear error naming the
    way out) and a default model (used for sc/hc without a "model" key)."""
    from deeplocnet.runtime import Classifier

    lut = Classifier.load(_lut(tmp_path / "shipped.npz"))

    def load_default() -> Classifier:
        if not shipped:
            raise FileNotFoundError("no default model is shipped at runtime/models/default_lut.npz")
        return lut

    monkeypatch.setattr(Classifier, "load_default", staticmethod(load_default))
    b = Bridge()
    for mode in ("sc", "hc"):
        out = json.loads(b.handle(config(mode=mode)) or "")
        if shipped:
            assert out["ok"] == "config" and out["mode"] == mode
            assert b.filter is not None and b.filter.classifier is lut
        else:
            assert "classifier" in out["error"] and "'nc'" in out["error"]
            assert "the shipped default model" in out["error"] and "no default model" in out["error"]
    assert json.loads(b.handle(config(mode="nc")) or "")["mode"] == "nc"
    assert "x" in json.loads(b.handle(scan(1.0)) or "")


def _lut(path: Path) -> Path:
    axis = np.expm1(np.linspace(0.0, np.log1p(40.0), 9))
    g_de, g_dr = np.meshgrid(axis, axis, indexing="ij")
    p = (1.0 / (1.0 + np.exp(np.abs(g_dr - g_de) - 3.0))).astype(np.float32)
    meta = {"schema": 1, "kind": "lut", "axis_transform": "log1p", "max_error": 0.0, "source": {}}
    np.savez(path, de_axis=axis, dr_axis=axis, p_los=p, meta=np.array(json.dumps(meta)))
    return path


# metres off (4, 6) after four noiseless scans, seed 7, as measured; the test allows 1.3x
MEASURED_MODEL_ERROR = {("sc", "pf"): 0.538, ("sc", "fastslam"): 0.540, ("hc", "pf"): 1.534,
                        ("hc", "fastslam"): 1.479}


@pytest.mark.parametrize("mode", ["sc", "hc"])
@pytest.mark.parametrize("algo", ["pf", "fastslam"])
def test_classified_modes_with_a_model_file(tmp_path: Path, mode: str, algo: str) -> None:
    b = Bridge(model_dir=tmp_path)     # the model option is confined to this folder
    out = json.loads(b.handle(config(mode=mode, algo=algo, model=str(_lut(tmp_path / "l.npz")))) or "")
    assert out["ok"] == "config", out
    poses = answers(b, [scan(float(t)) for t in range(1, 5)])
    assert all(math.isfinite(p["x"]) and math.isfinite(p["y"]) for p in poses)
    assert math.dist((poses[-1]["x"], poses[-1]["y"]), (4.0, 6.0)) < 1.3 * MEASURED_MODEL_ERROR[mode, algo]


def test_parse_line_types() -> None:
    msg = parse_line('{"type":"scan","t":1,"results":[{"bssid":"AA:BB","level":-60,'
                     '"frequency":0,"SSID":"x"}],"extra":1}')
    assert isinstance(msg, Scan) and msg.results[0].bssid == "aa:bb"
    assert msg.results[0].frequency is None  # 0 MHz = unknown
    with pytest.raises(ProtocolError, match="n_particles"):
        parse_line(config(n_particles=-3))


def test_console_script_streams_and_exits_zero() -> None:
    lines = [config(), "garbage", scan(1.0), '{"type":"motion","t":2,"dx":1,"dy":0}', "",
             '{"type":"bogus"}', scan(3.0)]
    res = subprocess.run([sys.executable, "-m", "deeplocnet.android_stub.bridge"],
                         input="\n".join(lines) + "\n", capture_output=True, text=True,
                         timeout=60)
    assert res.returncode == 0, res.stderr
    out = [json.loads(x) for x in res.stdout.splitlines()]
    assert [("ok" in o, "error" in o, "x" in o) for o in out] == [
        (True, False, False), (False, True, False), (False, False, True),
        (False, True, False), (False, False, True)]
    assert "2 errors" in res.stderr
