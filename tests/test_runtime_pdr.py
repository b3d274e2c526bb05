"""runtime.pdr: exact step count on a synthetic walk, chunking and bad samples, Weinberg's closed
form, the rotation-vector heading against an independent quaternion rotation, and a real trace's
steps x length against the distance between its waypoints."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from deeplocnet.runtime.pdr import (
    HEADING_RING,
    PDR,
    WEINBERG_K,
    StepDetector,
    azimuth_from_rotation_vector,
    heading_from_rotation_vector,
    weinberg_length,
)

G = 9.80665


def synthetic_walk(
    rng: np.random.Generator, segments: tuple[tuple[int, float], ...] = ((20, 1.7), (15, 2.0), (12, 1.5)),
    pause_s: float = 3.0, rate: float = 50.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Walking bouts (n steps at f Hz) between pauses; each step one bump 2A sin^2 of the
    magnitude (A in 3..5 m/s^2), samples 50 Hz +-10 % jitter, a random phone tilt, 0.05 m/s^2 noise.
    Returns sample times, (n, 3) accelerations and the planned peak times."""
    ts: list[float] = []
    mags: list[float] = []
    peaks: list[float] = []
    t = 0.0

    def stand(dur: float) -> None:
        nonlocal t
        for _ in range(int(dur * rate)):
            ts.append(t)
            mags.append(0.0)
            t += rng.uniform(0.9, 1.1) / rate

    stand(2.0)
    for n_steps, f in segments:
        for _ in range(n_steps):
            a, t0, dur = rng.uniform(3.0, 5.0), t, 1.0 / f
            peaks.append(t0 + dur / 2)
            while t < t0 + dur:
                ts.append(t)
                mags.append(2 * a * math.sin(math.pi * (t - t0) / dur) ** 2)
                t += rng.uniform(0.9, 1.1) / rate
        stand(pause_s)
    u = rng.normal(size=3)
    u /= np.linalg.norm(u)
    acc = (G + np.array(mags))[:, None] * u[None, :] + rng.normal(0, 0.05, (len(ts), 3))
    return 1.7e9 + np.array(ts), acc, 1.7e9 + np.array(peaks)


@pytest.mark.parametrize("seed", range(6))
def test_synthetic_walk_exact_count(seed: int) -> None:
    t, acc, peaks = synthetic_walk(np.random.default_rng(seed))
    det = StepDetector()
    ts, amax, amin = det.feed(t, acc[:, 0], acc[:, 1], acc[:, 2])
    assert len(ts) == len(peaks) == 47 == det.n_steps
    # a first-order 2 Hz low-pass lags a 1.5-2 Hz bump by 55-70 ms; the peak is a sample time
    lag = ts - peaks
    assert np.all((lag > 0.0) & (lag < 0.12)), lag
    assert np.all(np.isin(ts, t))
    assert np.all(amax - amin > 2.0) and det.n_bad == 0 and det.n_samples == len(t)


def test_standing_still_gives_no_step(rng: np.random.Generator) -> None:
    t = 1.7e9 + np.arange(3000) * 0.02
    acc = np.array([0.3, 0.2, G])[None, :] + rng.normal(0, 0.3, (3000, 3))  # a shaky hand, 1 min
    ts, _, _ = StepDetector().feed(t, *acc.T)
    assert len(ts) == 0


def test_chunks_do_not_matter(rng: np.random.Generator) -> None:
    t, acc, _ = synthetic_walk(np.random.default_rng(7))
    whole = StepDetector().feed(t, *acc.T)
    det = StepDetector()
    parts: list[tuple[np.ndarray, ...]] = []
    i = 0
    while i < len(t):
        j = i + int(rng.integers(1, 80))
        parts.append(det.feed(t[i:j], acc[i:j, 0], acc[i:j, 1], acc[i:j, 2]))
        i = j
    for k in range(3):
        np.testing.assert_array_equal(np.concatenate([p[k] for p in parts]), whole[k])
    # one sample at a time, as scalars
    det1 = StepDetector()
    one = [det1.feed(float(a), float(b), float(c), float(d))[0] for a, b, c, d in zip(t, *acc.T, strict=True)]
    np.testing.assert_array_equal(np.concatenate(one), whole[0])


def test_bad_samples_skipped_and_counted() -> None:
    t, acc, _ = synthetic_walk(np.random.default_rng(1))
    clean = StepDetector().feed(t, *acc.T)[0]
    acc_bad = acc.copy()
    t_bad = t.copy()
    idx = np.arange(100, len(t), 97)
    acc_bad[idx[0::3], 0] = np.nan
    acc_bad[idx[1::3], 2] = np.inf
    t_bad[idx[2::3]] = t_bad[idx[2::3] - 1]  # a repeated time stamp
    det = StepDetector()
    got = det.feed(t_bad, *acc_bad.T)[0]
    assert det.n_bad == len(idx) and det.n_samples == len(t) - len(idx)
    assert len(got) == len(clean)
    assert np.max(np.abs(got - clean)) <= 0.021  # within one sample
    for v in (det._f, det._f_prev, det._valley, det._swing_avg):
        assert not math.isnan(v)


def test_gap_restarts_the_filter() -> None:
    t, acc, peaks = synthetic_walk(np.random.default_rng(2), segments=((10, 1.8),), pause_s=0.5)
    t2 = np.concatenate([t, t + (t[-1] - t[0]) + 30.0])  # the same walk again after a 30 s gap
    acc2 = np.concatenate([acc, acc])
    ts = StepDetector().feed(t2, *acc2.T)[0]
    assert len(ts) == 20


def test_parameters_validated() -> None:
    with pytest.raises(ValueError, match=r"lowpass_hz == -1"):
        StepDetector(lowpass_hz=-1)
    with pytest.raises(ValueError, match=r"adapt_frac == 1.5"):
        StepDetector(adapt_frac=1.5)
    with pytest.raises(ValueError, match=r"k == 0"):
        PDR(k=0)
    with pytest.raises(ValueError, match="one length"):
        StepDetector().feed([1.0, 2.0], [0.0], [0.0], [9.8])


def test_weinberg_closed_form() -> None:
    np.testing.assert_allclose(weinberg_length(11.0, -5.0, 0.5), 0.5 * 2.0)
    np.testing.assert_allclose(weinberg_length([1.0, 2.0, np.nan], [2.0, 1.0, 0.0], 1.0), [0.0, 1.0, 0.0])
    assert float(weinberg_length(3.0, 2.0)) == pytest.approx(WEINBERG_K)


def _phone_top(q: np.ndarray) -> tuple[float, float, float]:
    """Independent of Android's matrix: the phone's +y axis rotated into the world (east, north,
    up) by the quaternion, as the Hamilton product q v q*."""
    x, y, z, w = q

    def mul(a: tuple[float, ...], b: tuple[float, ...]) -> tuple[float, ...]:
        aw, ax, ay, az = a
        bw, bx, by, bz = b
        return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)

    _, east, north, up = mul(mul((w, x, y, z), (0.0, 0.0, 1.0, 0.0)), (w, -x, -y, -z))
    return east, north, up


def test_heading_convention_hand_cases() -> None:
    # flat, top to north: azimuth 0, map heading +y = pi/2
    assert float(azimuth_from_rotation_vector(0, 0, 0)) == 0.0
    assert float(heading_from_rotation_vector(0, 0, 0)) == pytest.approx(math.pi / 2)
    # turned 90 degrees to the left (about +z, up): top to west: azimuth -90 deg, heading pi
    s, c = math.sin(math.pi / 4), math.cos(math.pi / 4)
    assert math.degrees(float(azimuth_from_rotation_vector(0, 0, s, c))) == pytest.approx(-90.0)
    assert float(heading_from_rotation_vector(0, 0, s)) == pytest.approx(math.pi)
    # turned right to east: heading 0; tilted 30 degrees about x (pitch) keeps the azimuth
    assert float(heading_from_rotation_vector(0, 0, -s, c)) == pytest.approx(0.0, abs=1e-12)
    p = math.radians(15)
    assert float(heading_from_rotation_vector(math.sin(p), 0, 0)) == pytest.approx(math.pi / 2)


def test_heading_matches_quaternion_rotation(rng: np.random.Generator) -> None:
    q = rng.normal(size=(500, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[q[:, 3] < 0] *= -1  # w >= 0, as Android's 3-value rotation vector implies
    top = np.array([_phone_top(r) for r in q])
    ref = np.arctan2(top[:, 0], top[:, 1])  # bearing of the top, clockwise from north
    ok = np.abs(top[:, 2]) < 0.95  # not standing on its top or bottom edge (azimuth undefined)
    az3 = azimuth_from_rotation_vector(q[:, 0], q[:, 1], q[:, 2])  # w implied
    az4 = azimuth_from_rotation_vector(q[:, 0], q[:, 1], q[:, 2], q[:, 3])
    for az in (az3, az4):
        d = np.angle(np.exp(1j * (az - ref)))
        assert np.max(np.abs(d[ok])) < 1e-9


def test_heading_unwrapped() -> None:
    ang = np.linspace(0, 4 * np.pi, 200)  # two full turns to the left
    z, w = np.sin(ang / 2), np.cos(ang / 2)
    sgn = np.where(w < 0, -1.0, 1.0)  # a w >= 0 quaternion of the same rotation
    h = heading_from_rotation_vector(0 * z, 0 * z, z * sgn, w * sgn)
    np.testing.assert_allclose(h, np.pi / 2 + ang, atol=1e-9)


def test_pdr_events_heading_and_length() -> None:
    t, acc, peaks = synthetic_walk(np.random.default_rng(4), segments=((20, 1.8),))
    pdr = PDR(k=0.5)
    early = pdr.feed_accel(t[:100], *acc[:100].T)  # before any rotation sample
    assert early == []
    yaw = math.radians(30)  # turned 30 deg left of north: map heading 120 deg
    rt = np.arange(t[0], t[-1], 0.02)
    pdr.feed_rotation(rt, 0 * rt, 0 * rt, np.full(rt.size, math.sin(yaw / 2)))
    pdr.feed_rotation([rt[-1] + 1, np.nan], [0.0, 0.0], [0.0, 0.0], [np.nan, 0.1])  # both bad
    assert pdr.n_bad_rotation == 2
    ev = pdr.feed_accel(t[100:], *acc[100:].T)
    det = StepDetector()
    ts, amax, amin = det.feed(t, *acc.T)
    assert [e.t for e in ev] == ts.tolist() and len(ev) == 20
    np.testing.assert_allclose([e.length for e in ev], weinberg_length(amax, amin, 0.5))
    np.testing.assert_allclose([e.heading for e in ev], math.radians(120), atol=1e-9)
    assert pdr.distance_m == pytest.approx(sum(e.length for e in ev))
    assert pdr.nbytes == 2 * HEADING_RING * 8
    assert pdr.n_steps_without_heading == 0 and pdr.n_bad_accel == 0


def test_pdr_step_without_heading_counted() -> None:
    t, acc, _ = synthetic_walk(np.random.default_rng(5), segments=((5, 1.8),))
    pdr = PDR()
    ev = pdr.feed_accel(t, *acc.T)
    assert len(ev) == 5 and all(e.heading == 0.0 for e in ev) and pdr.n_steps_without_heading == 5


# measured with experiments/pdr_eval.py: per-trace ratio on site1/F1 p10-p90 0.91-1.13 (104 traces)
REAL = ["5dd9e7aac5b77e0006b1732b", "5dd9e7b29191710006b5705b", "5dd9e7c1c5b77e0006b17333"]


def test_real_traces_steps_times_length_vs_waypoints(shared_data: Path) -> None:
    from deeplocnet.experiments.pdr_eval import trace_report
    from deeplocnet.sites.phone_trace import load_trace

    reps = [trace_report(load_trace(shared_data / "ilc2020/site1/F1/path_data_files" / f"{r}.txt.gz"))
            for r in REAL]
    for r in reps:  # measured 1.031, 1.007, 1.007
        assert 0.85 <= r["ratio"] <= 1.15, r
        assert 1.1 < r["steps"] / r["distance_m"] < 2.0  # 0.5-0.9 m a step
    total = sum(r["length_m"] for r in reps) / sum(r["distance_m"] for r in reps)
    assert 0.92 <= total <= 1.08
    errs = np.abs(np.concatenate([r["heading_err_deg"] for r in reps]))
    assert len(errs) >= 8 and np.median(errs) < 20.0
