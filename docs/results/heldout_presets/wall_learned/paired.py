"""The learned wall loss in the held-out buildings, paired on the same 30 walks: the realistic
filter (no term, docs/results/heldout_presets/heldout.json), the fixed 3 dB term
(wall_term/heldout.json) and the learned loss (wall_learned/heldout.json).

    cd docs/results/heldout_presets/wall_learned && python paired.py > paired.md

wall_learned/heldout.json is ``python -m deeplocnet.experiments.heldout --fold-dir
distance=/tmp/dlnetI/folds_tiny --layouts ../shared/data/layouts --folds 4 --trials 30 --preset
realistic-walls-learned --jobs 1 --out docs/results/heldout_presets/wall_learned`` (the realistic
set plus ``experiments.localize.WALL_LEARNED``: the loss per wall learned per particle from
U(0, 15) dB, 0.1 dB random walk per scan, NLOS 0 / 6 dB, counts within 45 m).
"""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))   # paired_common, one folder up
from paired_common import CELLS, UNTOUCHED, per_trial, scored, table  # noqa: E402
from paired_common import ci as _ci  # noqa: E402

runs = {
    "none": (table(), "distance realistic"),
    "fixed": (table("wall_term"), "distance"),
    "learned": (table("wall_learned"), "distance"),
}
rng = np.random.default_rng(0)


def per_run(run: str, lay: str, cell: str) -> np.ndarray:
    tab, key = runs[run]
    return per_trial(tab, lay, cell, key)


def ci(d: np.ndarray) -> str:
    return _ci(d, rng)


print("| layout | cell | no term | fixed 3 dB | learned | learned - no term (95 % bootstrap CI) "
      "| learned - fixed (95 % CI) |")
print("|---|---|---:|---:|---:|---|---|")
means: dict[bool, list[list[list[float]]]] = {True: [], False: []}
compact: list[str] = []
for lay in scored(runs["none"][0]):
    rows = []
    for cell in CELLS:
        a, f, b = (per_run(r, lay, cell) for r in ("none", "fixed", "learned"))
        rows.append([a.mean(), f.mean(), b.mean()])
        print(f"| {lay}{'' if lay in UNTOUCHED else ' (tuning)'} | {cell} | {a.mean():.2f} | {f.mean():.2f} "
              f"| {b.mean():.2f} | {ci(b - a)} | {ci(b - f)} |")
    means[lay in UNTOUCHED].append(rows)
    compact.append(f"| {lay}{'' if lay in UNTOUCHED else ' (tuning)'} | "
                   + " | ".join(" / ".join(f"{r[i]:.2f}" for r in rows) for i in range(3)) + " |")
print("\nPer layout, PF-HC / PF-SC / FS-HC / FS-SC\n")
print("| layout | no term | fixed 3 dB | learned |\n|---|---|---|---|")
print("\n".join(compact))
for untouched, label in ((False, "tuning layouts (4)"), (True, "untouched layouts (6)")):
    m = np.array(means[untouched]).mean(axis=0)
    cols = [" / ".join(f"{x:.2f}" for x in m[:, i]) for i in range(3)]
    print(f"\nMean over the {label}, PF-HC / PF-SC / FS-HC / FS-SC: no term {cols[0]}, fixed 3 dB "
          f"{cols[1]}, learned {cols[2]} (all cells: {m[:, 0].mean():.2f}, {m[:, 1].mean():.2f}, "
          f"{m[:, 2].mean():.2f})")
# pooled over the untouched layouts' walks: learned - no term, the walks resampled within each layout
print("\nPooled over the untouched layouts, learned - no term (95 % bootstrap CI, walks resampled "
      "within each layout):")
boot_rng = np.random.default_rng(1)
for label, cells in (("HC", ("2D PF-HC", "2D FS-HC")), ("SC", ("2D PF-SC", "2D FS-SC")), ("all", CELLS)):
    d = np.array([[per_run("learned", lay, c) - per_run("none", lay, c) for c in cells]
                  for lay in UNTOUCHED])                                      # (layouts, cells, walks)
    boots = [d[:, :, boot_rng.integers(0, d.shape[2], d.shape[2])].mean() for _ in range(2000)]
    lo, hi = np.percentile(boots, [2.5, 97.5])
    print(f"- {label}: {d.mean():+.3f} m ({lo:+.3f}, {hi:+.3f})")
