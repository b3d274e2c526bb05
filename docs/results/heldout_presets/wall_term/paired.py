"""The multi-wall term in the held-out buildings, paired on the same 30 walks: the realistic
filter without it (docs/results/heldout_presets/heldout.json) against with it (wall_term/heldout.json).

    python docs/results/heldout_presets/wall_term/paired.py > docs/results/heldout_presets/wall_term/paired.md

wall_term/heldout.json is ``python -m deeplocnet.experiments.heldout --fold-dir
distance=/tmp/dlnetI/folds_tiny --layouts ../shared/data/layouts --folds 4 --trials 30 --preset
realistic-walls --jobs 1 --out docs/results/heldout_presets/wall_term`` (the realistic set plus
``experiments.localize.WALL_TERM``: 3 dB per wall, NLOS 0 / 6 dB, counts within 45 m; every
per-walk figure equal to the run at 6292527, when REALISTIC_FILTER held the term).
"""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))   # paired_common, one folder up
from paired_common import CELLS, UNTOUCHED, ci, per_trial, scored, table  # noqa: E402

before = table()
after = table("wall_term")
KEY, KEY_WALLS = "distance realistic", "distance"   # the walls run has one preset: no suffix
rng = np.random.default_rng(0)
print("| layout | cell | without the term | with it | with - without (95 % bootstrap CI) |")
print("|---|---|---:|---:|---|")
means: dict[bool, list[list[float]]] = {True: [], False: []}
for lay in scored(before):
    rows = []
    for cell in CELLS:
        a = per_trial(before, lay, cell, KEY)
        b = per_trial(after, lay, cell, KEY_WALLS)
        rows.append([a.mean(), b.mean()])
        print(f"| {lay} | {cell} | {a.mean():.2f} | {b.mean():.2f} | {ci(b - a, rng)} |")
    means[lay in UNTOUCHED].append(rows)
for untouched, label in ((False, "tuning layouts (4)"), (True, "untouched layouts (6)")):
    m = np.array(means[untouched]).mean(axis=0)
    print(f"\nMean over the {label}, PF-HC / PF-SC / FS-HC / FS-SC: without "
          + " / ".join(f"{x:.2f}" for x in m[:, 0]) + ", with " + " / ".join(f"{x:.2f}" for x in m[:, 1]))
