"""The multi-wall term in the held-out buildings, paired on the same 30 walks: the realistic
filter without it (docs/results/heldout_presets/heldout.json) against with it (wall_term/heldout.json).

    python docs/results/heldout_presets/wall_term/paired.py > docs/results/heldout_presets/wall_term/paired.md

wall_term/heldout.json is ``python -m deeplocnet.experiments.heldout --fold-dir
distance=/tmp/dlnetI/folds_tiny --layouts ../shared/data/layouts --folds 4 --trials 30 --preset
realistic-walls --jobs 1 --out docs/results/heldout_presets/wall_term`` (the realistic set plus
``experiments.localize.WALL_TERM``: 3 dB per wall, NLOS 0 / 6 dB, counts within 45 m; every
per-walk figure equal to the run at 6292527, when REALISTIC_FILTER held the term).
"""

import json
from pathlib import Path

import numpy as np

HERE = Path(__file__).parent
before = json.loads((HERE.parent / "heldout.json").read_text())["table"]
after = json.loads((HERE / "heldout.json").read_text())["table"]
UNTOUCHED = ("11Dbibli", "edge", "defdiff", "defsthdiff", "testair0", "defstr")
CELLS = ("2D PF-HC", "2D PF-SC", "2D FS-HC", "2D FS-SC")
KEY, KEY_WALLS = "distance realistic", "distance"   # the walls run has one preset: no suffix
rng = np.random.default_rng(0)
print("| layout | cell | without the term | with it | with - without (95 % bootstrap CI) |")
print("|---|---|---:|---:|---|")
means: dict[bool, list[list[float]]] = {True: [], False: []}
for lay in before:
    if lay == "TC2_METIS":          # no AP heard: dead reckoning either way
        continue
    rows = []
    for cell in CELLS:
        a = np.array(before[lay][KEY][cell]["rmse_m"]["per_trial"])
        b = np.array(after[lay][KEY_WALLS][cell]["rmse_m"]["per_trial"])
        d = b - a
        boot = [rng.choice(d, d.size).mean() for _ in range(2000)]
        rows.append([a.mean(), b.mean()])
        print(f"| {lay} | {cell} | {a.mean():.2f} | {b.mean():.2f} | {d.mean():+.2f} "
              f"({np.percentile(boot, 2.5):+.2f}, {np.percentile(boot, 97.5):+.2f}) |")
    means[lay in UNTOUCHED].append(rows)
for untouched, label in ((False, "tuning layouts (4)"), (True, "untouched layouts (6)")):
    m = np.array(means[untouched]).mean(axis=0)
    print(f"\nMean over the {label}, PF-HC / PF-SC / FS-HC / FS-SC: without "
          + " / ".join(f"{x:.2f}" for x in m[:, 0]) + ", with " + " / ".join(f"{x:.2f}" for x in m[:, 1]))
