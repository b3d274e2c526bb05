"""The bridge's kidnap default (issue 18): on, so an app gets a carried-off phone back.

The runtime's kidnap test stays off by default (the paper tables keep their random
streams); the bridge turns it on unless a config says ``"kidnap_detection": false``.
The walk is tests/test_runtime_kidnap.py's scenario (20 APs in a 60 m square, 4 dB
shadowing, 2 m steps, 0.3 m odometry noise, a 30 m jump at scan 25), sent as config,
motion and scan lines. Measured, seeds 0-5: caught once in each; mean error over scans
10-14 after the jump 3.69 m with the default, 12.9-22.3 m with it off; no trigger on the
same walks without a jump.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from test_runtime_kidnap import JUMP_AT, L, walk  # the same walks as the runtime's kidnap test

from deeplocnet.android_stub import Bridge

SEEDS = range(6)
BSSIDS = [f"02:00:00:00:00:{i:02x}" for i in range(20)]


def run(seed: int, jump: bool, **cfg_extra: object) -> tuple[np.ndarray, int]:
    aps, truth, odo, scans = walk(seed, 40, JUMP_AT if jump else None)
    cfg = {"type": "config", "seed": seed, "n_particles": 1000, "measurement_std": 3.0,
           "aps": [{"bssid": b, "x": float(x), "y": float(y)}
                   for b, (x, y) in zip(BSSIDS, aps, strict=True)],
           "bounds": [[0, 0], [L, L]], "initial_position": [L / 2, L / 2], **cfg_extra}
    b = Bridge()
    assert json.loads(b.handle(json.dumps(cfg)) or "")["ok"] == "config"
    err = []
    for t in range(len(truth)):
        b.handle(json.dumps({"type": "motion", "t": t + 0.5, "dx": odo[t][0], "dy": odo[t][1]}))
        res = [{"bssid": bs, "level": float(v)}
               for bs, v in zip(BSSIDS, scans[t], strict=True) if not np.isnan(v)]
        pose = json.loads(b.handle(json.dumps({"type": "scan", "t": t + 1.0, "results": res})) or "")
        err.append(math.dist((pose["x"], pose["y"]), truth[t]))
    assert b.filter is not None
    return np.array(err), b.filter.n_kidnaps


@pytest.mark.slow
def test_bridge_default_brings_a_kidnapped_phone_back() -> None:
    after = []
    for seed in SEEDS:
        err, kidnaps = run(seed, jump=True)
        assert kidnaps == 1, seed
        after.append(err[JUMP_AT + 10:JUMP_AT + 15].mean())
        err_off, kidnaps_off = run(seed, jump=True, kidnap_detection=False)
        assert kidnaps_off == 0 and err_off[JUMP_AT + 10:JUMP_AT + 15].mean() > 10.0, seed
    assert np.mean(after) < 1.3 * 3.69


def test_bridge_default_does_not_fire_on_a_normal_walk() -> None:
    for seed in SEEDS:
        assert run(seed, jump=False)[1] == 0, seed
