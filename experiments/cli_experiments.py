"""``deeplocnet experiments``: the paper's Table II grid with plots, written to ``--out``.

    deeplocnet experiments --layout TA-Office.lay --ini TA-Office.ini [--trials 50] \\
        [--out DIR] [--modes nc,hc,sc,mix] [--dim 2,3] [--jobs 2] [--json]

``--out`` defaults to a new ``experiments-YYYYmmdd-HHMMSS`` folder in the
working directory (never docs/results: the committed tables are rebuilt by
docs/results/make_results.sh, which names its folders).

Writes ``table2.md`` (ours beside the paper), ``table2.json`` (every
per-trial RMSE and the config), ``box_{2d,3d}.png`` (RMSE over trials, the
paper's Fig. 8), ``errors_{2d,3d}.png`` (error per waypoint of trial 0,
Fig. 9), ``traj_2d.png``, ``traj_3d_top.png`` and ``traj_3d.png``.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from typing import Any

from deeplocnet.cli_support import deprecated_alias
from deeplocnet.executor import Executor
from deeplocnet.executor import add_arguments as add_executor_arguments
from deeplocnet.experiments.cli_localize import add_common, build_config
from deeplocnet.experiments.grid import (
    grid_cells,
    json_clean,
    markdown_table,
    paper_comparable,
    run_grid,
    summarise,
)
from deeplocnet.experiments.localize import ALGOS, MODES, make_world
from deeplocnet.experiments.localize_models import resolve_classifier
from deeplocnet.output import dumps
from deeplocnet.sim.layout import load_layout


def _csv(text: str, allowed: tuple[Any, ...], name: str, cast: Any = str) -> tuple[Any, ...]:
    try:
        items = tuple(cast(t.strip()) for t in text.split(",") if t.strip())
    except ValueError:
        raise ValueError(f"{name} == {text!r}, must be a comma list of {allowed}") from None
    bad = [i for i in items if i not in allowed]
    if bad or not items:
        raise ValueError(f"{name} == {text!r}: {bad or 'empty'} not in {allowed}")
    return items


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--layout", required=True, help="PyLayers .lay floor plan")
    parser.add_argument("--ini", required=True, help="PyLayers .ini with the access points")
    parser.add_argument("--trials", type=int, default=50, help="trials per cell (default 50)")
    parser.add_argument("--out", default=None,
                        help="output folder (default: a new experiments-YYYYmmdd-HHMMSS folder in the "
                             "working directory; the committed tables are in docs/results)")
    parser.add_argument("--dim", default="2,3", help="comma list of 2, 3 (default both)")
    deprecated_alias(parser, "--dims", "--dim")
    parser.add_argument("--algos", default=",".join(ALGOS),
                        help=f"comma list of {', '.join(ALGOS)} (default all)")
    parser.add_argument("--modes", default=",".join(MODES),
                        help=f"comma list of {', '.join(MODES)} (default all)")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    add_executor_arguments(parser)
    add_common(parser)
    parser.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNGs")


def new_out_dir(prefix: str = "experiments") -> str:
    """A folder name in the working directory that does not exist yet: PREFIX-YYYYmmdd-HHMMSS[-k]."""
    base = f"{prefix}-{time.strftime('%Y%m%d-%H%M%S')}"
    name, k = base, 1
    while os.path.exists(name):
        k += 1
        name = f"{base}-{k}"
    return name


def write_plots(layout: str, ini: str, runs: dict[Any, Any], summary: dict[str, Any], out: str,
                dims: tuple[int, ...], with_paper: bool = True, label: str = "") -> list[str]:
    from deeplocnet.experiments import plots as P

    lay = load_layout(layout, ini)
    files = []
    for d in dims:
        n = len(next(iter(summary.values()))["rmse_m"]["per_trial"])
        files.append(P.box_plot(summary, os.path.join(out, f"box_{d}d.png"), dim=d, with_paper=with_paper,
                                title=f"{d}D {lay.name}{label}: localisation RMSE over {n} trials"))
        files.append(P.error_plot(runs, os.path.join(out, f"errors_{d}d.png"), dim=d, layout_name=lay.name))
    if 2 in dims:
        files.append(P.trajectory_plot(lay, runs, os.path.join(out, "traj_2d.png"), dim=2))
    if 3 in dims:
        files.append(P.trajectory_plot(lay, runs, os.path.join(out, "traj_3d_top.png"), dim=3))
        algo = "fastslam" if any(k[1] == "fastslam" for k in runs) else "pf"
        files.append(P.trajectory_plot_3d(lay, runs, os.path.join(out, "traj_3d.png"), algo=algo))
    return files


def run(args: argparse.Namespace) -> int:
    dims = _csv(args.dim, (2, 3), "--dim", int)
    algos = _csv(args.algos, ALGOS, "--algos")
    modes = _csv(args.modes, MODES, "--modes")
    if args.trials < 1:
        raise ValueError(f"--trials == {args.trials}, must be >= 1")
    cfg = build_config(args)
    executor = Executor.from_args(args)
    cells = grid_cells(dims, algos, modes)
    _, clf_text = resolve_classifier(args.model, needed=any(m != "nc" for m in modes))
    world = make_world(args.layout, args.ini, cfg)
    t0 = time.perf_counter()
    runs = run_grid(args.layout, args.ini, cfg, cells, trials=args.trials, seed=args.seed,
                    model=args.model, executor=executor)
    wall = time.perf_counter() - t0
    with_paper = paper_comparable(world.layout.name, cfg)
    summary = summarise(runs, paper=with_paper)
    table = markdown_table(summary, n_trials=args.trials, with_paper=with_paper)
    args.out = args.out or new_out_dir()
    os.makedirs(args.out, exist_ok=True)
    config = {**cfg.to_json(), "layout": args.layout, "ini": args.ini, "trials": args.trials,
              "seed": args.seed, "classifier": clf_text, "jobs": args.jobs,
              "crlb_sigma_db": world.effective_sigma_db, "seconds": round(wall, 1)}
    with open(os.path.join(args.out, "table2.md"), "w") as fh:
        extra = ", odometry noise on the step fed" if cfg.odometry_noise and cfg.preset == "paper" else ""
        if cfg.nlos_model != "fixed" and "mix" in modes:
            extra += f", mix's NLOS range density {cfg.nlos_model}"
        lo, hi = cfg.measurement_std_range_m
        lik = (f"likelihood std U[{lo:g}, {hi:g}] m" if cfg.likelihood == "range" else
               f"dB likelihood (LOS std {cfg.db_std:g} dB, "
               f"NLOS {-cfg.nlos_loss_db if cfg.nlos_loss_db else 0:g} / {cfg.nlos_db_std:g} dB)")
        if cfg.likelihood == "db" and cfg.wall_loss_learn:
            lik += (f", multi-wall term learned per particle (prior U[{cfg.wall_loss_min_db:g}, "
                    f"{cfg.wall_loss_max_db:g}] dB per wall)")
        elif cfg.likelihood == "db" and cfg.wall_loss_db > 0:
            lik += f", multi-wall term ({cfg.wall_loss_db:g} dB per wall)"
        if cfg.likelihood == "db" and "hc" in modes:
            lik += (", hc's NLOS calls on the NLOS branch (hc_nlos branch)" if cfg.hc_nlos == "branch"
                    else ", hc's NLOS calls dropped (hc_nlos drop)")
        if cfg.floor_map:
            lik += f", the layout's walls ({cfg.map_resolution_m:g} m cells, penalty {cfg.wall_penalty:g})"
        if cfg.pose:
            lik += ", pose state"
        if cfg.unheard_penalty > 0:
            lik += f", sensing-range evidence ({cfg.unheard_penalty:g} / {cfg.heard_penalty:g})"
        fh.write(table + f"\n\nClassifier: {clf_text}. Preset: {cfg.preset}{extra}, {lik}, "
                 f"{cfg.n_particles} particles, seed {args.seed}, "
                 f"{wall:.0f} s on {executor.describe()}.\n")
    with open(os.path.join(args.out, "table2.json"), "w") as fh:
        json.dump(json_clean({"config": config, "cells": summary}), fh, indent=1)
    label = "" if cfg.preset == "paper" and not cfg.odometry_noise else (
        f", {cfg.preset} preset" if cfg.preset != "paper" else ", noisy odometry")
    files = [] if args.no_plots else write_plots(args.layout, args.ini, runs, summary, args.out, dims,
                                                 with_paper=with_paper, label=label)
    if args.json:
        print(dumps({"config": config, "cells": summary, "files": files}, schema="deeplocnet-experiments/1",
                    indent=1))
    else:
        print(table)
        print(f"\nclassifier: {clf_text}; {len(cells)} cells x {args.trials} trials in {wall:.1f} s; "
              f"wrote {args.out}/table2.md, table2.json" + (f" and {len(files)} PNGs" if files else ""))
    return 0
