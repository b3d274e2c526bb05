"""A recorded trial as bridge lines, replayed at a throttled scan rate.

    lines = trial_lines(data / "name-building", "trial1", every=4, motion_lines=10)
    result = replay(lines)                     # runs them through a Bridge
    rmse = sim2_rmse(result.positions, ground_truth[result.waypoints])

``aps.csv`` gives the config (BSSID, x, y[, z]); ``odom.csv`` the motion, its increment to
each waypoint split into ``motion_lines`` motion lines; ``wifi.csv`` the scans (0 = not heard,
left out), fed only at every ``every``-th waypoint - what Android 9+ leaves an app in the
foreground (4 scans per 2 minutes) when waypoints are ``seconds_per_waypoint`` apart.
Odometry, AP positions and ground truth are in three different frames; compare after a
similarity alignment (:func:`sim2_rmse`). ``python -m deeplocnet.experiments.android_replay
DATA_DIR`` prints a JSON summary.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from deeplocnet.android_stub.bridge import Bridge
from deeplocnet.cli_support import guarded
from deeplocnet.experiments.alignment import ate
from deeplocnet.sites.robot_trial import Trial, load_trial


@dataclass
class ReplayResult:
    waypoints: list[int] = field(default_factory=list)   # waypoint index of each scan
    answers: list[dict[str, Any]] = field(default_factory=list)
    errors: list[dict[str, Any]] = field(default_factory=list)

    @property
    def positions(self) -> NDArray[np.float64]:
        return np.array([[a["x"], a["y"]] for a in self.answers], dtype=np.float64)


def _load(building: Path, trial: str) -> Trial:
    t = building / trial
    return load_trial(building / "aps.csv", t / "wifi.csv", t / "odom.csv", t / "ground_truth.csv")


def _config_aps(trial: Trial, dim: int) -> list[dict[str, Any]]:
    """``aps.csv`` rows as config entries (column order = wifi.csv column order)."""
    keys = ("x", "y", "z")[:dim]
    return [{"bssid": b, **{k: float(v) for k, v in zip(keys, p, strict=False)}}
            for b, p in zip(trial.bssids, trial.ap_pos, strict=True)]


def trial_lines(
    building: Path, trial: str = "trial1", *, every: int = 1, motion_lines: int = 1,
    seconds_per_waypoint: float = 7.5, odom_rotation_rad: float = 0.0, dim: int = 2,
    frequency_mhz: float = 2437.0, **config: Any,
) -> list[tuple[int, str]]:
    """``(waypoint, line)`` pairs: a config, then motion lines and throttled scans."""
    if every < 1 or motion_lines < 1:
        raise ValueError(f"every == {every}, motion_lines == {motion_lines}, both must be >= 1")
    rec = _load(building, trial)
    aps = _config_aps(rec, dim)
    wifi, odom = rec.rssi, rec.odom
    c, s = math.cos(odom_rotation_rad), math.sin(odom_rotation_rad)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    steps = np.diff(odom, axis=0, prepend=odom[:1]) @ rot.T
    out = [(0, json.dumps({"type": "config", "aps": aps, **config}))]
    for k in range(len(odom)):
        t0 = k * seconds_per_waypoint
        if k > 0:
            for j in range(motion_lines):
                dx, dy, dz = (steps[k] / motion_lines).tolist()
                t = t0 - seconds_per_waypoint * (motion_lines - 1 - j) / motion_lines
                out.append((k, json.dumps({"type": "motion", "t": t, "dx": dx, "dy": dy,
                                           "dz": dz})))
        if k % every == 0:
            results = [{"bssid": aps[i]["bssid"], "level": float(v), "frequency": frequency_mhz}
                       for i, v in enumerate(wifi[k]) if not math.isnan(v)]
            out.append((k, json.dumps({"type": "scan", "t": t0, "results": results})))
    return out


def replay(lines: list[tuple[int, str]], bridge: Bridge | None = None) -> ReplayResult:
    """Feed ``lines`` to a bridge; collect the scan answers and any error lines."""
    b = bridge or Bridge()
    res = ReplayResult()
    for k, line in lines:
        answer = b.handle(line)
        if answer is None:
            continue
        obj = json.loads(answer)
        if "error" in obj:
            res.errors.append(obj)
        elif "t" in obj:
            res.waypoints.append(k)
            res.answers.append(obj)
    return res


def sim2_rmse(est: NDArray[np.float64], ref: NDArray[np.float64]) -> float:
    """RMSE of ``est`` (n, 2) after the best similarity transform onto ``ref`` (Umeyama)."""
    return ate(est, ref)[0]


def summary(building: Path, trial: str = "trial1", every: int = 4, motion_lines: int = 10,
            **kw: Any) -> dict[str, Any]:
    """Replay one trial; RMSE after Sim(2) alignment, with the odometry's for comparison."""
    res = replay(trial_lines(building, trial, every=every, motion_lines=motion_lines, **kw))
    rec = _load(building, trial)
    assert rec.ground_truth is not None  # _load always reads it
    gt, odom = rec.ground_truth[:, :2], rec.odom[:, :2]
    wp = res.waypoints
    return {
        "every": every, "motion_lines": motion_lines, "scans": len(wp),
        "motion_lines_between_scans": every * motion_lines, "errors": len(res.errors),
        "rmse_m": sim2_rmse(res.positions, gt[wp]) if len(wp) > 2 else None,
        "odometry_rmse_m": sim2_rmse(odom[wp], gt[wp]) if len(wp) > 2 else None,
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m deeplocnet.experiments.android_replay",
                                description=__doc__.split("\n")[0])
    p.add_argument("building", type=Path, help="e.g. ../shared/data/name-building")
    p.add_argument("--trial", default="trial1")
    p.add_argument("--every", type=int, nargs="+", default=[1, 2, 4, 8])
    p.add_argument("--motion-lines", type=int, default=10)
    p.add_argument("--mode", default="nc")
    p.add_argument("--n-particles", type=int, default=1000)
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--rotation-rad", type=float, default=0.0,
                   help="rotation of the odometry into the AP frame")
    p.add_argument("--start", type=float, nargs=2, metavar=("X", "Y"),
                   help="start in the AP frame (default: uniform over the building)")
    p.add_argument("--measurement-std", type=float, default=None)
    args = p.parse_args(argv)

    def run() -> int:
        extra: dict[str, Any] = {"odom_rotation_rad": args.rotation_rad}
        if args.start:
            extra.update(initial_position=list(args.start), initial_std=3.0)
        if args.measurement_std:
            extra["measurement_std"] = args.measurement_std
        rows = []
        for every in args.every:
            runs = [summary(args.building, args.trial, every, args.motion_lines, mode=args.mode,
                            n_particles=args.n_particles, seed=s, **extra)
                    for s in range(args.seeds)]
            row = dict(runs[0])
            row["rmse_m"] = float(np.median([r["rmse_m"] for r in runs]))
            row["rmse_m_per_seed"] = [round(r["rmse_m"], 3) for r in runs]
            rows.append(row)
        json.dump({"trial": args.trial, "mode": args.mode, **extra, "results": rows}, sys.stdout,
                  indent=1)
        print()
        return 0

    return guarded(p.prog, run)


if __name__ == "__main__":
    sys.exit(main())
