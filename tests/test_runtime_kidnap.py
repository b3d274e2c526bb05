"""Kidnapped device (issue 18): the ParticleFilter's ``kidnap_detection``.

The scenario the issue measured: a PF (1000 particles, nc) with 20 APs in a 60 m
square, 4 dB log-normal shadowing on the readings (the default RangingModel),
measurement_std 3 m, motion_std 0.5 m, a 2 m step and a scan per step, odometry
noise 0.3 m: it tracks at about 3.7 m mean error. A 30 m jump at scan 25.

"Back to its tracking accuracy within 10 scans" (the issue's target), defined here:
the mean error over scans 10-14 after the jump is below 1.3x that of the same filter
reset at the true position (initial_std 1 m) at the jump, same scans, same seed. The
criterion is noisy per run: the reset filter run with another seed meets it in 21 of
these 24 seeds, and one reset with a 5 m spread (about what one scan tells) in 20.

Measured, seeds 0-23 (the tests below), threshold 12 and fraction 0.2: the jump caught
in 24 of 24, each at the jump's own scan (seed 19 also fires 5 scans before it: the one
false trigger of its normal walk, below); back within 10 scans in 20 of 24 (mean error
6.1 m one scan after the jump, 4.2 m ten after, against 3.7 m reset at the truth);
without detection in 0 of 24. Seeds 100-123 (not used to set anything):
caught 24 of 24, back in 21. Normal 80-scan walks: 1 trigger in 24 walks (seed 19),
mean error 3.76 m on against 3.74 m off. The first version (a uniform re-scatter, the
misfit's rise alone) was back in about half the runs and fired on Table II's walks.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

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


def reset_run(seed: int, n_scans: int, std: float, filter_seed: int | None = None) -> np.ndarray:
    """The reference: the filter reset at the true position (spread ``std``) at the jump."""
    aps, truth, odo, scans = walk(seed, n_scans, JUMP_AT)
    f = ParticleFilter(aps, n_particles=1000, measurement_std=3.0, motion_std=0.5,
                       initial_position=truth[0], initial_std=1.0,
                       seed=seed if filter_seed is None else filter_seed,
                       bounds=[[0, 0], [L, L]])
    err = []
    for t in range(n_scans):
        if t:
            f.predict(odo[t])
        if t == JUMP_AT:
            f.reset(initial_position=truth[t], initial_std=std)
        f.update(scans[t])
        err.append(float(np.linalg.norm(f.estimate()[0] - truth[t])))
    return np.array(err)


def is_back(err: np.ndarray, reference: np.ndarray) -> bool:
    """Scans 10-14 after the jump: mean error below 1.3x the reference's (module docstring)."""
    window = slice(JUMP_AT + 10, JUMP_AT + 15)
    return bool(np.mean(err[window]) < 1.3 * np.mean(reference[window]))


def test_back_within_10_scans() -> None:
    """Measured with these seeds: caught 24 of 24 (at the jump's scan), back in 20 of 24;
    without detection 0 of 24; the reset filter with another seed 21 of 24, with a 5 m
    spread 20 of 24. Mean error 10 scans after the jump: 4.22 m, against 3.66 m reset at
    the truth (1 m spread)."""
    caught, back, back_off, back_again, back_wide, at_10, ref_10 = 0, 0, 0, 0, 0, [], []
    n = JUMP_AT + 15
    for seed in SEEDS:
        reference = reset_run(seed, n, 1.0)
        err, f = run(seed, n, JUMP_AT, kidnap_detection=True)
        caught += f.n_kidnaps >= 1
        back += is_back(err, reference)
        err_off, f = run(seed, n, JUMP_AT)
        assert f.n_kidnaps == 0
        back_off += is_back(err_off, reference)
        back_again += is_back(reset_run(seed, n, 1.0, filter_seed=seed + 1000), reference)
        back_wide += is_back(reset_run(seed, n, 5.0), reference)
        at_10.append(err[JUMP_AT + 10])
        ref_10.append(reference[JUMP_AT + 10])
    assert caught >= 23, caught
    assert back >= 19, back
    assert back_off <= 2, back_off
    assert back_again >= 19 and back_wide >= 18, (back_again, back_wide)
    assert np.mean(at_10) < 1.3 * 4.22 and np.mean(ref_10) < 1.3 * 3.66


def test_normal_walks_trigger_rarely_and_cost_nothing() -> None:
    """Measured with these seeds: 1 trigger over 24 normal 80-scan walks (1920 scans; seed
    19: the re-drawn particles land where the cloud is); mean error (scans 10-79) 3.76 m on,
    3.74 m off. Seeds 100-123: no trigger, 3.96 m on, 4.00 m off."""
    false, on, off = 0, [], []
    for seed in SEEDS:
        err, f = run(seed, 80, None, kidnap_detection=True)
        false += f.n_kidnaps
        on.append(np.mean(err[10:]))
        off.append(np.mean(run(seed, 80, None)[0][10:]))
    assert false <= 1, false
    assert np.mean(on) < 1.05 * np.mean(off)


def test_buffers_are_counted() -> None:
    """The re-draw's buffers are sized at construction and counted in ``nbytes``."""
    aps = np.arange(40.0).reshape(20, 2)
    off = ParticleFilter(aps, n_particles=500).nbytes
    on = ParticleFilter(aps, n_particles=500, kidnap_detection=True).nbytes
    assert on - off >= 500 * (2 * 8 + 2 * 8 + 8)     # candidates, fits, picks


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


def test_no_trigger_on_table_ii_walks(shared_data: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Table II's paper grid (Office, NLOS-heavy scans, ranging stds up to 25 m: where the
    first version's misfit rise alone fired and worsened every cell) with detection on:
    no trigger. The walks are short (12-24 scans) and the test arms after ``WARMUP`` = 10,
    so ``armed`` counts the scans it judged (``KidnapState.judged``; the first count,
    ``scans - WARMUP``, was one short per walk). Measured: 0 triggers over the 12 nc/hc/sc
    cells x 50 trials, seed 1 (``DEEPLOCNET_KIDNAP_TRIALS=50``: 4626 judged scans; the
    default here, 10 trials: 918)."""
    from deeplocnet.experiments import localize
    from deeplocnet.runtime import Classifier, FastSLAM

    built: list[ParticleFilter | FastSLAM] = []
    for cls in (ParticleFilter, FastSLAM):
        def init(self: Any, *a: Any, _cls: Any = cls, **kw: Any) -> None:
            _cls.__init__(self, *a, kidnap_detection=True, **kw)
            built.append(self)
        monkeypatch.setattr(localize, cls.__name__, type(cls.__name__, (cls,), {"__init__": init}))
    lay, ini = (str(shared_data / "layouts" / f"TA-Office.{ext}") for ext in ("lay", "ini"))
    clf = Classifier.load_default()
    trials = int(os.environ.get("DEEPLOCNET_KIDNAP_TRIALS", "10"))
    triggers = armed = 0
    for dim in (2, 3):
        world = localize.make_world(lay, ini, localize.LocalizeConfig.from_preset("paper", dim=dim))
        for algo in ("pf", "fastslam"):
            for mode in ("nc", "hc", "sc"):
                cfg = localize.LocalizeConfig.from_preset("paper", dim=dim, algo=algo, mode=mode)
                for k in range(trials):
                    localize.run_trial(world, cfg, trial=k, seed=1, classifier=clf)
                    f = built.pop()
                    assert f.kidnap_detection and f._kidnap is not None
                    triggers += f.n_kidnaps
                    armed += f._kidnap.judged
    assert triggers == 0, triggers
    assert armed >= 80 * trials, armed


def test_bridge_config_switch() -> None:
    """The bridge's ``kidnap_detection`` config key reaches the filter; off unless asked;
    a non-boolean is a one-line error."""
    import json

    from deeplocnet.android_stub import Bridge

    aps = [{"bssid": f"aa:bb:cc:00:00:{i:02x}", "x": float(x), "y": float(y)}
           for i, (x, y) in enumerate([(0, 0), (10, 0), (0, 10), (10, 10)])]
    for extra, expect in (({}, False), ({"kidnap_detection": True}, True),
                          ({"kidnap_detection": False}, False)):
        bridge = Bridge()
        answer = json.loads(bridge.handle(json.dumps({"type": "config", "aps": aps, **extra})) or "{}")
        assert answer["ok"] == "config"
        assert bridge.filter is not None and bridge.filter.kidnap_detection is expect
    for bad in (1, "yes"):
        answer = json.loads(Bridge().handle(json.dumps({"type": "config", "aps": aps,
                                                        "kidnap_detection": bad})) or "{}")
        assert answer["error"] == f"config: kidnap_detection == {bad!r}, must be true or false", answer


@pytest.mark.parametrize("variant", ["floor_map", "fastslam"])
def test_floor_map_and_fastslam(variant: str) -> None:
    """The same jump with a floor map (candidates from its free cells; a 25 m wall) and in
    FastSLAM (a re-drawn particle's AP map restarts from the prior). Measured, seeds 0-7:
    caught in 8 of 8 both; mean error 10 scans after the jump 4.26 m (map; 4.16 m since
    re-drawn particles jittered into a wall go back to their candidate), 4.02 m (FastSLAM)."""
    from deeplocnet.runtime import FastSLAM, FloorMap

    occupied = np.zeros((120, 120), dtype=bool)
    occupied[60, :50] = True
    fm = FloorMap(occupied, resolution=0.5, origin=(0.0, 0.0))
    caught, at_10 = 0, []
    for seed in range(8):
        aps, truth, odo, scans = walk(seed, JUMP_AT + 11, JUMP_AT)
        kw: dict[str, Any] = dict(n_particles=1000, measurement_std=3.0, motion_std=0.5,
                                  initial_position=truth[0], initial_std=1.0, seed=seed,
                                  kidnap_detection=True)
        f = (ParticleFilter(aps, floor_map=fm, **kw) if variant == "floor_map"
             else FastSLAM(aps, ap_std=1.0, bounds=[[0, 0], [L, L]], **kw))
        for t in range(JUMP_AT + 11):
            if t:
                f.predict(odo[t])
            f.update(scans[t])
        caught += f.n_kidnaps >= 1
        at_10.append(float(np.linalg.norm(f.estimate()[0] - truth[-1])))
    assert caught >= 7, caught
    assert np.mean(at_10) < 1.3 * {"floor_map": 4.26, "fastslam": 4.02}[variant], at_10


def test_redrawn_particles_never_land_in_a_wall() -> None:
    """The re-draw jitters the chosen candidates by about a candidate spacing (1.9 m here);
    with a floor map a jittered point inside a wall goes back to its candidate, a free cell.
    Walls 0.5 m thick every metre: about half the jittered points would land in one."""
    from deeplocnet.runtime import FloorMap

    occupied = np.zeros((120, 120), dtype=bool)
    occupied[:, ::2] = True
    fm = FloorMap(occupied, resolution=0.5, origin=(0.0, 0.0))
    aps, truth, _, scans = walk(0, 2, None)
    f = ParticleFilter(aps, n_particles=1000, measurement_std=3.0, floor_map=fm, seed=0,
                       kidnap_detection=True)
    state = f._kidnap
    assert state is not None
    fm.sample_free(f.rng, state.cand[:2])
    drawn = np.arange(state.cand.shape[1], dtype=np.intp)
    f._scatter(1.0, drawn)
    xy = f.particles[:, :2]
    assert not fm.occupied_at(xy[:, 0].copy(), xy[:, 1].copy(), np.empty(len(xy), dtype=bool)).any()
    assert np.mean(np.isin(xy[:, 0], state.cand[0])) < 0.9   # most kept their jitter
