"""Supplementary tables for docs/RESULTS.md: replay over modes and seeds, noise-reading study.

    python -m deeplocnet.experiments.extra replay --data ../shared/data/name-building \\
        [--seeds 10] [--model default] [--out docs/results]
    python -m deeplocnet.experiments.extra sz-study --layout L.lay --ini L.ini \\
        [--trials 30] [--model default] [--out docs/results]
    python -m deeplocnet.experiments.extra paired --table docs/results/table2.json --a mix --b sc

``replay``: trial 1 through PF and FastSLAM in every mode, ATE mean and std
over seeds (Sim(2) and SE(2) alignment) beside odometry alone, plus a
ranging-model sensitivity (FSPL from 0 dBm, as the paper, vs 15 / 20 dBm).
``paired``: one mode against another on the same trials (from table2.json),
mean difference with a bootstrap 95 % interval. ``sz-study``: the three
readings of the paper's measurement noise (Table III: std in [10, 100] m;
the authors' code: std in [10, 100] map units = [2.5, 25] m; Algorithm 1:
a variance in [10, 100] m^2) on the 2D Office grid.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Any

import numpy as np

from deeplocnet.cli_support import guarded
from deeplocnet.experiments.grid import grid_cells, json_clean, run_grid, summarise
from deeplocnet.experiments.localize import LocalizeConfig
from deeplocnet.experiments.localize_models import resolve_classifier
from deeplocnet.experiments.replay import ReplayConfig, replay
from deeplocnet.output import md_table
from deeplocnet.runtime._checks import MODES
from deeplocnet.runtime.algorithms import ALGOS
from deeplocnet.sites.robot_trial import load_trial

# label -> per-AP likelihood std range (m); "variance" is approximated by the std of its ends
SZ_READINGS: dict[str, tuple[float, float]] = {
    "std U[10, 100] m (Table III as printed)": (10.0, 100.0),
    "std U[2.5, 25] m (authors' code: [10, 100] map units)": (2.5, 25.0),
    "var U[10, 100] m^2 (Algorithm 1: sz is a variance)": (10.0**0.5, 10.0),
}


def replay_table(data_dir: str, *, seeds: int, model: str | None) -> dict[str, Any]:
    d = data_dir
    trial = load_trial(os.path.join(d, "aps.csv"), os.path.join(d, "trial1", "wifi.csv"),
                       os.path.join(d, "trial1", "odom.csv"), os.path.join(d, "trial1", "ground_truth.csv"))
    clf, text = resolve_classifier(model, needed=True)
    rows: list[dict[str, Any]] = []
    odo: dict[str, float] = {}
    for tx in (0.0, 15.0, 20.0):
        for algo in ALGOS:
            for mode in MODES:
                cfg = ReplayConfig.from_preset("paper", algo=algo, mode=mode, tx_power_dbm=tx)
                res = [replay(trial, cfg, classifier=clf, seed=s) for s in range(seeds)]
                sim2 = np.array([r.ate_m for r in res], dtype=float)
                se2 = np.array([r.ate_se2_m for r in res], dtype=float)
                odo = {"sim2": float(res[0].odometry_ate_m or 0.0),
                       "se2": float(res[0].odometry_ate_se2_m or 0.0)}
                rows.append({"tx_power_dbm": tx, "algo": algo, "mode": mode,
                             "ate_sim2_mean": float(sim2.mean()), "ate_sim2_std": float(sim2.std()),
                             "ate_se2_mean": float(se2.mean()), "ate_se2_std": float(se2.std())})
    return {"classifier": text, "seeds": seeds, "odometry_ate_m": odo, "rows": rows,
            "config": ReplayConfig.from_preset("paper").__dict__, "trial": trial, "clf": clf}


def replay_figure(t: dict[str, Any], path: str) -> str:
    """Ground truth, odometry and FS-NC / FS-SC / FS-MIX (seed 0), each Sim(2)-aligned."""
    from deeplocnet.experiments.plots import replay_plot

    trial, clf = t["trial"], t["clf"]
    lines: dict[str, np.ndarray] = {}
    odo = None
    for mode in ("nc", "sc", "mix"):
        res = replay(trial, ReplayConfig.from_preset("paper", algo="fastslam", mode=mode), classifier=clf,
                     seed=0)
        assert res.aligned is not None
        lines[f"FS-{mode.upper()} (ATE {res.ate_m:.2f} m)"] = res.aligned
        odo = res
    assert odo is not None and odo.odometry_aligned is not None
    lines[f"odometry (ATE {odo.odometry_ate_m:.2f} m)"] = odo.odometry_aligned
    out: str = replay_plot(lines, trial.ground_truth[:, :2], path,
                           title="NAME trial 1, Sim(2)-aligned onto AMCL ground truth (seed 0)")
    return out


def replay_markdown(t: dict[str, Any]) -> str:
    o = t["odometry_ate_m"]
    rows = [[f"{r['tx_power_dbm']:.0f} dBm",
             f"{'FS' if r['algo'] == 'fastslam' else 'PF'}-{r['mode'].upper()}",
             f"{r['ate_sim2_mean']:.2f} +- {r['ate_sim2_std']:.2f}",
             f"{r['ate_se2_mean']:.2f} +- {r['ate_se2_std']:.2f}"] for r in t["rows"]]
    return (f"Odometry alone: ATE {o['sim2']:.2f} m (Sim(2)), {o['se2']:.2f} m (SE(2)). "
            f"Mean +- std over {t['seeds']} seeds; classifier: {t['classifier']}.\n\n"
            + md_table(["ranging P_tx", "cell", "ATE Sim(2) (m)", "ATE SE(2) (m)"], rows))


def sz_study(layout: str, ini: str, *, trials: int, model: str | None, seed: int) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for label, rng in SZ_READINGS.items():
        cfg = LocalizeConfig.from_preset("paper", measurement_std_range_m=rng)
        runs = run_grid(layout, ini, cfg, grid_cells((2,), ALGOS, ("nc", "hc", "sc")),
                        trials=trials, seed=seed, model=model, jobs=2)
        out[label] = {k: v["rmse_m"]["mean"] for k, v in summarise(runs).items()}
    return out


def sz_markdown(s: dict[str, Any], trials: int) -> str:
    cols = list(next(iter(s.values())))
    table = md_table(["measurement noise reading", *(c.split(" ", 1)[1] for c in cols)],
                     [[label, *(f"{row[c]:.2f}" for c in cols)] for label, row in s.items()])
    return table + f"\n\nMean RMSE (m), 2D Office, {trials} paired trials, paper preset otherwise."


def paired_difference(x: Any, y: Any, rng: np.random.Generator, n_boot: int = 10000) -> dict[str, Any]:
    """Means of paired ``x`` and ``y``, mean of ``x - y`` with a 95 % bootstrap CI, share x < y."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    d = x - y
    boots = d[rng.integers(0, d.size, (n_boot, d.size))].mean(axis=1)
    lo, hi = np.percentile(boots, [2.5, 97.5])
    return {"mean_a": float(x.mean()), "mean_b": float(y.mean()), "mean_diff": float(d.mean()),
            "ci95": [float(lo), float(hi)], "a_better_share": float(np.mean(d < 0)), "n": int(d.size)}


def paired(cells: dict[str, dict[str, Any]], a: str, b: str, *, seed: int = 0,
           n_boot: int = 10000, cells_b: dict[str, dict[str, Any]] | None = None,
           names: tuple[str, str] | None = None) -> list[dict[str, Any]]:
    """Mode ``a`` vs ``b`` on the same trials, per (dim, algo): mean difference, 95 % bootstrap CI.

    ``cells_b``: take ``b`` from another table2.json of the same trials (seed, preset,
    trials), e.g. one mode under two settings; ``names`` label the two sides.
    """
    rng = np.random.default_rng(seed)
    out = []
    other_cells = cells if cells_b is None else cells_b
    name_a, name_b = names if names is not None else (a, b)
    for label, s in cells.items():
        if s["mode"] != a:
            continue
        other = other_cells.get(label.rsplit("-", 1)[0] + "-" + b.upper())
        if other is None:
            continue
        if len(other["rmse_m"]["per_trial"]) != len(s["rmse_m"]["per_trial"]):
            raise ValueError(f"{label}: the two tables hold different numbers of trials")
        out.append({"cell": label.rsplit("-", 1)[0], "a": name_a, "b": name_b,
                    **paired_difference(s["rmse_m"]["per_trial"], other["rmse_m"]["per_trial"], rng,
                                        n_boot)})
    return out


def paired_markdown(rows: list[dict[str, Any]]) -> str:
    a, b = rows[0]["a"].upper(), rows[0]["b"].upper()
    body = [[r["cell"], f"{r['mean_a']:.2f}", f"{r['mean_b']:.2f}",
             f"{r['mean_diff']:+.2f} ({r['ci95'][0]:+.2f}, {r['ci95'][1]:+.2f})",
             f"{100 * r['a_better_share']:.0f} % of {r['n']}"] for r in rows]
    return md_table(["cell", f"{a} mean", f"{b} mean", f"{a} - {b} (95 % CI)",
                     f"trials where {a} < {b}"], body)


def splice(doc: str, blocks: dict[str, str]) -> str:
    """Replace each ``<!-- BEGIN name -->...<!-- END name -->`` block of ``doc`` by ``blocks[name]``."""
    for name, text in blocks.items():
        begin, end = f"<!-- BEGIN {name} -->", f"<!-- END {name} -->"
        i, j = doc.find(begin), doc.find(end)
        if i < 0 or j < i:
            raise ValueError(f"no {begin} ... {end} block in the document")
        doc = doc[: i + len(begin)] + "\n" + text.strip() + "\n" + doc[j:]
    return doc


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m deeplocnet.experiments.extra")
    sub = p.add_subparsers(dest="what", required=True)
    r = sub.add_parser("replay")
    r.add_argument("--data", required=True, help="the name-building folder")
    r.add_argument("--seeds", type=int, default=10)
    s = sub.add_parser("sz-study")
    s.add_argument("--layout", required=True)
    s.add_argument("--ini", required=True)
    s.add_argument("--trials", type=int, default=30)
    s.add_argument("--seed", type=int, default=1)
    k = sub.add_parser("splice", help="refresh the generated tables inside docs/RESULTS.md")
    k.add_argument("--doc", default="docs/RESULTS.md")
    c = sub.add_parser("paired")
    c.add_argument("--table", required=True, help="table2.json written by 'deeplocnet experiments'")
    c.add_argument("--a", default="mix")
    c.add_argument("--b", default="sc")
    c.add_argument("--table-b", default=None,
                   help="take mode --b from this table2.json (same trials) instead of --table")
    c.add_argument("--names", default=None, metavar="A,B",
                   help="labels of the two sides (default: the mode names), also the output name")
    for q in (r, s, c, k):
        q.add_argument("--model", default=None)
        q.add_argument("--out", default="docs/results")
    args = p.parse_args(argv)

    def run() -> int:
        os.makedirs(args.out, exist_ok=True)
        if args.what == "splice":
            names = {"table2": "table2.md", "realistic": "realistic/table2.md",
                     "realistic_nomap": "realistic_nomap/table2.md",
                     "realistic_ablation": "realistic/ablation.md",
                     "realistic_diagnosis": "realistic/diagnosis.md", "sz": "sz_study.md",
                     "replay": "replay_trial1.md", "mix": "paired_mix_vs_sc.md", "hc": "paired_hc_vs_sc.md",
                     "demo": "demo.txt", "physical": "physical/table2.md",
                     "physical_mix": "physical/paired_mix_vs_sc.md",
                     "odometry_noise": "odometry_noise/table2.md",
                     "odometry_noise_mix": "odometry_noise/paired_mix_vs_sc.md",
                     "sc_per_ap": "sc_per_ap/table2.md", "heldout": "heldout/heldout.md",
                     "heldout_realistic": "heldout_realistic/heldout.md",
                     "heldout_presets": "heldout_presets/heldout.md",
                     "real_trial": "real_trial/real_trial.md", "phones": "phones/phones.md"}
            blocks = {}
            for key, rel in names.items():
                if not os.path.isfile(os.path.join(args.out, rel)):
                    continue
                with open(os.path.join(args.out, rel)) as fh:
                    text = fh.read()
                blocks[key] = f"```\n{text.strip()}\n```" if key == "demo" else text
            noisy = os.path.join(args.out, "odometry_noise", "table2.json")
            if os.path.isfile(os.path.join(args.out, "table2.json")) and os.path.isfile(noisy):
                from deeplocnet.experiments.targets import targets_markdown

                blocks["targets"] = targets_markdown(os.path.join(args.out, "table2.json"), noisy)
            with open(args.doc) as fh:
                doc = fh.read()
            with open(args.doc, "w") as fh:
                fh.write(splice(doc, {k: v for k, v in blocks.items() if f"<!-- BEGIN {k} -->" in doc}))
            print(f"refreshed {args.doc}")
            return 0
        if args.what == "replay":
            t = replay_table(args.data, seeds=args.seeds, model=args.model)
            replay_figure(t, os.path.join(args.out, "replay_trial1.png"))
            t.pop("trial")
            t.pop("clf")
            md = replay_markdown(t)
            name = "replay_trial1"
        elif args.what == "paired":
            with open(args.table) as fh:
                cells = json.load(fh)["cells"]
            cells_b = None
            if args.table_b is not None:
                with open(args.table_b) as fh:
                    cells_b = json.load(fh)["cells"]
            names = None
            if args.names is not None:
                parts = [v.strip() for v in args.names.split(",")]
                if len(parts) != 2 or not all(parts):
                    raise ValueError(f"--names == {args.names!r}, must be two labels 'A,B'")
                names = (parts[0], parts[1])
            rows = paired(cells, args.a, args.b, cells_b=cells_b, names=names)
            if not rows:
                raise ValueError(f"no {args.a} / {args.b} pairs in {args.table}")
            t = {"rows": rows} if args.table_b is None else {"rows": rows, "table": args.table,
                                                              "table_b": args.table_b}
            md = paired_markdown(rows)
            name = f"paired_{rows[0]['a']}_vs_{rows[0]['b']}"
        else:
            t = sz_study(args.layout, args.ini, trials=args.trials, model=args.model, seed=args.seed)
            md = sz_markdown(t, args.trials)
            name = "sz_study"
        with open(os.path.join(args.out, f"{name}.json"), "w") as fh:
            json.dump(json_clean(t), fh, indent=1)
        with open(os.path.join(args.out, f"{name}.md"), "w") as fh:
            fh.write(md + "\n")
        print(md)
        return 0

    return guarded(p.prog, run)


if __name__ == "__main__":
    sys.exit(main())
