"""Kidnapped device (issue 18): the ParticleFilter's ``kidnap_detection``.

The scenario the issue measured: a PF (1000 particles, nc) with 20 APs in a 60 m
square, 4 dB log-normal shadowing on the readings (the default RangingModel),
measurement_std 3 m, motion_std 0.5 m, a 2 m step and a scan per step, odometry
noise 0.3 m: it tracks at about 3.7 m mean error. After a 30 m jump (scan 40),
without detection it never comes back within 20 scans (8 of 8 seeds: mean error
8-17 m over scans 10-20 after the jump).

Measured with the defaults (threshold 0.3, fraction 0.2) over 24 seeds (0-23;
/tmp script, same simulation as here with 80-scan walks): 0 triggers over the
normal walks (0 of 24 x 80 scans); the jump caught in 22 of 24 walks, each once;
back within 1.5x its tracking error (3 scans in a row) within 10 scans in 19 of
24, median 5 scans. The test below runs the same scenario, jump at scan 25, and
asks more (back and staying back to the tenth scan): figures in its docstring; the
second test compares with the filter reset at the true position at the jump. On Table
II's paper preset, by contrast, detection on worsens every cell (runtime/_base.py).
"""

from __future__ import annotations

import numpy as np
import pytest

from deeplocnet.runtime import ParticleFilter, RangingModel

L = 60.0
JUMP_AT = 25


def walk(seed: int, n_scans: int, jump_at: int | None) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    aps = rng.uniform(0, L, (20, 2))
    ranging = RangingModel()
    pos, h = np.array([L / 2, L / 2]), rng.uniform(0, 2 * np.pi)
    truth, odo, scans = [], [], []
    for t in range(n_scans):
        h += rng.normal(0, 0.3)
        step = 2.0 * np.array([np.cos(h), np.sin(h)])
        if np.any(pos + step < 5) or np.any(pos + step > L - 5):
            h += np.pi
            step = -step
        pos = pos + step
        odo.append(step + rng.normal(0, 0.3, 2))
        if t == jump_at:
            for _ in range(100):
                a = rng.uniform(0, 2 * np.pi)
                cand = pos + 30.0 * np.array([np.cos(a), np.sin(a)])
                if np.all(cand > 5) and np.all(cand < L - 5):
                    break
            pos = cand
        d = np.linalg.norm(aps - pos, axis=1)
        r = np.asarray(ranging.rssi(np.maximum(d, 0.5))) + rng.normal(0, 4.0, 20)
        r[r < -95] = np.nan
        truth.append(pos.copy())
        scans.append(r)
    return aps, np.array(truth), np.array(odo), np.array(scans)


def run(seed: int, n_scans: int, jump_at: int | None, **kw: object) -> tuple[np.ndarray, ParticleFilter]:
    aps, truth, odo, scans = walk(seed, n_scans, jump_at)
    f = ParticleFilter(aps, n_particles=1000, measurement_std=3.0, motion_std=0.5,
                       initial_position=truth[0], initial_std=1.0, seed=seed,
                       bounds=[[0, 0], [L, L]], **kw)
    err = []
    for t in range(n_scans):
        if t:
            f.predict(odo[t])
        f.update(scans[t])
        err.append(float(np.linalg.norm(f.estimate()[0] - truth[t])))
    return np.array(err), f


SEEDS = range(24)


def back_after(err: np.ndarray) -> int:
    """Scans after the jump from which the error stays below 1.5x the tracking error
    (scans 5-24, at least 2 m) up to the tenth; 99: not back."""
    track = max(float(np.mean(err[5:JUMP_AT])), 2.0)
    ok = [j for j in range(1, 11) if np.all(err[JUMP_AT + j: JUMP_AT + 11] < 1.5 * track)]
    return ok[0] if ok else 99


def test_kidnap_caught_and_no_false_triggers_over_24_seeds() -> None:
    """Measured with these seeds: 0 triggers over 24 normal 80-scan walks (1920 scans);
    the jump caught in 23 of 24 (each once); back within 10 scans (and staying) in 16 of
    24 (1, 1, 1, 2, 2, 3, 5, 7, 7, 7, 8, 9, 10, 10, 10, 10 scans), so the issue's target
    (every run back within 10) is not met: the other 8 are still off 10 scans on;
    kidnap_fraction 0.4 gives the same 16. Without detection: back in 0 of 24."""
    false, caught, back, back_off = 0, 0, 0, 0
    for seed in SEEDS:
        _, f = run(seed, 80, None, kidnap_detection=True)
        false += f.n_kidnaps
        err, f = run(seed, JUMP_AT + 11, JUMP_AT, kidnap_detection=True)
        caught += f.n_kidnaps >= 1
        back += back_after(err) <= 10
        err, f = run(seed, JUMP_AT + 11, JUMP_AT)
        assert f.n_kidnaps == 0
        back_off += back_after(err) <= 10
    assert false == 0
    assert caught >= 22
    assert back >= 14, back
    assert back_off <= 2, back_off


def test_error_after_the_jump_against_a_filter_reset_at_the_truth() -> None:
    """The independent reference: the same filter reset at the true position at the jump
    (what it could do knowing the jump). Mean error over scans 6-10 after the jump, 24
    seeds, measured: reset 3.52 m, detection 4.95 m, no detection 19.8 m (bounds 1.3x)."""
    reset, detect, none = [], [], []
    for seed in SEEDS:
        aps, truth, odo, scans = walk(seed, JUMP_AT + 11, JUMP_AT)
        for out, kw in ((reset, {}), (detect, {"kidnap_detection": True}), (none, {})):
            f = ParticleFilter(aps, n_particles=1000, measurement_std=3.0, motion_std=0.5,
                               initial_position=truth[0], initial_std=1.0, seed=seed,
                               bounds=[[0, 0], [L, L]], **kw)
            err = []
            for t in range(JUMP_AT + 11):
                if t:
                    f.predict(odo[t])
                if out is reset and t == JUMP_AT:
                    f.reset(initial_position=truth[t], initial_std=1.0)
                f.update(scans[t])
                err.append(float(np.linalg.norm(f.estimate()[0] - truth[t])))
            out.append(np.mean(err[JUMP_AT + 6:]))
    assert np.mean(reset) < 1.3 * 3.52
    assert np.mean(detect) < 1.3 * 4.95, np.mean(detect)
    assert np.mean(none) > 19.8 / 1.3


def test_off_by_default() -> None:
    f = ParticleFilter(np.arange(6.0).reshape(3, 2), n_particles=10)
    assert f.kidnap_detection is False and f.n_kidnaps == 0


@pytest.mark.parametrize("likelihood", ["range", "db"])
def test_per_ap_ranging_parameters(likelihood: str) -> None:
    """The misfit ranges only the usable readings, with per-AP parameters (the first
    version ranged the (k,) heard readings with (M,) parameters: a broadcast error in
    Table II's grid, whose FastSLAM prior map has per-AP transmit powers)."""
    aps, truth, odo, scans = walk(2, 14, None)
    tx = np.linspace(-3.0, 3.0, 20)
    f = ParticleFilter(aps, n_particles=200, seed=0, kidnap_detection=True, likelihood=likelihood,
                       ranging=RangingModel(tx_power_dbm=tx), initial_position=truth[0])
    scans[:, :5] = np.nan                     # some APs unheard: k < M
    scans[3, 7] = 5.0                         # an unusable reading
    for t in range(14):
        f.predict(odo[t])
        f.update(scans[t])
    assert np.all(np.isfinite(f.estimate()[0]))


def test_keywords_are_checked() -> None:
    aps = np.zeros((3, 2)) + np.arange(3)[:, None]
    for kw, name in ((dict(kidnap_detection=1), "kidnap_detection"),
                     (dict(kidnap_threshold=0.0), "kidnap_threshold"),
                     (dict(kidnap_fraction=1.5), "kidnap_fraction")):
        with pytest.raises(ValueError, match=name):
            ParticleFilter(aps, n_particles=10, **kw)
