"""FastSLAM's hc on the NLOS branch in the held-out buildings, paired on the same 30 walks: the
realistic filter before (FastSLAM's hc dropping its NLOS calls, now ``--preset
realistic-hcdrop``: wall_learned/heldout.json) and after (this folder's heldout.json).

    cd docs/results/heldout_presets/hc_branch && python paired.py > paired.md

hc_branch/heldout.json is ``python -m deeplocnet.experiments.heldout --fold-dir
distance=/tmp/dlnetI/folds_tiny --layouts ../shared/data/layouts --folds 4 --trials 30 --preset
realistic --jobs 1 --out DIR`` (the fold LUTs it writes into DIR are not kept here).
"""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))   # paired_common, one folder up
from paired_common import CELLS, UNTOUCHED, identical, paired_cell, per_trial, pooled, scored, table  # noqa: E402

runs = {
    "drop": table("wall_learned"),
    "branch": table("hc_branch"),
}
rng = np.random.default_rng(0)


def per_run(run: str, lay: str, cell: str) -> np.ndarray:
    return per_trial(runs[run], lay, cell)


same = identical(runs["drop"], runs["branch"], ("2D PF-HC", "2D PF-SC", "2D FS-SC"))
print(f"PF-HC, PF-SC and FS-SC identical walk for walk in both runs: {same}\n")
print("FS-HC, mean RMSE (m) over 30 walks\n")
print("| layout | drop | branch | branch - drop (95 % bootstrap CI) | walks better / worse |")
print("|---|---:|---:|---|---|")
rows, diffs = paired_cell(runs["drop"], runs["branch"], "2D FS-HC", rng)
print("\n".join(rows))
boot_rng = np.random.default_rng(1)
for untouched, label in ((True, "untouched layouts (6)"), (False, "tuning layouts (4)")):
    mean, lo, hi = pooled(diffs[untouched], boot_rng)
    lays = [lay for lay in scored(runs["drop"]) if (lay in UNTOUCHED) == untouched]
    allc = {r: np.mean([per_run(r, lay, c).mean() for lay in lays for c in CELLS]) for r in runs}
    fs = {r: np.mean([per_run(r, lay, "2D FS-HC").mean() for lay in lays]) for r in runs}
    print(f"\nThe {label}: FS-HC {fs['drop']:.2f} -> {fs['branch']:.2f} m, pooled over their walks "
          f"{mean:+.3f} m (95 % CI {lo:+.3f} to {hi:+.3f}, walks resampled within each layout); "
          f"all four cells {allc['drop']:.2f} -> {allc['branch']:.2f} m; the largest cell "
          f"{max(per_run('branch', lay, c).mean() for lay in lays for c in CELLS):.2f} m")
