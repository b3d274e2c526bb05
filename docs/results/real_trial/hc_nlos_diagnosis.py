"""Trial 1, real + map, hc: "drop" against the NLOS "branch" (unfitted, fitted); what the classifier calls.

    python docs/results/real_trial/hc_nlos_diagnosis.py --data ../shared/data/name-building \\
        > docs/results/real_trial/hc_nlos_diagnosis.md

A diagnosis, not a tuning: ground truth is used to read the runs, never to run them. The
registration is the table's (docs/results/real_trial/real_trial.json, hc's; the search runs
sc for hc, which hc_nlos does not touch), as rounded there: the ATEs differ from the table's
by up to 0.04 m. For PF-HC and FS-HC, seeds 0-9, hc dropping its NLOS calls, on the runtime's
unfitted 6 / 8 dB branch, and on the branch ``replay --map`` fits (the table's ``nlos_db``): the
online RMSE over the rows before the second fresh scan (rows 0-6, the global start) and from
it on (Sim(2) alignment of the whole track, as the table), and the smoothed ATE. Then, PF-HC
seed 0: at each fresh scan, the share of (particle, reading) pairs the classifier calls NLOS
(p_LOS < 0.5), weighted by the particles' prior weights, over the whole cloud and over the
particles within 3 m of the ground truth; and where the prior weight lies (within 3 m of the
truth, 3-10 m, 10 m or more) and how far its weighted mean is from the truth. The calls are
read by wrapping the filter's private ``_p_los`` (the classifier's output, before hc hardens
it); the wrap changes no number. One run per seed (``restarts=1``): the shares are one
filter's, and the smoothed ATE is that run's, not replay's most probable of 4.
"""

from __future__ import annotations

import argparse
import json
import math
import os
from typing import Any

import numpy as np

from deeplocnet.experiments.alignment import ate
from deeplocnet.experiments.replay import ReplayConfig, load_floor_map, replay
from deeplocnet.runtime import Classifier, _base
from deeplocnet.sites.registration import Registration
from deeplocnet.sites.robot_trial import load_trial

HERE = os.path.dirname(os.path.abspath(__file__))
SEEDS = range(10)
SECOND_SCAN_ROW = 7
NEAR_M = 3.0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", required=True)
    args = ap.parse_args()
    d = args.data
    trial = load_trial(f"{d}/aps.csv", f"{d}/trial1/wifi.csv", f"{d}/trial1/odom.csv",
                       f"{d}/trial1/ground_truth.csv")
    fm = load_floor_map(f"{d}/map/NAME.yaml")
    clf = Classifier.load_default()
    with open(os.path.join(HERE, "real_trial.json"), encoding="utf-8") as fh:
        r = json.load(fh)["registrations"]["hc"]
    reg = Registration(math.radians(r["rotation_deg"]), tuple(r["offset_m"]))
    variants = {"drop": {"hc_nlos": "drop"}, "branch, 6 / 8": {"hc_nlos": "branch"},
                f"branch, {r['nlos_db'][0]:g} / {r['nlos_db'][1]:g} (fitted)":
                    {"hc_nlos": "branch", "nlos_db": tuple(r["nlos_db"])}}
    gt = trial.ground_truth[:, :2]

    calls: list[tuple[Any, Any, Any]] = []
    cls = next(c for c in _base.FilterBase.__mro__ if "_p_los" in vars(c))
    orig = cls._p_los

    def wrapped(self: Any, de: Any, e: Any, idx: Any, rr: Any, inv_var: Any, out: Any, tmp: Any) -> None:
        orig(self, de, e, idx, rr, inv_var, out, tmp)
        calls.append(((out[:idx.size] < 0.5).mean(axis=0), self.particles[:, :2].copy(), self.w.copy()))

    cls._p_los = wrapped
    print("Trial 1, real + map, hc; registration "
          f"{r['rotation_deg']} deg, {r['offset_m']} m (the table's). Seeds 0-9, mean (min-max).\n")
    print("| cell | hc's NLOS calls | online, rows 0-6 | online, rows 7-47 | online ATE | smoothed ATE |")
    print("|---|---|---|---|---|---|")
    shares: dict[str, list[str]] = {}
    for algo in ("pf", "fastslam"):
        for hc, kw in variants.items():
            vals: list[tuple[float, float, float, float]] = []
            for s in SEEDS:
                calls.clear()
                res = replay(trial, ReplayConfig(algo=algo, mode="hc", restarts=1, **kw), classifier=clf,
                             seed=s, floor_map=fm, registration=reg)
                assert res.online is not None
                _, al = ate(res.online, gt)
                err = np.linalg.norm(al - gt, axis=1)
                vals.append((float(np.sqrt(np.mean(err[:SECOND_SCAN_ROW] ** 2))),
                             float(np.sqrt(np.mean(err[SECOND_SCAN_ROW:] ** 2))),
                             float(res.extra["online_ate_m"]), float(res.extra["smoothed_ate_m"])))
                if algo == "pf" and s == 0:
                    rows = np.flatnonzero(res.used_rows)
                    shares[hc] = []
                    for row, (share, xy, w) in zip(rows, calls, strict=True):
                        near = np.linalg.norm(xy - gt[row], axis=1) < NEAR_M
                        wn = w * near
                        dist = np.linalg.norm(xy - gt[row], axis=1)
                        bands = "/".join(f"{float(w[m].sum()):.2f}" for m in
                                         (near, (dist >= NEAR_M) & (dist < 10.0), dist >= 10.0))
                        shares[hc].append(f"row {row}: NLOS {float(w @ share):.2f} / "
                                          f"{float(wn @ share / wn.sum()):.2f}, weight {bands}, mean "
                                          f"{float(np.linalg.norm(w @ xy - gt[row])):.1f} m off")
            a = np.asarray(vals)
            cells = [f"{a[:, j].mean():.2f} ({a[:, j].min():.2f}-{a[:, j].max():.2f})" for j in range(4)]
            print(f"| {'PF' if algo == 'pf' else 'FS'}-HC | {hc} | " + " | ".join(cells) + " |")
    print(f"\nPF-HC seed 0, per fresh scan, before its update: share of pairs called NLOS over the cloud / "
          f"within {NEAR_M:g} m of the truth; prior weight within {NEAR_M:g} m / {NEAR_M:g}-10 m / 10 m or "
          "more from the truth; the weighted mean's distance from it:\n")
    for hc, lines in shares.items():
        print(f"* {hc}: " + "; ".join(lines))


if __name__ == "__main__":
    main()
