"""Why FastSLAM trails the PF and why Luebbers is worse, under ``--preset realistic``.

    python docs/results/realistic_diagnosis.py > docs/results/realistic/diagnosis.md

Every run is ``run_trial`` on the walks of the committed tables (seed 1: the Office's 50, the
held-out table's 30 for Luebbers and TC2_METIS), the frozen filter, the shipped classifier. Ground
truth only scores (and sets the known start of the one row that says so).
"""

from typing import Any

import numpy as np

from deeplocnet.experiments.localize import LocalizeConfig, World, draw_trial, make_world, run_trial
from deeplocnet.experiments.localize_models import resolve_classifier

L = "../shared/data/layouts/"
SEED = 1
NO_EVIDENCE = {"unheard_penalty": 0.0, "heard_penalty": 0.0}
clf, _ = resolve_classifier("default", needed=True)
worlds: dict[str, World] = {}


def runs(layout: str, trials: int, pf_map: str = "true", **over: Any) -> list[Any]:
    cfg = LocalizeConfig.from_preset("realistic", dim=2, **over)
    if layout not in worlds:
        worlds[layout] = make_world(L + layout + ".lay", L + layout + ".ini", cfg)
    return [run_trial(worlds[layout], cfg, trial=k, seed=SEED, classifier=clf, pf_map=pf_map)
            for k in range(trials)]


def mean_rmse(rs: list[Any]) -> str:
    return f"{np.mean([r.rmse_m for r in rs]):.2f}"


print("FastSLAM against the PF, Office 2D, 50 walks: mean RMSE (m); AP error (m) prior -> final\n")
print("| filter | HC | SC | AP error |\n|---|---:|---:|---|")
rows: list[tuple[str, str, str, dict[str, Any]]] = [
    ("PF, the true map (the table's PF)", "pf", "true", {}),
    ("PF, FastSLAM's prior map", "pf", "prior", {}),
    ("FastSLAM (the table's)", "fastslam", "true", {}),
    ("FastSLAM, exact prior (1 mm ball)", "fastslam", "true", {"ap_noise_ball_m": 0.001}),
    ("PF, the true map, no sensing-range evidence", "pf", "true", NO_EVIDENCE),
    ("PF, FastSLAM's prior map, no sensing-range evidence", "pf", "prior", NO_EVIDENCE),
    ("FastSLAM, prior error in a 5 m ball", "fastslam", "true", {"ap_noise_ball_m": 5.0}),
    # the evidence's margin widened by twice the prior's per-axis std (0.4 m): not adopted
    ("FastSLAM, evidence margin 0.3 + 0.8 m", "fastslam", "true", {"unheard_margin_m": 1.1}),
]
for label, algo, pf_map, over in rows:
    cells = [runs("TA-Office", 50, pf_map, algo=algo, mode=mode, **over) for mode in ("hc", "sc")]
    ap = "-"
    if algo == "fastslam":
        ap = " / ".join(f"{np.mean([r.ap_error_prior_m for r in c]):.2f} -> "
                        f"{np.mean([r.ap_error_final_m for r in c]):.2f}" for c in cells)
    print(f"| {label} | {mean_rmse(cells[0])} | {mean_rmse(cells[1])} | {ap} |", flush=True)

print("\nWhere the error is, PF-HC (Office 50 walks, Luebbers 30): RMSE over all walks' waypoints "
      "before the second scan (global localisation) and from it on (tracking), with the filter's "
      "own spread sqrt(trace cov) beside each\n")
print("| layout | APs heard per scan | mean RMSE | known start | 10,000 particles "
      "| before 2nd scan: error / spread | share of squared error | from 2nd scan: error / spread |\n"
      "|---|---:|---:|---:|---:|---|---:|---|")
for layout, n in (("TA-Office", 50), ("Luebbers", 30)):
    rs = runs(layout, n, algo="pf", mode="hc")
    known = runs(layout, n, algo="pf", mode="hc", known_start=True)
    more = runs(layout, n, algo="pf", mode="hc", n_particles=10_000)
    cfg = LocalizeConfig.from_preset("realistic", dim=2)
    e2: dict[bool, list[float]] = {True: [], False: []}
    s2: dict[bool, list[float]] = {True: [], False: []}
    heard: list[int] = []
    for k, r in enumerate(rs):
        tw = draw_trial(worlds[layout], cfg, trial=k, seed=SEED)
        scans = np.flatnonzero(tw.scan_rows)
        second = scans[1] if scans.size > 1 else tw.path.shape[0]
        early = np.arange(tw.path.shape[0]) < second
        heard += (~np.isnan(tw.rssi[scans])).sum(axis=1).tolist()
        for part in (True, False):
            e2[part] += (r.errors_m[early == part] ** 2).tolist()
            s2[part] += (r.spread_m[early == part] ** 2).tolist()
    share = sum(e2[True]) / (sum(e2[True]) + sum(e2[False]))

    pair = {part: f"{np.sqrt(np.mean(e2[part])):.2f} / {np.sqrt(np.mean(s2[part])):.2f}"
            for part in (True, False)}
    print(f"| {layout} | {np.mean(heard):.2f} | {mean_rmse(rs)} | {mean_rmse(known)} | {mean_rmse(more)} "
          f"| {pair[True]} "
          f"| {100 * share:.0f} % | {pair[False]} |", flush=True)

cfg = LocalizeConfig.from_preset("realistic", dim=2)
w = make_world(L + "TC2_METIS.lay", L + "TC2_METIS.ini", cfg)
for n in (30, 200):
    counts = []
    for k in range(n):
        tw = draw_trial(w, cfg, trial=k, seed=SEED)
        counts.append((~np.isnan(tw.rssi)).any(axis=1))
    at = np.concatenate(counts)
    print(f"\nTC2_METIS, {n} walks (seed {SEED}): {int(at.sum())} of {at.size} waypoints hear an AP "
          f"({100 * at.mean():.1f} %), {sum(bool(c.any()) for c in counts)} walks hear one at all")
(x0, y0), (x1, y1) = w.layout.bbox
print(f"TC2_METIS: {w.layout.n_aps} APs in {x1 - x0:.0f} m x {y1 - y0:.0f} m; their 15 m discs cover at most "
      f"{100 * w.layout.n_aps * np.pi * 15 ** 2 / ((x1 - x0) * (y1 - y0)):.1f} % of the plan")
