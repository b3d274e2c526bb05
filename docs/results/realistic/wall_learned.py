"""The realistic preset's learned wall loss (runtime/wallcount.py ``WallLoss``): the sweep on the
four tuning layouts and what the filter learns there.

    python docs/results/realistic/wall_learned.py > docs/results/realistic/wall_learned.md

1. The sweep: ``LocalizeConfig.from_preset(preset, ...)`` with the overrides shown, the tuning
   layouts (Office, Luebbers, homeK_vf, TC1_METIS), PF and FastSLAM, HC and SC (the NC rows:
   PF-NC / FS-NC), 20 walks (trials 0-19, seed 1), the shipped classifier; mean RMSE in metres.
   ``realistic-walls-learned`` is the realistic filter with ``experiments.localize.WALL_LEARNED``
   (the loss learned per particle from U(0, 15) dB per wall, 0.1 dB random walk per scan, NLOS
   0 / 6 dB; since adopted, the same as ``realistic``); ``realistic-walls`` the fixed 3 dB term
   (WALL_TERM); ``realistic-noterm`` no term (NLOS 6 / 8 dB, the former default).
   Every row runs with FastSLAM's hc dropping its NLOS calls (``hc_nlos="drop"``), as when the
   sweep was made: the preset's "branch" came after it (docs/RESULTS.md, "Realistic preset").
2. The loss learned: the PF-SC filter's weighted mean of the per-particle loss at each walk's
   end (``estimate_wall_loss``), median and quartiles over the 20 walks, beside the dB per wall
   fitted to the simulated RSSI at the true positions (docs/results/realistic/wall_loss.md).
"""

import json

import numpy as np

import deeplocnet.experiments.localize as loc
from deeplocnet.experiments.localize import LocalizeConfig, make_world, run_trial
from deeplocnet.experiments.localize_models import resolve_classifier

L = "../shared/data/layouts/"
TUNING = ("TA-Office", "Luebbers", "homeK_vf", "TC1_METIS")
CELLS = (("pf", "hc"), ("pf", "sc"), ("fastslam", "hc"), ("fastslam", "sc"))
NC = (("pf", "nc"), ("fastslam", "nc"))
LEARNED = "realistic-walls-learned"
SETTINGS: list[tuple[str, dict[str, object], tuple[tuple[str, str], ...]]] = [
    ("realistic-noterm", {}, CELLS),
    ("realistic-walls", {}, CELLS),
    (LEARNED, {}, CELLS),                                          # the preset (WALL_LEARNED)
    (LEARNED, {"wall_loss_max_db": 10.0}, CELLS),
    (LEARNED, {"wall_loss_max_db": 20.0}, CELLS),
    (LEARNED, {"wall_loss_max_db": 30.0}, CELLS),
    (LEARNED, {"wall_loss_min_db": 1.0, "wall_loss_max_db": 20.0}, CELLS),
    (LEARNED, {"wall_loss_jitter_db": 0.0}, CELLS),
    (LEARNED, {"wall_loss_jitter_db": 0.03}, CELLS),
    (LEARNED, {"wall_loss_jitter_db": 0.3}, CELLS),
    (LEARNED, {"nlos_loss_db": 6.0, "nlos_db_std": 8.0}, CELLS),
    (LEARNED, {"nlos_loss_db": 3.0, "nlos_db_std": 8.0}, CELLS),
    (LEARNED, {"nlos_loss_db": 1.5, "nlos_db_std": 6.0}, CELLS),
    (LEARNED, {"walls_explain_nlos": True}, CELLS),
    ("realistic-walls", {"walls_explain_nlos": True}, CELLS),
    ("realistic-walls", {}, NC),
    (LEARNED, {}, NC),
]
FIT = {"TA-Office": 3.26, "Luebbers": 16.84, "homeK_vf": 5.88, "TC1_METIS": 1.74}   # wall_loss.md


def sweep(clf: object, walks: int = 20) -> None:
    print(f"The sweep: mean RMSE (m) over {walks} walks per layout, PF-HC / PF-SC / FS-HC / FS-SC "
          "(NC rows: PF-NC / FS-NC)\n")
    print(f"| preset | overrides | cells | {' | '.join(TUNING)} | mean |")
    print("|---|---|---|" + "---|" * len(TUNING) + "---:|")
    for preset, over, cells in SETTINGS:
        res = np.empty((len(TUNING), len(cells)))
        for i, lay in enumerate(TUNING):
            world = None
            for c, (algo, mode) in enumerate(cells):
                cfg = LocalizeConfig.from_preset(preset, algo=algo, mode=mode, dim=2,
                                                 **{"hc_nlos": "drop", **over})
                world = world or make_world(L + lay + ".lay", L + lay + ".ini", cfg)
                res[i, c] = np.mean([run_trial(world, cfg, trial=k, seed=1, classifier=clf).rmse_m
                                     for k in range(walks)])
        row = " | ".join(" / ".join(f"{x:.2f}" for x in r) for r in res)
        kind = "NC" if cells == NC else "HC, SC"
        print(f"| {preset} | {json.dumps(over) if over else ''} | {kind} | {row} | {res.mean():.3f} |",
              flush=True)
    print()


def learned(clf: object, walks: int = 20) -> None:
    made: list[loc.ParticleFilter] = []

    class Kept(loc.ParticleFilter):                  # keeps the filter run_trial builds
        def __init__(self, *a: object, **k: object) -> None:
            super().__init__(*a, **k)  # type: ignore[arg-type]
            made.append(self)

    plain, loc.ParticleFilter = loc.ParticleFilter, Kept   # type: ignore[misc]
    try:
        print(f"The loss learned (PF-SC, {LEARNED}, {walks} walks): the weighted mean at each walk's "
              "end, dB per wall\n")
        print("| layout | fitted to the simulated RSSI | learned: median | quartiles | mean spread in "
              "the cloud |")
        print("|---|---:|---:|---|---:|")
        for lay in TUNING:
            cfg = LocalizeConfig.from_preset(LEARNED, algo="pf", mode="sc", dim=2)
            world = make_world(L + lay + ".lay", L + lay + ".ini", cfg)
            est = []
            for k in range(walks):
                made.clear()
                run_trial(world, cfg, trial=k, seed=1, classifier=clf)
                est.append(made[0].estimate_wall_loss())
            m, s = np.array(est).T
            q1, q2, q3 = np.percentile(m, [25, 50, 75])
            print(f"| {lay} | {FIT[lay]:.1f} | {q2:.1f} | {q1:.1f}-{q3:.1f} | {s.mean():.1f} |", flush=True)
    finally:
        loc.ParticleFilter = plain   # type: ignore[misc]
    print()


if __name__ == "__main__":
    classifier, _ = resolve_classifier("default", needed=True)
    learned(classifier)
    sweep(classifier)
