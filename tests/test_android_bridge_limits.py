"""The bridge under issue 18: duplicate readings, motion noise per path walked, absurd configs,
answers that cannot be JSON, bytes that are not UTF-8.

Each case here failed on the bridge before (a traceback out of ``handle``, an
"internal error" answer, or a test that could not tell the strongest duplicate from
the weakest); the expected values are written out by hand.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from typing import Any

import numpy as np
import pytest

from deeplocnet.android_stub import Bridge
from deeplocnet.android_stub.protocol import (
    CONFIG_LIMITS,
    MAX_COORD_M,
    MAX_PAIRS,
    ProtocolError,
    Step,
    parse_line,
)
from deeplocnet.runtime import RangingModel

APS = [(0.0, 0.0), (10.0, 0.0), (0.0, 10.0), (10.0, 10.0), (5.0, 12.0)]
BSSIDS = [f"aa:bb:cc:00:00:{i:02x}" for i in range(len(APS))]


def config(**kw: Any) -> str:
    aps = kw.pop("aps", [{"bssid": b, "x": x, "y": y} for b, (x, y) in zip(BSSIDS, APS, strict=True)])
    return json.dumps({"type": "config", "aps": aps, "seed": 7, "n_particles": 500, **kw})


def levels(pos: tuple[float, float]) -> list[float]:
    rm = RangingModel()
    return [float(rm.rssi(math.dist(pos, p))) for p in APS]


def scan_line(t: float, results: list[dict[str, Any]]) -> str:
    return json.dumps({"type": "scan", "t": t, "results": results})


def answer(b: Bridge, line: str) -> dict[str, Any]:
    out = b.handle(line)
    assert out is not None
    got: dict[str, Any] = json.loads(out)
    return got


# -- duplicate readings -----------------------------------------------------------------

def test_duplicate_readings_keep_the_strongest_level_and_its_frequency() -> None:
    lv = levels((4.0, 6.0))
    others = [{"bssid": b, "level": v, "frequency": 2437} for b, v in zip(BSSIDS[1:], lv[1:], strict=True)]
    dups = [{"bssid": BSSIDS[0], "level": -75.0, "frequency": 2412},
            {"bssid": BSSIDS[0], "level": -52.0, "frequency": 5180},     # the strongest, in the middle
            {"bssid": BSSIDS[0], "level": -64.0, "frequency": 2462}]
    poses = {}
    for name, first in (("dups", dups), ("strongest", dups[1:2]), ("weakest", dups[:1]),
                        ("last", dups[2:])):
        b = Bridge()
        answer(b, config())
        poses[name] = answer(b, scan_line(1.0, first + others))
        assert b.filter is not None
        if name == "dups":
            assert b.filter.ranging.frequency_mhz[0] == 5180.0      # the strongest reading's
    assert poses["dups"]["n_used"] == 5
    assert poses["dups"] == poses["strongest"]
    assert poses["dups"] != poses["weakest"] and poses["dups"] != poses["last"]


# -- motion noise grows with the path walked since the last scan -------------------------

Move = tuple[str, float, float]   # ("motion", dx, dy) or ("step", length, heading)


@pytest.mark.parametrize("moves,path", [
    ([], 0.0),
    ([("motion", 1.0, 0.0)] * 4, 4.0),
    ([("motion", 2.0, 0.0), ("motion", -2.0, 0.0)], 4.0),   # back and forth: 4 m walked, none moved
    ([("motion", 0.3, 0.4)] * 10, 5.0),
    ([("step", 1.0, 0.0)] * 4, 4.0),                          # steps: the runtime's predict_step
    ([("step", 1.0, math.pi / 2), ("motion", 1.0, 0.0), ("step", 2.0, math.pi), ("step", 0.0, 1.0)],
     4.0),
])
def test_motion_noise_grows_with_the_path_walked(moves: list[Move], path: float) -> None:
    """Variance added at a scan = motion_floor_std^2 + motion_std^2 * path (the module docstring)."""
    floor, ms, n = 0.1, 0.5, 6000
    b = Bridge()
    answer(b, config(n_particles=n, initial_position=[5.0, 5.0], initial_std=1e-3,
                     motion_std=ms, motion_floor_std=floor))
    end = np.array([5.0, 5.0])
    for k, (kind, u, v) in enumerate(moves):
        if kind == "motion":
            line = {"type": "motion", "t": 0.1 * k, "dx": u, "dy": v}
            end += [u, v]
        else:
            line = {"type": "step", "t": 0.1 * k, "length": u, "heading": v}
            end += [u * math.cos(v), u * math.sin(v)]
        assert b.handle(json.dumps(line)) is None
    pose = answer(b, scan_line(2.0, []))              # nothing heard: the predict alone
    want = floor**2 + ms**2 * path
    cov = np.array(pose["cov"])
    np.testing.assert_allclose(np.diag(cov), [want, want], rtol=0.08)
    np.testing.assert_allclose([pose["x"], pose["y"]], end, atol=4 * math.sqrt(want / n) + 1e-3)
    # the path restarts at each scan: a second scan standing still adds the floor only
    again = np.array(answer(b, scan_line(3.0, []))["cov"])
    np.testing.assert_allclose(np.diag(again), [want + floor**2] * 2, rtol=0.08)


def test_step_heading_and_its_older_name() -> None:
    assert parse_line('{"type":"step","t":1,"length":0.5,"heading":1.0}') == Step(1.0, 0.5, 1.0)
    assert parse_line('{"type":"step","t":1,"length":0.5,"heading_rad":1.0}') == Step(1.0, 0.5, 1.0)
    assert parse_line('{"type":"step","t":1,"length":0.5,"heading":1.0,"heading_rad":1.0}').heading == 1.0
    for bad, word in (('"heading":1.0,"heading_rad":2.0', "give one"), ('"heading":null', "missing"),
                      ('"heading":"north"', "number")):
        with pytest.raises(ProtocolError, match=word):
            parse_line('{"type":"step","t":1,"length":0.5,' + bad + "}")


# -- configs with absurd numbers get a clear error, not a traceback ---------------------

def _aps(n: int) -> list[dict[str, Any]]:
    return [{"bssid": f"b{i}", "x": float(i), "y": 0.0} for i in range(n)]


BIG_INT = "9" * 400            # an integer > 1e308: json reads it, float() overflows
HUGE_INT = "9" * 5000          # more digits than Python converts (4300)

ABSURD = {
    "bounds 1e200": (config(bounds=[[-1e200, -1e200], [1e200, 1e200]]), "bounds"),
    "sensing_range 1e308": (config(sensing_range=1e308), "sensing_range"),
    "ap at 1e300": (config(aps=[{"bssid": "aa", "x": 1e300, "y": 0.0}, {"bssid": "bb", "x": 0, "y": 1}]),
                    "aps[0].x"),
    "initial_position 1e10": (config(initial_position=[1e10, 0.0]), "initial_position"),
    "motion_std 1e200": (config(motion_std=1e200), "motion_std"),
    "measurement_std 1e30": (config(measurement_std=1e30), "measurement_std"),
    "initial_std 1e300": (config(initial_std=1e300), "initial_std"),
    "ap_std 1e100": (config(algo="fastslam", ap_std=1e100), "ap_std"),
    "tx_power 1e308": (config(tx_power_dbm=-1e308), "tx_power_dbm"),
    "dim 2.0": (config(dim=2.0), "dim"),
    "dim true": (config(dim=True), "dim"),
    "1e6 particles x 64 aps": (config(aps=_aps(64), n_particles=1_000_000), "n_particles"),
    "int over 1e308 in x": ('{"type":"config","aps":[{"bssid":"a","x":' + BIG_INT + ',"y":0}]}', "aps[0].x"),
    "int over 1e308 in bounds": (config().replace('"seed"', '"bounds":[[0,0],[' + BIG_INT + ',5]],"seed"'),
                                 "bounds"),
    "int over 1e308 in sensing_range": (config().replace('"seed"', '"sensing_range":' + BIG_INT + ',"seed"'),
                                        "sensing_range"),
    "int of 5000 digits": ('{"type":"config","aps":[{"bssid":"a","x":' + HUGE_INT + ',"y":0}]}', "digits"),
    "int over 1e308 as t": ('{"type":"motion","t":' + BIG_INT + ',"dx":0,"dy":0}', "t"),
    "int over 1e308 as level": ('{"type":"scan","t":9,"results":[{"bssid":"aa","level":-' + BIG_INT + "}]}",
                                "level"),
}


@pytest.mark.parametrize("kind", sorted(ABSURD))
def test_absurd_numbers_get_a_clear_error_and_change_nothing(kind: str) -> None:
    line, field = ABSURD[kind]
    b = Bridge()
    answer(b, config())
    before = answer(b, scan_line(1.0, [{"bssid": BSSIDS[0], "level": -60.0}]))
    got = answer(b, line)                      # handle() must not raise
    assert "error" in got, got
    assert not got["error"].startswith("internal error"), got
    assert field in got["error"], got
    # the session goes on as configured before
    nxt = answer(b, scan_line(10.0, [{"bssid": BSSIDS[0], "level": -60.0}]))
    assert "x" in nxt and math.isfinite(nxt["x"]) and nxt["t"] == 10.0 and before["t"] == 1.0


def test_limits_are_physical_and_documented() -> None:
    """The bounds are named in one place, with units, and the largest values are accepted."""
    assert MAX_COORD_M >= 1e5 and MAX_PAIRS >= 3000 * 64
    b = Bridge()
    big = {k: hi for k, (_, hi) in CONFIG_LIMITS.items() if k != "ap_std"}
    ok = answer(b, config(aps=[{"bssid": "a", "x": -MAX_COORD_M, "y": 0.0},
                               {"bssid": "b", "x": MAX_COORD_M, "y": 1.0}],
                          n_particles=2, **big))
    assert ok.get("ok") == "config", ok
    pose = answer(b, scan_line(1.0, [{"bssid": "a", "level": -60.0}]))
    assert math.isfinite(pose["x"]) and all(math.isfinite(c) for row in pose["cov"] for c in row)


def test_an_answer_that_cannot_be_json_is_an_error_line_not_a_crash() -> None:
    """``json.dumps(..., allow_nan=False)`` runs inside the guard: a non-finite pose (from a
    runtime fault the limits did not foresee) answers an error, and the stream goes on."""
    b = Bridge()
    answer(b, config())
    assert b.filter is not None
    real = b.filter.estimate
    b.filter.estimate = lambda: (np.array([math.inf, 0.0]), np.eye(2))  # type: ignore[method-assign]
    bad = answer(b, scan_line(1.0, [{"bssid": BSSIDS[0], "level": -60.0}]))
    assert "error" in bad and bad["line"] == 2
    b.filter.estimate = real  # type: ignore[method-assign]
    assert "x" in answer(b, scan_line(2.0, [{"bssid": BSSIDS[0], "level": -60.0}]))


# -- bytes that are not UTF-8 -----------------------------------------------------------

def test_invalid_utf8_does_not_kill_the_stream() -> None:
    good_scan = scan_line(1.0, [{"bssid": b, "level": v} for b, v in zip(BSSIDS, levels((4.0, 6.0)),
                                                                            strict=True)])
    lines = [config().encode(),
             b'{"type":"scan","t":0.5,"results":[{"bssid":"\xff\xfe","level":-60}]}',   # in a string
             b"\xc3\x28\xa0\xa1 not json",                                              # bare
             good_scan.encode(),
             b'{"type":"scan","t":2,"results":[]}']
    # a strict decoder, as a UTF-8 locale gives (the C locale would hide the fault)
    env = {**os.environ, "PYTHONIOENCODING": "utf-8:strict"}
    res = subprocess.run([sys.executable, "-m", "deeplocnet.android_stub.bridge"],
                         input=b"\n".join(lines) + b"\n", capture_output=True, timeout=60, env=env)
    assert res.returncode == 0, res.stderr
    out = [json.loads(x) for x in res.stdout.decode().splitlines()]
    assert len(out) == 5, out
    assert out[0]["ok"] == "config"
    assert out[1]["n_unknown"] == 1 and out[1]["n_used"] == 0      # the mangled BSSID is unknown
    assert "error" in out[2] and out[2]["line"] == 3
    assert out[3]["n_used"] == 5 and "x" in out[4]
    assert b"1 errors" in res.stderr
