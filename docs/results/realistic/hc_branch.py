"""hc on the NLOS branch (``hc_nlos="branch"``, the realistic preset's, FastSLAM's and the PF's):
the tuning layouts' figures behind the choice.

    python docs/results/realistic/hc_branch.py > docs/results/realistic/hc_branch.md

The tuning layouts (Office, Luebbers, homeK_vf, TC1_METIS), 20 walks (trials 0-19, seed 1), the
shipped classifier, ``LocalizeConfig.from_preset("realistic", ...)``; mean RMSE in metres.

1. Why: HC against SC and NC with hc dropping its NLOS calls (the PF's hc and FastSLAM's
   former one).
2. FastSLAM's hc, drop against branch, over whole walks and split at the second scan (RMSE over
   the waypoints before it: the global start; and from it on).
3. The PF's hc, drop against branch (the runtime's option since 570468b; before it, this
   section wrapped ``db_likelihood.loglik`` the same way and printed the same figures).
"""

from typing import Any

import numpy as np

from deeplocnet.experiments.localize import LocalizeConfig, World, draw_trial, make_world, run_trial
from deeplocnet.experiments.localize_models import resolve_classifier

L = "../shared/data/layouts/"
TUNING = ("TA-Office", "Luebbers", "homeK_vf", "TC1_METIS")
WALKS = 20
clf, _ = resolve_classifier("default", needed=True)
worlds: dict[str, World] = {}


def runs(lay: str, **over: Any) -> tuple[float, float, float]:
    """(mean RMSE, RMSE before the second scan, RMSE from it on) over the walks."""
    cfg = LocalizeConfig.from_preset("realistic", dim=2, **over)
    if lay not in worlds:
        worlds[lay] = make_world(L + lay + ".lay", L + lay + ".ini", cfg)
    w = worlds[lay]
    rm, pre, post = [], [], []
    for k in range(WALKS):
        r = run_trial(w, cfg, trial=k, seed=1, classifier=clf)
        rows = np.flatnonzero(draw_trial(w, cfg, trial=k, seed=1).scan_rows)
        cut = rows[1] if rows.size > 1 else r.errors_m.size
        rm.append(r.rmse_m)
        pre += list(r.errors_m[:cut] ** 2)
        post += list(r.errors_m[cut:] ** 2)
    return float(np.mean(rm)), float(np.sqrt(np.mean(pre))), float(np.sqrt(np.mean(post)))


print(f"1. HC, SC and NC, hc dropping its NLOS calls ({WALKS} walks, mean RMSE m)\n")
print("| layout | PF-HC | PF-SC | PF-NC | FS-HC (drop) | FS-SC | FS-NC |")
print("|---|---:|---:|---:|---:|---:|---:|")
for lay in TUNING:
    cells = [runs(lay, algo=a, mode=m, hc_nlos="drop")[0]
             for a in ("pf", "fastslam") for m in ("hc", "sc", "nc")]
    print(f"| {lay} | " + " | ".join(f"{x:.2f}" for x in cells) + " |", flush=True)


def drop_against_branch(number: int, who: str, algo: str) -> None:
    """Section ``number``: ``algo``'s hc, drop against branch, per layout and their mean."""
    print(f"\n{number}. {who} hc, drop against branch ({WALKS} walks): mean RMSE; RMSE before the second "
          "scan / from it on\n")
    print("| layout | drop | branch | drop: before / from | branch: before / from |\n|---|---:|---:|---|---|")
    means: dict[str, list[float]] = {"drop": [], "branch": []}
    for lay in TUNING:
        d, b = (runs(lay, algo=algo, mode="hc", hc_nlos=h) for h in ("drop", "branch"))
        means["drop"].append(d[0])
        means["branch"].append(b[0])
        print(f"| {lay} | {d[0]:.2f} | {b[0]:.2f} | {d[1]:.2f} / {d[2]:.2f} | {b[1]:.2f} / {b[2]:.2f} |",
              flush=True)
    print(f"| mean | {np.mean(means['drop']):.3f} | {np.mean(means['branch']):.3f} | | |")


drop_against_branch(2, "FastSLAM's", "fastslam")
drop_against_branch(3, "The PF's", "pf")
