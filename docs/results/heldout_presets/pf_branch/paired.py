"""The PF's hc on the NLOS branch in the held-out buildings, paired on the same 30 walks: the
realistic filter before (FastSLAM's hc on the branch, the PF's dropping: hc_branch/heldout.json)
and after (both on the branch, this folder's heldout.json); and the whole change against
``--preset realistic-hcdrop`` (both filters' hc dropping: wall_learned/heldout.json).

    cd docs/results/heldout_presets/pf_branch && python paired.py > paired.md

pf_branch/heldout.json is ``python -m deeplocnet.experiments.heldout --fold-dir
distance=/tmp/dlnetI/folds_tiny --layouts ../shared/data/layouts --folds 4 --trials 30 --preset
realistic --jobs 1 --out DIR`` (the fold LUTs it writes into DIR are not kept here).
"""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))   # paired_common, one folder up
from paired_common import CELLS, UNTOUCHED, identical, paired_cell, per_trial, pooled, scored, table  # noqa: E402

runs = {
    "hcdrop": table("wall_learned"),
    "drop": table("hc_branch"),
    "branch": table("pf_branch"),
}
rng = np.random.default_rng(0)


def per_run(run: str, lay: str, cell: str) -> np.ndarray:
    return per_trial(runs[run], lay, cell)


same = identical(runs["drop"], runs["branch"], ("2D PF-SC", "2D FS-HC", "2D FS-SC"))
print(f"PF-SC, FS-HC and FS-SC identical walk for walk in both runs: {same}\n")
print("PF-HC, mean RMSE (m) over 30 walks; PF-SC beside it\n")
print("| layout | drop | branch | branch - drop (95 % bootstrap CI) | walks better / worse | PF-SC |")
print("|---|---:|---:|---|---|---:|")
lays = scored(runs["drop"])
rows, diffs = paired_cell(runs["drop"], runs["branch"], "2D PF-HC", rng)
for lay, row in zip(lays, rows, strict=True):
    print(f"{row} {per_run('branch', lay, '2D PF-SC').mean():.2f} |")
boot_rng = np.random.default_rng(1)
for untouched, label in ((True, "untouched layouts (6)"), (False, "tuning layouts (4)")):
    mean, lo, hi = pooled(diffs[untouched], boot_rng)
    group = [lay for lay in lays if (lay in UNTOUCHED) == untouched]
    allc = {r: np.mean([per_run(r, lay, c).mean() for lay in group for c in CELLS]) for r in runs}
    pf = {r: np.mean([per_run(r, lay, "2D PF-HC").mean() for lay in group]) for r in runs}
    print(f"\nThe {label}: PF-HC {pf['drop']:.2f} -> {pf['branch']:.2f} m, pooled over their walks "
          f"{mean:+.3f} m (95 % CI {lo:+.3f} to {hi:+.3f}, walks resampled within each layout); "
          f"all four cells {allc['drop']:.2f} -> {allc['branch']:.2f} m (realistic-hcdrop "
          f"{allc['hcdrop']:.2f}); the largest cell "
          f"{max(per_run('branch', lay, c).mean() for lay in group for c in CELLS):.2f} m")
print("\nBoth filters' hc on the branch against realistic-hcdrop, mean RMSE (m), PF-HC / PF-SC / "
      "FS-HC / FS-SC\n")
print("| layout | realistic-hcdrop | realistic |\n|---|---|---|")
for lay in lays:
    row = {r: " / ".join(f"{per_run(r, lay, c).mean():.2f}" for c in CELLS) for r in ("hcdrop", "branch")}
    print(f"| {lay}{'' if lay in UNTOUCHED else ' (tuning)'} | {row['hcdrop']} | {row['branch']} |")
