"""What the bridge costs per line, and a synthetic throttled walk to measure it on.

    from deeplocnet.bench.bridge import bench_bridge
    bench_bridge(n_particles=1000)
    # {'scan_ms': ..., 'motion_us': ..., 'step_us': ..., 'config_ms': ..., 'nbytes': ..., ...}

Medians over the lines of :func:`synthetic_session`: a walk down a 60 m x 10 m corridor
with ``n_aps`` APs along the walls, step lines at 2 Hz (with heading and length errors, as a
phone's step detector gives), and one scan every ``scan_period_s`` seconds (30 s is the
Android 9+ foreground budget: 4 scans per 2 minutes). ``scan_ms`` is the full cost of
``Bridge.handle`` on a scan line: JSON parse, the one predict for the accumulated motion,
the update, the estimate and the JSON answer. For ``deeplocnet bench``.
"""

from __future__ import annotations

import json
import math
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from deeplocnet.android_stub.bridge import Bridge
from deeplocnet.runtime import RangingModel


def corridor_aps(n_aps: int) -> NDArray[np.float64]:
    """``n_aps`` AP positions alternating between the walls of a 60 m x 10 m corridor."""
    x = np.linspace(0.0, 60.0, n_aps)
    y = np.where(np.arange(n_aps) % 2 == 0, 0.0, 10.0)
    return np.stack([x, y], axis=1)


def synthetic_session(
    *, n_aps: int = 20, duration_s: float = 240.0, scan_period_s: float = 30.0,
    step_hz: float = 2.0, heading_bias_rad: float = 0.05, rssi_std_db: float = 2.0,
    n_particles: int = 1000, mode: str = "nc", seed: int = 0, **config: Any,
) -> tuple[list[str], NDArray[np.float64], list[int]]:
    """Bridge lines for a walk, the true position after every line, and the scan line indices.

    The walker loops round a 56 m x 6 m rectangle inside the corridor at 1.2 m/s; the step
    lines carry a heading error (a constant bias plus a random walk, like an integrated
    gyro) and 5 % length noise, so dead reckoning alone drifts by metres. Scans hear every
    AP within 30 m, RSSI from free-space loss plus ``rssi_std_db`` of noise.
    """
    rng = np.random.default_rng(seed)
    aps = corridor_aps(n_aps)
    ranging = RangingModel()
    bssids = [f"02:00:00:00:{i // 256:02x}:{i % 256:02x}" for i in range(n_aps)]
    corners = np.array([[2.0, 2.0], [58.0, 2.0], [58.0, 8.0], [2.0, 8.0]])
    start = corners[0]
    cfg = {"type": "config", "n_particles": n_particles, "mode": mode, "seed": seed,
           "initial_position": start.tolist(), "initial_std": 1.0,
           "aps": [{"bssid": b, "x": float(p[0]), "y": float(p[1])}
                   for b, p in zip(bssids, aps, strict=True)],
           **config}
    lines, truth, scans = [json.dumps(cfg)], [start.copy()], []
    pos, target, step_len, heading_err = start.copy(), 1, 0.6, heading_bias_rad
    t, next_scan = 0.0, scan_period_s
    while t < duration_s:
        t += 1.0 / step_hz
        to_go = corners[target] - pos
        if np.hypot(*to_go) < step_len:
            target = (target + 1) % len(corners)
            to_go = corners[target] - pos
        heading = math.atan2(to_go[1], to_go[0])
        pos = pos + step_len * np.array([math.cos(heading), math.sin(heading)])
        heading_err += 0.01 * rng.standard_normal()
        length = step_len * (1.0 + 0.05 * rng.standard_normal())
        lines.append(json.dumps({"type": "step", "t": t, "length": length,
                                 "heading_rad": heading + heading_err}))
        truth.append(pos.copy())
        if t >= next_scan:
            next_scan += scan_period_s
            d = np.hypot(*(aps - pos).T)
            level = ranging.rssi(d) + rssi_std_db * rng.standard_normal(n_aps)
            results = [{"bssid": bssids[i], "level": round(float(level[i]), 1),
                        "frequency": 2437} for i in np.flatnonzero(d < 30.0)]
            scans.append(len(lines))
            lines.append(json.dumps({"type": "scan", "t": t, "results": results}))
            truth.append(pos.copy())
    return lines, np.array(truth), scans


def bench_bridge(n_particles: int = 1000, *, n_aps: int = 20, repeats: int = 3,
                 duration_s: float = 600.0, scan_period_s: float = 5.0, algo: str = "pf",
                 mode: str = "nc", model: str | None = None, seed: int = 0) -> dict[str, Any]:
    """Median wall time of ``Bridge.handle`` per scan line and per motion/step line.

    ``mode`` other than "nc" needs a classifier: ``model`` (a path to lut.npz or model.npz)
    or the shipped default. A denser scan period than Android's (5 s) just gives more scans
    to take a median of; the cost of a scan does not depend on how many motion lines came
    before it. A scan hears the APs within 30 m (about 10 of 20 here).
    """
    extra: dict[str, Any] = {"algo": algo} | ({"model": model} if model else {})
    lines, _, scan_idx = synthetic_session(
        n_aps=n_aps, duration_s=duration_s, scan_period_s=scan_period_s,
        n_particles=n_particles, mode=mode, seed=seed, **extra)
    scan_set = set(scan_idx)
    motion = json.dumps({"type": "motion", "t": 0.0, "dx": 0.4, "dy": 0.1})
    scan_t: list[float] = []
    step_t: list[float] = []
    motion_t: list[float] = []
    config_t: list[float] = []
    nbytes = 0
    for _ in range(repeats):
        bridge = Bridge()
        t0 = time.perf_counter()
        ok = json.loads(bridge.handle(lines[0]) or "{}")
        if "error" in ok:
            raise ValueError(ok["error"])
        nbytes = ok["nbytes"]
        config_t.append(time.perf_counter() - t0)
        for k, line in enumerate(lines[1:], start=1):
            t0 = time.perf_counter()
            bridge.handle(line)
            (scan_t if k in scan_set else step_t).append(time.perf_counter() - t0)
        bridge.handle('{"type":"reset"}')
        for _ in range(200):
            t0 = time.perf_counter()
            bridge.handle(motion)
            motion_t.append(time.perf_counter() - t0)
    return {
        "n_particles": n_particles, "n_aps": n_aps, "algo": algo, "mode": mode,
        "scan_ms": 1e3 * float(np.median(scan_t)),
        "scan_p90_ms": 1e3 * float(np.percentile(scan_t, 90)),
        "motion_us": 1e6 * float(np.median(motion_t)),
        "step_us": 1e6 * float(np.median(step_t)),
        "config_ms": 1e3 * float(np.median(config_t)),
        "nbytes": int(nbytes), "n_scans": len(scan_t), "n_motion_lines": len(motion_t),
    }
