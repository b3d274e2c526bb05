"""The realistic preset's multi-wall term: what a counted wall costs, and the sweep over its settings.

    python docs/results/realistic/wall_loss.py > docs/results/realistic/wall_loss.md

1. The simulated RSSI (the realistic world's scans, 40 walks per tuning layout, seed 1) at the
   true positions, less the free-space model the filter uses, by the number of walls the
   floor map puts between AP and walker (runtime/wallcount.py, 0.5 m raster, not capped here
   beyond 10): mean and std of the residual, and the share of pairs the simulator labels LOS.
2. The sweep: ``LocalizeConfig.from_preset("realistic-noterm", ...)`` (the realistic filter
   before the learned loss: no term, NLOS 6 / 8 dB) with the overrides shown, the
   four tuning layouts (Office, Luebbers, homeK_vf, TC1_METIS), PF and FastSLAM, HC and SC,
   20 walks (trials 0-19, seed 1), the shipped classifier; mean RMSE in metres.
"""

import json
import sys

import numpy as np

from deeplocnet.experiments.localize import LocalizeConfig, draw_trial, make_world, run_trial
from deeplocnet.experiments.localize_models import resolve_classifier
from deeplocnet.runtime.wallcount import WallCounts

L = "../shared/data/layouts/"
TUNING = ("TA-Office", "Luebbers", "homeK_vf", "TC1_METIS")
CELLS = (("pf", "hc"), ("pf", "sc"), ("fastslam", "hc"), ("fastslam", "sc"))
OFF = {"wall_loss_db": 0.0, "nlos_loss_db": 6.0, "nlos_db_std": 8.0}     # the preset (no term)
SETTINGS = [
    OFF,
    {"wall_loss_db": 3.0, "nlos_loss_db": 6.0, "nlos_db_std": 8.0},
    {"wall_loss_db": 3.0, "nlos_loss_db": 3.0, "nlos_db_std": 8.0},
    {"wall_loss_db": 3.0, "nlos_loss_db": 0.0, "nlos_db_std": 8.0},
    {"wall_loss_db": 4.0, "nlos_loss_db": 2.0, "nlos_db_std": 8.0},
    {"wall_loss_db": 5.0, "nlos_loss_db": 0.0, "nlos_db_std": 8.0},
    {"wall_loss_db": 4.0, "nlos_loss_db": 0.0, "nlos_db_std": 10.0},
    {"wall_loss_db": 2.0, "nlos_loss_db": 1.5, "nlos_db_std": 6.0},
    {"wall_loss_db": 2.5, "nlos_loss_db": 1.5, "nlos_db_std": 6.0},
    {"wall_loss_db": 3.0, "nlos_loss_db": 1.5, "nlos_db_std": 6.0},
    {"wall_loss_db": 3.5, "nlos_loss_db": 1.5, "nlos_db_std": 6.0},
    {"wall_loss_db": 3.0, "nlos_loss_db": 0.0, "nlos_db_std": 6.0},     # the best: WALL_TERM, not adopted
    {"wall_loss_db": 3.0, "nlos_loss_db": 1.5, "nlos_db_std": 6.0, "wall_count_resolution_m": 0.25},
    {"wall_loss_db": 3.0, "nlos_loss_db": 1.5, "nlos_db_std": 6.0, "wall_count_max": 3},
]


def residual_by_count(walks: int = 40) -> None:
    print("Simulated RSSI less the filter's free-space model at the true position, by walls counted "
          f"(realistic world, {walks} walks per layout, seed 1)\n")
    print("| layout | walls | pairs | mean residual (dB) | std (dB) | LOS share |")
    print("|---|---:|---:|---:|---:|---:|")
    for lay in TUNING:
        cfg = LocalizeConfig.from_preset("realistic", dim=2)
        w = make_world(L + lay + ".lay", L + lay + ".ini", cfg)
        wc = WallCounts(w.floor_map(cfg.map_resolution_m), w.ap_true, max_walls=10)
        e_all, c_all, los_all = [], [], []
        for k in range(walks):
            tw = draw_trial(w, cfg, trial=k, seed=1)
            cnt = wc.count_at(tw.path[:, 0], tw.path[:, 1]).T                   # (T, M)
            d = np.maximum(np.linalg.norm(tw.path[:, None, :] - w.ap_true[None], axis=2), 1.0)
            mu = w.ranging.rssi(1.0) - 10 * w.ranging.path_loss_exponent * np.log10(d)
            e = tw.rssi - mu
            ok = ~np.isnan(e)
            e_all.append(e[ok])
            c_all.append(cnt[ok])
            los_all.append(tw.los[ok])
        e, c, los = (np.concatenate(a) for a in (e_all, c_all, los_all))
        slope = np.polyfit(np.minimum(c, 5), e, 1)[0]
        for n in range(11):
            m = c == n
            if m.sum() >= 20:
                print(f"| {lay} | {n} | {m.sum()} | {e[m].mean():.2f} | {e[m].std():.2f} "
                      f"| {los[m].mean():.2f} |")
        print(f"| {lay} | fit: dB per wall (0-5) | {e.size} | {slope:.2f} | | |")
    print()


def sweep(walks: int = 20) -> None:
    clf, _ = resolve_classifier("default", needed=True)
    print(f"The sweep: mean RMSE (m) over {walks} walks per layout, PF-HC / PF-SC / FS-HC / FS-SC\n")
    head = " | ".join(TUNING)
    print(f"| wall dB | NLOS dB / std | other | {head} | HC mean | SC mean | all |")
    print("|---:|---|---|" + "---|" * len(TUNING) + "---:|---:|---:|")
    for over in SETTINGS:
        res = np.empty((len(TUNING), len(CELLS)))
        for i, lay in enumerate(TUNING):
            world = None
            for c, (algo, mode) in enumerate(CELLS):
                cfg = LocalizeConfig.from_preset("realistic-noterm", algo=algo, mode=mode, dim=2, **over)
                world = world or make_world(L + lay + ".lay", L + lay + ".ini", cfg)
                res[i, c] = np.mean([run_trial(world, cfg, trial=k, seed=1, classifier=clf).rmse_m
                                     for k in range(walks)])
        other = {k: v for k, v in over.items() if k not in OFF} or ""
        cells = " | ".join(" / ".join(f"{x:.2f}" for x in row) for row in res)
        print(f"| {over['wall_loss_db']:g} | {over['nlos_loss_db']:g} / {over['nlos_db_std']:g} | "
              f"{json.dumps(other) if other else ''} | {cells} | {res[:, [0, 2]].mean():.3f} | "
              f"{res[:, [1, 3]].mean():.3f} | {res.mean():.3f} |", flush=True)


if __name__ == "__main__":
    residual_by_count()
    if "--residual-only" not in sys.argv:
        sweep()
