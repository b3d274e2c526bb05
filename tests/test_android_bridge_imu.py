"""The bridge's imu line: raw accelerometer and rotation-vector batches through the runtime's PDR.

A real trace (the phone demo's, site1/F1, OPPO PBCM10, 77 s) cut into batches of varying size must give the
steps of the offline PDR (``experiments.pdr_eval.run_pdr``) on the same samples, and the filter
the state that the equivalent step lines give. Bad batches answer one error line and change
nothing.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from deeplocnet.android_stub import Bridge
from deeplocnet.android_stub.protocol import MAX_IMU_SAMPLES, Imu, parse_line
from deeplocnet.runtime import RangingModel

APS = [(0.0, 0.0), (10.0, 0.0), (0.0, 10.0), (10.0, 10.0), (5.0, 12.0)]
BSSIDS = [f"aa:bb:cc:00:00:{i:02x}" for i in range(len(APS))]


def config(**kw: Any) -> str:
    aps = [{"bssid": b, "x": x, "y": y} for b, (x, y) in zip(BSSIDS, APS, strict=True)]
    return json.dumps({"type": "config", "aps": aps, "seed": 5, "n_particles": 300, **kw})


def scan(t: float, pos: tuple[float, float] = (4.0, 6.0)) -> str:
    rm = RangingModel()
    results = [{"bssid": b, "level": float(rm.rssi(math.dist(pos, p)))}
               for b, p in zip(BSSIDS, APS, strict=True)]
    return json.dumps({"type": "scan", "t": t, "results": results})


def answer(b: Bridge, line: str) -> dict[str, Any]:
    out = b.handle(line)
    assert out is not None, line[:80]
    got: dict[str, Any] = json.loads(out)
    return got


@pytest.fixture(scope="module")
def trace(shared_data: Path) -> Any:
    """The phone demo's trace in full (the shipped copy keeps 4 s of the rotation vector)."""
    from deeplocnet.sites.phone_trace import load_trace

    path = shared_data / "ilc2020/site1/F1/path_data_files/5dd9e7b29191710006b5705b.txt.gz"
    if not path.is_file():
        pytest.skip(f"{path} not found")
    return load_trace(path)


@pytest.fixture(scope="module")
def offline_steps(trace: Any) -> NDArray[np.float64]:
    from deeplocnet.experiments.pdr_eval import run_pdr

    steps = run_pdr(trace)[1]
    assert len(steps) > 100 and np.ptp(steps[:, 2]) > 3.0  # a walk with turns, not a toy
    return steps


def imu_lines(trace: Any, seed: int) -> list[str]:
    """The trace's accelerometer and rotation samples as imu lines, both streams cut at the same
    times, 0.02-35 s apart (1 to 1750 samples a stream; some batches hold one stream only)."""
    acc, rot = trace.accel[:, :4], trace.rotvec[:, :4]  # column 4 is the sensor's accuracy
    rng = np.random.default_rng(seed)
    t, t_end = min(acc[0, 0], rot[0, 0]) - 0.01, max(acc[-1, 0], rot[-1, 0])
    lines = []
    while t < t_end:
        span = rng.choice([0.02, 0.3, 1.0, 4.0, 35.0], p=[0.3, 0.3, 0.2, 0.15, 0.05])
        nxt = t + float(span * rng.uniform(0.5, 1.0))
        batch: dict[str, Any] = {"type": "imu", "t": nxt}
        for key, rows in (("acc", acc), ("rot", rot)):
            sel = rows[(rows[:, 0] > t) & (rows[:, 0] <= nxt)]
            if len(sel) or rng.random() < 0.5:  # an empty stream is sent as [] or left out
                batch[key] = sel.tolist()
        if "acc" not in batch and "rot" not in batch:
            batch["acc"] = []
        lines.append(json.dumps(batch))
        t = nxt
    return lines


def with_scans(lines: list[str]) -> list[str]:
    """A scan after every third line, at that line's time (both sessions get the same ones)."""
    out = []
    for i, line in enumerate(lines):
        out.append(line)
        if i % 3 == 2:
            out.append(scan(json.loads(line)["t"]))
    return out


@pytest.mark.parametrize("seed", [0, 1])
def test_batches_give_the_offline_steps_and_the_step_lines_state(
    trace: Any, offline_steps: NDArray[np.float64], seed: int
) -> None:
    lines = with_scans(imu_lines(trace, seed))
    b = Bridge()
    answer(b, config())
    got = [answer(b, line) for line in lines]
    assert not [a for a in got if "error" in a]
    steps = [a["steps"] for a in got if a.get("ok") == "imu"]
    assert len(steps) > 10 and min(map(len, steps)) == 0 and max(map(len, steps)) > 20
    # times, lengths and headings: the offline PDR's, to the last bit
    np.testing.assert_array_equal(np.array([s for batch in steps for s in batch]), offline_steps)

    # the same session with each imu line replaced by step lines of the offline steps it found
    ref = Bridge()
    answer(ref, config())
    done = 0
    ref_poses = []
    for line, a in zip(lines, got, strict=True):
        if a.get("ok") != "imu":
            ref_poses.append(answer(ref, line))
            continue
        t = json.loads(line)["t"]
        for _, length, heading in offline_steps[done: done + len(a["steps"])].tolist():
            step = {"type": "step", "t": t, "length": length, "heading": heading}
            assert ref.handle(json.dumps(step)) is None
        done += len(a["steps"])
    assert done == len(offline_steps)
    assert [a for a in got if "x" in a] == ref_poses
    assert b.filter is not None and ref.filter is not None
    for x, y in zip(b.filter.estimate(), ref.filter.estimate(), strict=True):
        np.testing.assert_array_equal(x, y)
    assert np.all(np.isfinite(b.filter.estimate()[0]))


def test_map_bearing_and_step_constant(trace: Any, offline_steps: NDArray[np.float64]) -> None:
    """``map_x_bearing`` 0 (the map's +x points north) turns every heading by -pi/2;
    ``weinberg_k`` scales every length."""
    b = Bridge()
    answer(b, config(map_x_bearing=0.0, weinberg_k=0.5))
    steps = np.array([s for line in imu_lines(trace, 2) for s in answer(b, line)["steps"]])
    np.testing.assert_array_equal(steps[:, 0], offline_steps[:, 0])
    np.testing.assert_allclose(steps[:, 1], offline_steps[:, 1] * 0.5 / 0.44, rtol=1e-12)
    np.testing.assert_allclose(steps[:, 2], offline_steps[:, 2] - math.pi / 2, rtol=0, atol=1e-12)


def test_reset_restarts_the_pdr(trace: Any) -> None:
    lines = imu_lines(trace, 3)[:6]
    b = Bridge()
    answer(b, config())
    first = [answer(b, line) for line in lines]
    assert sum(len(a["steps"]) for a in first) > 0
    assert answer(b, '{"type":"reset"}') == {"ok": "reset"}
    assert [answer(b, line) for line in lines] == first  # the same sample times are accepted again


def imu(t: float, acc: Any = None, rot: Any = None, **extra: Any) -> str:
    obj: dict[str, Any] = {"type": "imu", "t": t, **extra}
    if acc is not None:
        obj["acc"] = acc
    if rot is not None:
        obj["rot"] = rot
    return json.dumps(obj)


ACC = [[2.0 + i * 0.02, 0.1, 0.2, 9.8] for i in range(5)]
ROT = [[2.0 + i * 0.02, 0.0, 0.0, 0.7071, 0.7071] for i in range(5)]
# each with a word the error must name
BAD_BATCHES = {
    "no streams": (imu(3.0), "acc and/or rot"),
    "acc not a list": (imu(3.0, acc={"t": 1}), "acc"),
    "short row": (imu(3.0, acc=[[2.0, 0.1, 0.2]]), "acc[0]"),
    "long acc row": (imu(3.0, acc=[[2.0, 0.1, 0.2, 9.8, 1.0]]), "acc[0]"),
    "rows of two widths": (imu(3.0, rot=[[2.0, 0.0, 0.0, 0.7], [2.1, 0.0, 0.0, 0.7, 0.7]]), "rot[1]"),
    "NaN value": (imu(3.0, acc=[*ACC[:2], [2.1, math.nan, 0.0, 9.8]]), "acc[2][1]"),
    "inf time": (imu(3.0, rot=[[math.inf, 0.0, 0.0, 0.7]]), "rot[0][0]"),
    "string value": (imu(3.0, acc=[[2.0, "0.1", 0.2, 9.8]]), "acc[0][1]"),
    "bool value": (imu(3.0, acc=[[2.0, True, 0.2, 9.8]]), "acc[0][1]"),
    "time going back": (imu(3.0, acc=[ACC[1], ACC[0]]), "acc[1] t"),
    "repeated time": (imu(3.0, rot=[ROT[0], ROT[0]]), "rot[1] t"),
    "before the last batch": (imu(3.0, acc=[[1.99, 0.0, 0.0, 9.8]]), "previous imu line"),
    "milli-g": (imu(3.0, acc=[[2.5, 12.0, -40.0, 998.0]]), "acc[0][3]"),
    "rotation over 1": (imu(3.0, rot=[[2.5, 0.0, 0.0, 1.5]]), "rot[0][3]"),
    "too many samples": (imu(3.0, acc=[[2.5 + i * 1e-3, 0.0, 0.0, 9.8] for i in range(MAX_IMU_SAMPLES + 1)]),
                         "at most"),
    "line time going back": (imu(0.5, acc=[[2.5, 0.0, 0.0, 9.8]]), "before the previous line"),
}


@pytest.mark.parametrize("kind", sorted(BAD_BATCHES))
def test_a_bad_batch_answers_an_error_and_changes_nothing(kind: str) -> None:
    line, word = BAD_BATCHES[kind]
    prefix = [config(), scan(1.0), imu(1.5, acc=[[1.99, 0.1, 0.2, 9.8]], rot=[[1.99, 0.0, 0.0, 0.7071]])]
    walk = [[3.0 + i * 0.02, 0.0, 0.0, 9.8 + 4.0 * math.sin(2 * math.pi * 1.8 * i * 0.02)]
            for i in range(150)]
    suffix = [imu(6.0, acc=walk, rot=[[3.0, 0.0, 0.0, 0.7071, 0.7071]]), scan(7.0)]
    ref = Bridge()
    clean = [answer(ref, x) for x in prefix + suffix]
    assert len(clean[-2]["steps"]) >= 3  # the walk after the bad line makes steps
    b = Bridge()
    got = [answer(b, x) for x in [*prefix, line, *suffix]]
    err = got[3]
    assert set(err) == {"error", "line"} and err["line"] == 4, err
    assert word in err["error"] and not err["error"].startswith("internal"), err
    assert "\n" not in err["error"] and len(err["error"]) < 300
    assert got[:3] + got[4:] == clean
    assert b.filter is not None and np.all(np.isfinite(b.filter.estimate()[0]))


def test_the_largest_batch_is_accepted_and_the_limit_is_physical() -> None:
    assert MAX_IMU_SAMPLES * 0.02 >= 30.0  # 30 s at 50 Hz fit in one line
    n = MAX_IMU_SAMPLES
    b = Bridge()
    answer(b, config())
    rows = [[1.0 + i * 0.005, 0.0, 0.0, 9.8 + 3.0 * math.sin(2 * math.pi * 2.0 * i * 0.005)]
            for i in range(n)]
    got = answer(b, imu(20.0, acc=rows, rot=[[1.0 + i * 0.005, 0.0, 0.0, 0.5] for i in range(n)]))
    assert got["ok"] == "imu" and len(got["steps"]) > 15
    assert all(math.isfinite(v) for s in got["steps"] for v in s)


def test_parse_line_gives_an_imu_message() -> None:
    msg = parse_line(imu(3.0, acc=ACC[:2], rot=ROT[:1]))
    assert msg == Imu(3.0, tuple(tuple(r) for r in ACC[:2]), (tuple(ROT[0]),))
    assert parse_line(imu(3.0, rot=[[1, 0, 0, 0]])) == Imu(3.0, (), ((1.0, 0.0, 0.0, 0.0),))


def test_steps_before_the_first_rotation_sample_are_counted_not_applied() -> None:
    """Their heading is unknown: applying them at some default heading would move the cloud in
    a made-up direction. The answer counts them; the pose does not move; later steps apply."""
    walk = [[3.0 + i * 0.02, 0.0, 0.0, 9.8 + 4.0 * math.sin(2 * math.pi * 1.8 * i * 0.02)]
            for i in range(150)]
    b = Bridge()
    answer(b, config())
    answer(b, scan(1.0))
    assert b.filter is not None
    before = b.filter.particles.copy()
    got = answer(b, imu(6.0, acc=walk))
    assert got["steps"] == [] and got["no_heading"] >= 3, got
    np.testing.assert_array_equal(b.filter.particles, before)
    later = [[6.0 + r[0], *r[1:]] for r in walk]
    got = answer(b, imu(12.0, acc=later, rot=[[8.9, 0.0, 0.0, 0.7071, 0.7071]]))
    assert len(got["steps"]) >= 3 and "no_heading" not in got, got
