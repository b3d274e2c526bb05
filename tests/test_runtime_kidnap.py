"""Kidnapped device (issue 18): the ParticleFilter's ``kidnap_detection``.

The scenario the issue measured: a PF (1000 particles, nc) with 20 APs in a 60 m
square, 4 dB log-normal shadowing on the readings (the default RangingModel),
measurement_std 3 m, motion_std 0.5 m, a 2 m step and a scan per step, odometry
noise 0.3 m: it tracks at about 3.7 m mean error. A 30 m jump at scan 25.

"Back to its tracking accuracy within 10 scans" (the issue's target), defined here
against the undisturbed filter: the same filter seed on the same scans, every particle
moved by the jump at the jump (common random numbers: the filter that was not kidnapped).
"Back at scan k": the mean error over scans k .. k+4 after the jump below 1.3x the
undisturbed filter's over the same scans. Two readings: (A) back at scan 10; (B) back at
some k <= 10 (it has returned within 10 scans). An oracle meets them: the undisturbed
filter with another filter seed is back by (A) in 23 of seeds 0-23 and by (B) in 24
(seeds 0-99: 96 and 100). The first session's criterion (1.3x the filter reset at the
truth with a 1 m spread, same seed) is kept as ``back_reset``; it is noisier (the reset
filter with another seed: 21 of 24 by it, 23 by (A)).

Measured, seeds 0-23 (``python tests/test_runtime_kidnap.py 0 24``), threshold 12,
fraction 0.2: caught 24 of 24, each at the jump's own scan, no trigger before it; (A) 20
of 24, (B) 21 of 24, without detection 0. A filter reset with a 5 m spread at the truth
(about what one scan tells) makes (A) 21 and (B) 22: the runs not back are those where
the scan's fix is wide and the PF converges from it slowly, as it does from a 5 m reset.
Mean error 10 scans after the jump 4.27 m (undisturbed 3.66 m); over scans 10-14 3.65 m
(3.36 m). Seeds 100-123, not used to set anything: caught 24, 22 at the jump's scan; (A)
18, (B) 19 (the oracle 23 and 24; a 5 m reset 21 and 22; the first session's test: 19
and 20). Normal 80-scan walks: no trigger over seeds 0-99 (7100 judged scans) nor
100-123. The first version (a uniform re-scatter, the misfit's rise alone) was back in
about half the runs and fired on Table II's walks.
"""

from __future__ import annotations

import os
import sys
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


def jump_vector(seed: int) -> np.ndarray:
    """Where the jump put the device, less where the same walk would have been without it."""
    return walk(seed, JUMP_AT + 1, JUMP_AT)[1][JUMP_AT] - walk(seed, JUMP_AT + 1, None)[1][JUMP_AT]


def run(seed: int, n_scans: int, jump_at: int | None, *, filter_seed: int | None = None,
        at_jump: str | None = None, **kw: object) -> tuple[np.ndarray, ParticleFilter]:
    """The filter's error per scan. ``at_jump``, the references: ``"move"`` moves every
    particle by the jump (the undisturbed filter: with ``filter_seed`` None it is the same
    filter on the same scans, common random numbers), ``"reset1"``/``"reset5"`` restart it
    at the true position with a 1 m / 5 m spread."""
    aps, truth, odo, scans = walk(seed, n_scans, jump_at)
    f = ParticleFilter(aps, n_particles=1000, measurement_std=3.0, motion_std=0.5,
                       initial_position=truth[0], initial_std=1.0,
                       seed=seed if filter_seed is None else filter_seed,
                       bounds=[[0, 0], [L, L]], **kw)
    err = []
    for t in range(n_scans):
        if t:
            f.predict(odo[t])
        if t == jump_at and at_jump == "move":
            f._pos += jump_vector(seed)[:, None]
            f._clip()
        elif t == jump_at and at_jump is not None:
            f.reset(initial_position=truth[t], initial_std={"reset1": 1.0, "reset5": 5.0}[at_jump])
        f.update(scans[t])
        err.append(float(np.linalg.norm(f.estimate()[0] - truth[t])))
    return np.array(err), f


SEEDS = range(24)
WINDOW = 5          # "back at scan k": the mean error over scans k .. k+4 after the jump ...
FACTOR = 1.3        # ... below 1.3x the reference's over the same scans


def window(err: np.ndarray, k: int) -> float:
    return float(np.mean(err[JUMP_AT + k:JUMP_AT + k + WINDOW]))


def is_back(err: np.ndarray, reference: np.ndarray, k: int = 10) -> bool:
    return window(err, k) < FACTOR * window(reference, k)


def scans_to_back(err: np.ndarray, reference: np.ndarray) -> int:
    """The first k >= 1 at which ``err`` is back against ``reference`` (a large number if never)."""
    last = len(err) - JUMP_AT - WINDOW
    return next((k for k in range(1, last + 1) if is_back(err, reference, k)), 99)


def measure(seeds: range, n_after: int = 30) -> dict[str, Any]:
    """The jump at scan 25 for each seed: with detection, without, and the references (the
    undisturbed filter, same and another filter seed; the reset at the truth, 1 m and 5 m,
    same and another seed). ``back``: back at scan 10 against the undisturbed filter with
    the same seed (the criterion); ``back_reset``: against the reset at the truth (the first
    session's criterion)."""
    n = JUMP_AT + n_after
    out: dict[str, Any] = dict(caught=0, at_jump=0, early=0, back=0, back_reset=0, to_back=[],
                               err10=[], und10=[], win=[], und_win=[], back_off=0)
    oracles = {"move other seed": dict(at_jump="move", filter_seed=1000),
               "reset1 other seed": dict(at_jump="reset1", filter_seed=1000),
               "reset5": dict(at_jump="reset5"), "reset1": dict(at_jump="reset1")}
    for name in oracles:
        out[name] = 0
        out[name + " to_back"] = []
    for seed in seeds:
        und, _ = run(seed, n, JUMP_AT, at_jump="move")
        reset1, _ = run(seed, n, JUMP_AT, at_jump="reset1")
        err, f = run(seed, n, JUMP_AT, kidnap_detection=True)
        fired = []
        aps, truth, odo, scans = walk(seed, n, JUMP_AT)
        g = ParticleFilter(aps, n_particles=1000, measurement_std=3.0, motion_std=0.5,
                           initial_position=truth[0], initial_std=1.0, seed=seed,
                           bounds=[[0, 0], [L, L]], kidnap_detection=True)
        for t in range(JUMP_AT + 10):
            if t:
                g.predict(odo[t])
            k0 = g.n_kidnaps
            g.update(scans[t])
            if g.n_kidnaps > k0:
                fired.append(t)
        out["caught"] += any(t >= JUMP_AT for t in fired)
        out["at_jump"] += JUMP_AT in fired
        out["early"] += sum(t < JUMP_AT for t in fired)
        out["back"] += is_back(err, und)
        out["back_reset"] += is_back(err, reset1)
        out["to_back"].append(scans_to_back(err, und))
        out["err10"].append(err[JUMP_AT + 10])
        out["und10"].append(und[JUMP_AT + 10])
        out["win"].append(window(err, 10))
        out["und_win"].append(window(und, 10))
        out["back_off"] += is_back(run(seed, n, JUMP_AT)[0], und)
        for name, kw in oracles.items():
            ref_err = reset1 if name == "reset1" else run(
                seed, n, JUMP_AT, **{**kw, "filter_seed": None if "filter_seed" not in kw
                                     else seed + int(kw["filter_seed"])})[0]
            out[name] += is_back(ref_err, und)
            out[name + " to_back"].append(scans_to_back(ref_err, und))
    return out


def test_back_within_10_scans() -> None:
    """Seeds 0-23 (``python tests/test_runtime_kidnap.py 0 24`` prints these): caught 24 of
    24, each at the jump's own scan, no trigger before it. Back at scan 10 (reading A) in 20
    of 24, back at some scan <= 10 (B) in 21 (the first time back: median 5 scans, the
    slowest 17); without detection 0 of 24. The references on the same criterion: the
    undisturbed filter with another seed 23 (A) and 24 (B), reset at the truth (1 m) with
    another seed 23 and 24, reset with a 5 m spread 21 and 22. Against the first session's
    reference (the reset at the truth, same seed): 21. Mean error 10 scans after the jump
    4.27 m (3.66 m undisturbed); over scans 10-14 3.65 m (3.36 m)."""
    m = measure(SEEDS)
    assert m["caught"] >= 23 and m["at_jump"] >= 22 and m["early"] == 0, m
    assert m["back"] >= 18 and sum(k <= 10 for k in m["to_back"]) >= 19 and m["back_off"] == 0, m
    assert m["move other seed"] >= 21 and m["reset5"] >= 19, m
    assert np.mean(m["err10"]) < 1.3 * 4.27 and np.mean(m["win"]) < 1.3 * 3.65


def normal_walks(seeds: range, n: int = 80) -> tuple[int, int, float, float]:
    """Triggers, judged scans, mean error (scans 10+) with detection and without."""
    false = judged = 0
    on, off = [], []
    for seed in seeds:
        err, f = run(seed, n, None, kidnap_detection=True)
        assert f._kidnap is not None
        false += f.n_kidnaps
        judged += f._kidnap.judged
        on.append(np.mean(err[10:]))
        off.append(np.mean(run(seed, n, None)[0][10:]))
    return false, judged, float(np.mean(on)), float(np.mean(off))


def test_normal_walks_never_trigger() -> None:
    """Measured (``python tests/test_runtime_kidnap.py 0 100``): no trigger over the 100
    normal 80-scan walks of seeds 0-99 (7100 judged scans; the candidates weighed in 296 of
    them, a scratch count); mean error (scans 10-79) 3.76 m on, 3.78 m off. Seeds 100-123:
    none. The first session's test fired once in these walks (seed 19, scan 20: its estimate
    6.4 m off after three scans of drift, two APs' ranges a factor 6 from it; the best
    candidate, 4 m from the truth, fit the scan 13.1 better): a tracking lapse, the
    estimate 2.6 spreads of the scan's fix from that fix, within what one scan resolves;
    the test now also needs more than ``KAPPA`` = 3 (a scratch measurement with the first
    session's test: at the 90 jumps of seeds 0-99 it caught at their own scan, at least 3.3
    but for one scan whose fix spread 23 m, now caught a scan later; over the suspicions
    of the normal walks at most 3.9, 3.0 at their 90th percentile).
    ``DEEPLOCNET_KIDNAP_WALKS`` (default 24) sets the number of walks."""
    walks = int(os.environ.get("DEEPLOCNET_KIDNAP_WALKS", "24"))
    false, judged, on, off = normal_walks(range(walks))
    assert false == 0, false
    assert judged >= 70 * walks
    assert on < 1.02 * off, (on, off)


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
    cells x 50 trials, seed 1 (``DEEPLOCNET_KIDNAP_TRIALS=50``: 4626 judged scans; 200
    trials: 18342; the default here, 10 trials: 918). These NLOS-heavy scans have the
    candidates weighed often: in 1736 of the 4626 (a scratch count)."""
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
    """The bridge's ``kidnap_detection`` config key reaches the filter; on unless a config
    says false (the bridge's default; the runtime's is off); a non-boolean is a one-line error."""
    import json

    from deeplocnet.android_stub import Bridge

    aps = [{"bssid": f"aa:bb:cc:00:00:{i:02x}", "x": float(x), "y": float(y)}
           for i, (x, y) in enumerate([(0, 0), (10, 0), (0, 10), (10, 10)])]
    for extra, expect in (({}, True), ({"kidnap_detection": True}, True),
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
    caught in 8 of 8 both; mean error 10 scans after the jump 4.34 m (map), 3.89 m
    (FastSLAM) (before ``KAPPA`` and ``SUSPECT_RISE`` 0.10: 4.16 m and 4.02 m)."""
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
    assert np.mean(at_10) < 1.3 * {"floor_map": 4.34, "fastslam": 3.89}[variant], at_10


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


if __name__ == "__main__":      # the measurements in the docstrings: first and end seed
    lo, hi = (int(a) for a in sys.argv[1:3])
    m = measure(range(lo, hi))
    print({k: v for k, v in m.items() if not isinstance(v, list)})
    for k in ("to_back", "move other seed to_back", "reset1 other seed to_back", "reset5 to_back"):
        print(k, "median", np.median(m[k]), "max", max(m[k]), "<= 10:", sum(x <= 10 for x in m[k]))
    print(f"err 10 scans after {np.mean(m['err10']):.2f} (undisturbed {np.mean(m['und10']):.2f}); "
          f"scans 10-14 {np.mean(m['win']):.2f} ({np.mean(m['und_win']):.2f})")
    false, judged, on, off = normal_walks(range(lo, hi))
    print(f"normal walks: triggers {false}, judged {judged}, error on {on:.3f} off {off:.3f}")
