"""Trial 1 made into harder recordings of the same building: walked backwards, or one fresh scan fewer.

    python docs/results/real_trial/variants.py --data ../shared/data/name-building \\
        > docs/results/real_trial/variants.md
    # another trial or building of the same layout: --trial NAME [--map MAP.yaml]

A robustness probe. It tuned no parameter; the reversed walk is where replay's restarts showed
their use (docs/RESULTS.md, "Restarts"), so for them it is not an independent test. Each
variant keeps every fresh reading of trial 1 at the row where it was fresh (every other
reading becomes unheard), then either reverses the rows (odometry, ground truth and scans: the
walk then starts at the other end with no scan until row 13) or removes one of the four fresh
scans. Two settings, each with its own registration searched from the variant's data:
"former", the real defaults before session 10 (hc dropping its NLOS calls, the runtime's
unfitted 6 / 8 dB branch, one run per seed), and "current" (hc on the branch, the branch
fitted on the map by ``register_and_fit``, 4 restarts); and the paper's filter (``--preset
paper``, no map). Mean ATE (m, Sim(2)) over seeds 0-9, online and smoothed, with and without
the map. Ground truth only scores. About 15 minutes on one core.
"""

from __future__ import annotations

import argparse
import os
from dataclasses import replace
from typing import Any

import numpy as np

from deeplocnet.experiments.real_trial import building_map
from deeplocnet.experiments.register import needs_nlos_fit, register, register_and_fit
from deeplocnet.experiments.replay import ReplayConfig, load_floor_map, replay
from deeplocnet.runtime import Classifier, FloorMap
from deeplocnet.sites.robot_trial import Trial, fresh_readings, load_trial

SEEDS = range(10)
# name: (ReplayConfig overrides, whether the NLOS branch is fitted on the map)
SETTINGS: dict[str, tuple[dict[str, Any], bool]] = {"former": ({"hc_nlos": "drop", "restarts": 1}, False),
                                                    "current": ({}, True)}
CELLS = [(algo, mode) for algo in ("pf", "fastslam") for mode in ("sc", "hc")]


def variants(t: Trial) -> dict[str, Trial]:
    """The reversed walk and each one-scan-fewer walk, fresh readings only."""
    assert t.ground_truth is not None
    fresh = np.where(fresh_readings(t.rssi), t.rssi, np.nan)
    out = {"reversed": replace(t, rssi=fresh[::-1].copy(), odom=t.odom[::-1].copy(),
                               ground_truth=t.ground_truth[::-1].copy())}
    for row in np.flatnonzero(~np.all(np.isnan(fresh), axis=1)):
        fewer = fresh.copy()
        fewer[row] = np.nan
        out[f"without the scan at row {row}"] = replace(t, rssi=fewer)
    return out


def _mean(results: list[Any], key: str) -> str:
    return f"{np.mean([r.extra[key] for r in results]):.2f}"


def _row(name: str, setting: str, found: str, algo: str, mode: str, on_map: list[Any] | None,
         no_map: list[Any]) -> str:
    cells = ([_mean(on_map, "online_ate_m"), _mean(on_map, "smoothed_ate_m")] if on_map else ["-", "-"])
    cells += [_mean(no_map, "online_ate_m"), _mean(no_map, "smoothed_ate_m"),
              f"{no_map[0].odometry_ate_m:.2f}"]
    cell = f"{'PF' if algo == 'pf' else 'FS'}-{mode.upper()}"
    return f"| {name} | {setting} | {found} | {cell} | " + " | ".join(cells) + " |"


def rows_of(name: str, trial: Trial, fm: FloorMap, clf: Classifier) -> list[str]:
    lines = []
    for setting, (kw, fit) in SETTINGS.items():
        if fit:
            reg, fitted, _ = register_and_fit(trial, fm, ReplayConfig(mode="sc", **kw), classifier=clf)
            nlos = fitted.nlos_db
        else:
            reg, _ = register(trial, fm, ReplayConfig(mode="sc", **kw), classifier=clf)
            nlos = None
        r = reg.to_json()
        found = f"{r['rotation_deg']:.0f} deg, {r['offset_m']}; " + (
            f"{nlos[0]:g} / {nlos[1]:g} dB (fitted)" if nlos else "6 / 8 dB")
        for algo, mode in CELLS:
            cfg = ReplayConfig(algo=algo, mode=mode, **kw)
            on_map = replace(cfg, nlos_db=nlos) if nlos and needs_nlos_fit(cfg) else cfg
            m = [replay(trial, on_map, classifier=clf, seed=s, floor_map=fm, registration=reg) for s in SEEDS]
            n = [replay(trial, cfg, classifier=clf, seed=s) for s in SEEDS]
            lines.append(_row(name, setting, found, algo, mode, m, n))
    for algo, mode in CELLS:
        paper = ReplayConfig.from_preset("paper", algo=algo, mode=mode)
        lines.append(_row(name, "paper preset", "-", algo, mode, None,
                          [replay(trial, paper, classifier=clf, seed=s) for s in SEEDS]))
    return lines


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", required=True, help="building folder: aps.csv, TRIAL/*.csv, map/*.yaml")
    ap.add_argument("--trial", default="trial1")
    ap.add_argument("--map", default=None, help="map YAML (default: the one in DATA/map)")
    args = ap.parse_args()
    d, tdir = args.data, os.path.join(args.data, args.trial)
    trial = load_trial(os.path.join(d, "aps.csv"), os.path.join(tdir, "wifi.csv"),
                       os.path.join(tdir, "odom.csv"), os.path.join(tdir, "ground_truth.csv"))
    fm = load_floor_map(args.map or building_map(d))
    clf = Classifier.load_default()
    found = variants(trial)
    forward = np.flatnonzero(fresh_readings(trial.rssi).any(axis=1)).tolist()
    back = np.flatnonzero(~np.all(np.isnan(found["reversed"].rssi), axis=1)).tolist()
    print(f"{args.trial} variants (fresh readings only; its fresh scans are at rows {forward} of "
          f"{trial.rssi.shape[0]}; reversed, at {back}). Mean ATE (m, Sim(2)) over seeds 0-9.\n")
    print("| variant | setting | registration, NLOS branch | cell | map: online | map: smoothed | "
          "no map: online | no map: smoothed | odometry |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, v in found.items():
        for line in rows_of(name, v, fm, clf):
            print(line, flush=True)


if __name__ == "__main__":
    main()
