"""The realistic preset's parts removed one at a time (Office 2D, PF, the 50 walks of the table).

    python docs/results/realistic_ablation.py > docs/results/realistic/ablation.md

Each row is ``LocalizeConfig.from_preset("realistic", ...)`` with the override shown, run as
``deeplocnet experiments`` runs a cell (same trials, same seeds, the shipped classifier).
"""

import math

import numpy as np

from deeplocnet.experiments.localize import NO_WALL_TERM, WALL_TERM, LocalizeConfig, make_world, run_trial
from deeplocnet.experiments.localize_models import resolve_classifier

L = "../shared/data/layouts/"
# the learned wall loss needs the map and the dB likelihood: the rows without either go without it
NO_TERM = {"wall_loss_learn": False}
# NO_WALL_TERM and WALL_TERM pin hc_nlos="drop" (their presets were measured so): here each row
# removes one part, so they keep the frozen set's hc (its own row below)
NO_WALL = {k: v for k, v in NO_WALL_TERM.items() if k != "hc_nlos"}
FIXED_WALL = {k: v for k, v in WALL_TERM.items() if k != "hc_nlos"}
ROWS = [
    ("the frozen set", {}),
    ("hc dropping its NLOS calls (`realistic-hcdrop`)", {"hc_nlos": "drop"}),
    ("without the learned wall loss (NLOS 6 / 8 dB)", NO_WALL),
    ("without the floor map (nor the wall term; NLOS 0 / 6 dB kept)", {"floor_map": False, **NO_TERM}),
    ("without the pose state", {"pose": False}),
    ("without map and pose (nor the wall term; NLOS 0 / 6 dB kept)",
     {"floor_map": False, "pose": False, **NO_TERM}),
    ("range likelihood (5 m std) instead of dB (nor the wall term)", {"likelihood": "range", **NO_TERM}),
    ("without the sensing-range evidence", {"unheard_penalty": 0.0, "heard_penalty": 0.0}),
    ("hard walls (`wall_penalty = inf`)", {"wall_penalty": math.inf}),
    ("the runtime's default tempering (5 scans)", {"temper_scans": None}),
    ("a fixed wall loss instead (3 dB per wall, NLOS 0 / 6 dB; not adopted)", FIXED_WALL),
]
clf, _ = resolve_classifier("default", needed=True)
print("| filter | PF-HC | PF-SC |\n|---|---:|---:|")
world = None
for label, over in ROWS:
    means = []
    for mode in ("hc", "sc"):
        cfg = LocalizeConfig.from_preset("realistic", algo="pf", mode=mode, dim=2, **over)
        world = world or make_world(L + "TA-Office.lay", L + "TA-Office.ini", cfg)
        means.append(np.mean([run_trial(world, cfg, trial=k, seed=1, classifier=clf).rmse_m
                              for k in range(50)]))
    print(f"| {label} | {means[0]:.2f} | {means[1]:.2f} |", flush=True)
