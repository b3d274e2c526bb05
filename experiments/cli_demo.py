"""``deeplocnet demo``: the Office 2D grid on the shipped model, then a real phone trace; tables and PNGs.

    deeplocnet demo [--trials 50] [--particles 3000] [--jobs 2] [--out deeplocnet-demo.png] [--json]
    deeplocnet demo --no-phone          # the Office grid only

PF and FastSLAM x NC / HC / SC on the paper's Office floor plan (shipped with
the package, so this runs offline), the paper's Table III parameters, and the
paper's Table II numbers beside ours. Without the shipped classifier, NC still
runs and HC/SC fail with one line (exit status 1).

Then one real phone walk of site1/F1 shipped with the package
(``experiments/phone_demo.py``: its trace, floor plan, an AP map and WKNN
fingerprints from the floor's other traces): PDR alone, WKNN and the particle
filter (PDR + floor map + AP map, known start), their waypoint errors, and
``<stem>_phone.png`` beside ``--out`` (the tracks over the floor image).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Any

from deeplocnet.executor import Executor
from deeplocnet.executor import add_arguments as add_executor_arguments
from deeplocnet.experiments.grid import grid_cells, run_grid, summarise
from deeplocnet.experiments.localize import LocalizeConfig
from deeplocnet.experiments.localize_models import resolve_classifier
from deeplocnet.output import dumps, md_table
from deeplocnet.runtime.algorithms import ALGOS
from deeplocnet.sim.office import office_files


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--trials", type=int, default=50, help="trials per cell (default 50, as the paper)")
    parser.add_argument("--particles", type=int, default=3000, help="particles (default 3000, the paper's)")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    add_executor_arguments(parser)
    parser.add_argument("--seed", type=int, default=1, help="seed of the trials (default 1)")
    parser.add_argument("--model", default=None,
                        help="classifier file instead of the shipped one (model.npz / lut.npz)")
    parser.add_argument("--out", default="deeplocnet-demo.png",
                        help="trajectory PNG (default ./deeplocnet-demo.png)")
    parser.add_argument("--json", action="store_true", help="print the results as one JSON object")
    parser.add_argument("--no-phone", action="store_true",
                        help="skip the real phone trace (PDR / WKNN / PF with and without a tap, 1-3 s)")


def _table(summary: dict[str, dict[str, Any]]) -> str:
    rows = []
    for label, s in summary.items():
        r = s["rmse_m"]
        nc = summary.get(label.rsplit("-", 1)[0] + "-NC", {}).get("rmse_m", {}).get("mean")
        gain = f"{nc / r['mean']:.1f}x" if nc and s["mode"] != "nc" else "-"
        rows.append([label.split(" ", 1)[1], f"{r['mean']:.2f}", f"{r['median']:.2f}",
                     f"{s['paper_rmse_m']:.2f}", gain])
    return md_table(["2D Office", "ours: mean RMSE (m)", "median", "paper (m)", "NC / this"], rows)


def _plot(layout: str, ini: str, runs: dict[Any, Any], out: str) -> str:
    """The trajectory PNG, or a note when matplotlib (the ``sim`` extra) is not installed."""
    try:
        from deeplocnet.experiments.plots import trajectory_plot
    except ImportError:
        return "(no PNG: matplotlib is not installed; pip install 'deeplocnet[sim]')"
    from deeplocnet.sim.layout import load_layout

    return trajectory_plot(load_layout(layout, ini), runs, out, dim=2)


def run(args: argparse.Namespace) -> int:
    if args.trials < 1 or args.particles < 1 or args.jobs < 1:
        raise ValueError(f"--trials {args.trials}, --particles {args.particles}, --jobs {args.jobs}: "
                         "each must be >= 1")
    executor = Executor.from_args(args)
    t0 = time.perf_counter()
    layout, ini = office_files()
    modes: tuple[str, ...] = ("nc", "hc", "sc")
    missing: str | None = None
    try:
        _, clf_text = resolve_classifier(args.model, needed=True)
    except ValueError as exc:
        missing = str(exc).splitlines()[0]
        modes, clf_text = ("nc",), "none"
    cfg = LocalizeConfig.from_preset("paper", n_particles=args.particles, dim=2)
    cells = grid_cells((2,), ALGOS, modes)
    runs = run_grid(layout, ini, cfg, cells, trials=args.trials, seed=args.seed, model=args.model,
                    executor=executor)
    summary = summarise(runs)
    png = _plot(layout, ini, runs, args.out)
    office_s = time.perf_counter() - t0
    phone: dict[str, Any] | None = None
    if not args.no_phone:
        from deeplocnet.experiments.phone_demo import run_phone_demo

        stem, _ = os.path.splitext(args.out)
        phone = run_phone_demo(seed=args.seed, plot=f"{stem}_phone.png")
        phone.pop("_tracks")
    wall = time.perf_counter() - t0
    if args.json:
        plot = os.path.abspath(png) if png.endswith(".png") else png
        if phone is not None and str(phone["plot"]).endswith(".png"):
            phone["plot"] = os.path.abspath(phone["plot"])
        print(dumps({"cells": summary, "classifier": clf_text, "trials": args.trials,
                     "particles": args.particles, "seed": args.seed, "plot": plot,
                     "seconds": round(wall, 1), "office_seconds": round(office_s, 1), "missing": missing,
                     "phone": phone},
                    schema="deeplocnet-demo/1", indent=1))
    else:
        print(f"DeepLocNet demo: Office, 2D, paper's Table III parameters, {args.trials} trials per cell, "
              f"{args.particles} particles, seed {args.seed}")
        print(f"classifier: {clf_text}\n")
        print(_table(summary))
        print(f"\npaper: Table II of Dhanjal et al. (IROS 2019), 50 trials. Trajectories of trial 0: {png}")
        print(f"{len(cells)} cells x {args.trials} trials in {office_s:.1f} s on {executor.describe()}. "
              "Full grid (2D/3D, 50 trials): deeplocnet experiments; see docs/RESULTS.md.")
        if phone is not None:
            from deeplocnet.experiments.phone_demo import phone_table

            p = phone
            print(f"\nReal phone: trace {p['trace']} of {p['floor']} ({p['phone']}, {p['duration_s']:.0f} s, "
                  f"{p['waypoints']} waypoints, {p['scans']} WiFi scans), AP map and fingerprints from the "
                  f"floor's other traces, known start, {p['particles']} particles (without a tap: "
                  f"{p['particles_no_tap']} over the floor)\n")
            print(phone_table(p))
            print(f"\nerror at every waypoint after the first; tracks: {p['plot']} ({p['seconds']:.1f} s). "
                  "All traces, 5 folds: deeplocnet evaluate-traces; see docs/RESULTS.md.")
            print(f"demo total: {wall:.1f} s")
    if missing:
        print(f"deeplocnet demo: error: hc/sc not run: {missing}", file=sys.stderr)
        return 1
    return 0
