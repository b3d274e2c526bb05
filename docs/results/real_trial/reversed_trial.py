"""Trial 1 walked backwards: a second, harder recording of the same building, former and current defaults.

    python docs/results/real_trial/reversed_trial.py --data ../shared/data/name-building \\
        > docs/results/real_trial/reversed_trial.md

A robustness probe. It tuned no parameter; it is where replay's restarts showed their use
(docs/RESULTS.md, "Restarts"). Each fresh reading of trial 1 stays at the row where it was
fresh (every other reading becomes unheard), then the rows are reversed: odometry, ground
truth and scans. The walk then starts with no scan until row 13, at the other end of the
building. Two settings, each with its own registration searched from the run:
"former", the real defaults before session 10 (hc dropping its NLOS calls, the runtime's
unfitted 6 / 8 dB branch, one run per seed), and "current" (hc on the branch, the branch
fitted on the map by ``register_and_fit``, 4 restarts). For each, the mean ATE (Sim(2)) over
seeds 0-9, online and smoothed, with and without the map; and the paper's filter
(``--preset paper``, no map). Ground truth only scores.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from typing import Any

import numpy as np

from deeplocnet.experiments.register import needs_nlos_fit, register, register_and_fit
from deeplocnet.experiments.replay import ReplayConfig, load_floor_map, replay
from deeplocnet.runtime import Classifier
from deeplocnet.sites.robot_trial import Trial, fresh_readings, load_trial

SEEDS = range(10)
# name: (ReplayConfig overrides, whether the NLOS branch is fitted on the map)
SETTINGS: dict[str, tuple[dict[str, Any], bool]] = {"former": ({"hc_nlos": "drop", "restarts": 1}, False),
                                                    "current": ({}, True)}


def reversed_trial(t: Trial) -> Trial:
    assert t.ground_truth is not None
    rssi = np.where(fresh_readings(t.rssi), t.rssi, np.nan)[::-1].copy()
    return replace(t, rssi=rssi, odom=t.odom[::-1].copy(), ground_truth=t.ground_truth[::-1].copy())


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", required=True)
    d = ap.parse_args().data
    trial = reversed_trial(load_trial(f"{d}/aps.csv", f"{d}/trial1/wifi.csv", f"{d}/trial1/odom.csv",
                                      f"{d}/trial1/ground_truth.csv"))
    fm = load_floor_map(f"{d}/map/NAME.yaml")
    clf = Classifier.load_default()
    rows = np.flatnonzero(~np.all(np.isnan(trial.rssi), axis=1))
    print(f"Trial 1 reversed: fresh scans at rows {rows.tolist()} of {trial.rssi.shape[0]}. "
          f"Mean ATE (m, Sim(2)) over seeds 0-9.\n")
    print("| setting | registration, NLOS branch | cell | map: online | map: smoothed | no map: online "
          "| no map: smoothed | odometry |")
    print("|---|---|---|---|---|---|---|---|")
    for name, (kw, fit) in SETTINGS.items():
        if fit:
            reg, fitted, _ = register_and_fit(trial, fm, ReplayConfig(mode="sc", **kw), classifier=clf)
            nlos = fitted.nlos_db
        else:
            reg, _ = register(trial, fm, ReplayConfig(mode="sc", **kw), classifier=clf)
            nlos = None
        r = reg.to_json()
        found = f"{r['rotation_deg']:.0f} deg, {r['offset_m']}; " + (
            f"{nlos[0]:g} / {nlos[1]:g} dB (fitted)" if nlos else "6 / 8 dB")
        for algo in ("pf", "fastslam"):
            for mode in ("sc", "hc"):
                cfg = ReplayConfig(algo=algo, mode=mode, **kw)
                on_map = replace(cfg, nlos_db=nlos) if nlos and needs_nlos_fit(cfg) else cfg
                m = [replay(trial, on_map, classifier=clf, seed=s, floor_map=fm, registration=reg)
                     for s in SEEDS]
                n = [replay(trial, cfg, classifier=clf, seed=s) for s in SEEDS]
                cells = [float(np.mean([x.extra[k] for x in res])) for res, k in
                         ((m, "online_ate_m"), (m, "smoothed_ate_m"), (n, "online_ate_m"),
                          (n, "smoothed_ate_m"))]
                print(f"| {name} | {found} | {'PF' if algo == 'pf' else 'FS'}-{mode.upper()} | "
                      + " | ".join(f"{c:.2f}" for c in cells) + f" | {m[0].odometry_ate_m:.2f} |", flush=True)
    for algo in ("pf", "fastslam"):              # the paper's filter, as replay --preset paper (no map)
        for mode in ("sc", "hc"):
            paper = ReplayConfig.from_preset("paper", algo=algo, mode=mode)
            n = [replay(trial, paper, classifier=clf, seed=s) for s in SEEDS]
            print(f"| paper preset | - | {'PF' if algo == 'pf' else 'FS'}-{mode.upper()} | - | - | "
                  f"{np.mean([x.extra['online_ate_m'] for x in n]):.2f} | "
                  f"{np.mean([x.extra['smoothed_ate_m'] for x in n]):.2f} | {n[0].odometry_ate_m:.2f} |")


if __name__ == "__main__":
    main()
