"""Localisation in buildings the classifier never saw: each fold's model in its held-out layouts.

    python -m deeplocnet.experiments.heldout --fold-dir none=DIR_A --fold-dir distance=DIR_B \\
        --layouts ../shared/data/layouts --folds 4 --trials 30 --out docs/results/heldout

Each ``DIR`` holds the fold checkpoints ``python -m deeplocnet.train.crossval
--split layouts --folds F --save-dir DIR`` writes (``ARCH_fold{k}.pt``); the
layouts are dealt into folds as crossval deals them, so fold k's model never
saw fold k's layouts. Each model is tabulated once into a LUT (cached in
``--out``; a fixed grid, ``--lut-grid``, so the bound of the export is not
enforced here: the error is printed), then runs the same seeded trials
(``deeplocnet experiments`` cells, paper preset with odometry noise by
default, or ``--preset realistic``) in each of its held-out layouts. The table compares the first
recipe against the others, paired on the same walks; with several presets
(``--preset realistic-nomap,realistic``) every (recipe, preset) is a column and the first
is the reference.
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import sys
from typing import Any

import numpy as np

from deeplocnet.cli_support import guarded
from deeplocnet.executor import Executor
from deeplocnet.executor import add_arguments as add_executor_arguments
from deeplocnet.experiments.extra import paired_difference
from deeplocnet.experiments.grid import grid_cells, json_clean, run_grid, summarise
from deeplocnet.experiments.localize import PRESETS, LocalizeConfig
from deeplocnet.output import md_table
from deeplocnet.runtime.algorithms import ALGOS
from deeplocnet.sim.layout import shared_layouts


def fold_lut(fold_dir: str, k: int, out: str, recipe: str, grid: int) -> str:
    """The LUT of fold ``k``'s checkpoint in ``fold_dir`` (written once under ``out``)."""
    from deeplocnet.export.lut import write_lut

    found = sorted(glob.glob(os.path.join(fold_dir, f"*_fold{k}.pt")))
    if len(found) != 1:
        raise OSError(f"{fold_dir}: expected one *_fold{k}.pt, found {len(found)}")
    path = os.path.join(out, f"lut_{recipe}_fold{k}.npz")
    if not os.path.isfile(path):
        meta = write_lut(found[0], path, grid=grid, strict=False)
        print(f"{path}: {grid} x {grid}, max error {meta['max_error']:.2e}", file=sys.stderr)
    return path


def heldout_table(
    recipes: dict[str, str], layouts_dir: str, *, out: str, folds: int = 4, only: list[str] | None = None,
    algos: tuple[str, ...] = ALGOS, modes: tuple[str, ...] = ("hc", "sc"), trials: int = 30, seed: int = 1,
    jobs: int = 2, lut_grid: int = 1025, preset: str = "paper", odometry_noise: bool = True,
    executor: Executor | None = None,
) -> dict[str, Any]:
    """Per held-out layout and recipe (name -> fold folder), the summaries of the grid cells.

    ``odometry_noise`` applies to the paper preset only (the realistic one has its own).
    """
    from deeplocnet.train.crossval import layout_folds

    files = {lay.stem: (str(lay), str(ini)) for lay, ini in shared_layouts(layouts_dir)}
    names = sorted(files)
    wanted = set(only) if only else set(names)
    noise = {"odometry_noise": True} if preset == "paper" and odometry_noise else {}
    base = LocalizeConfig.from_preset(preset, **noise)
    cells = grid_cells(dims=(2,), algos=algos, modes=modes)
    os.makedirs(out, exist_ok=True)
    table: dict[str, Any] = {}
    for k, held_out in enumerate(layout_folds(names, folds)):
        for name in [n for n in held_out if n in wanted]:
            lay, ini = files[name]
            table[name] = {}
            for recipe, fold_dir in recipes.items():
                lut = fold_lut(fold_dir, k, out, recipe, lut_grid)
                runs = run_grid(lay, ini, base, cells, trials=trials, seed=seed, model=lut,
                                jobs=jobs, keep_trials=(), progress=False, executor=executor)
                table[name][recipe] = summarise(runs, paper=False)
                means = ", ".join(f"{c} {s['rmse_m']['mean']:.2f}" for c, s in table[name][recipe].items())
                print(f"{name} ({recipe}, fold {k}): {means}", file=sys.stderr)
    return table


def markdown(table: dict[str, Any], recipes: list[str], seed: int = 0) -> str:
    a, others = recipes[0], recipes[1:]
    rng = np.random.default_rng(seed)
    header = ["layout", "cell", f"{a} mean"]
    for r in others:
        header += [f"{r} mean", f"{r} - {a} (95 % CI)"]
    rows = []
    for name, by_recipe in table.items():
        for cell, s in by_recipe[a].items():
            row = [name, cell, f"{s['rmse_m']['mean']:.2f}"]
            for r in others:
                other = by_recipe[r][cell]["rmse_m"]["per_trial"]
                d = paired_difference(other, s["rmse_m"]["per_trial"], rng)
                lo, hi = d["ci95"]
                row += [f"{d['mean_a']:.2f}", f"{d['mean_diff']:+.2f} ({lo:+.2f}, {hi:+.2f})"]
            rows.append(row)
    return md_table(header, rows, align="llr" + "rl" * len(others))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m deeplocnet.experiments.heldout", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--fold-dir", action="append", required=True, metavar="RECIPE=DIR",
                   help="fold checkpoints of one recipe (repeat; the first is the reference)")
    p.add_argument("--layouts", required=True, help="the folder of .lay/.ini pairs crossval used")
    p.add_argument("--folds", type=int, default=4)
    p.add_argument("--only", default=None, help="comma list of layouts to run (default all)")
    p.add_argument("--algos", default=",".join(ALGOS))
    p.add_argument("--modes", default="hc,sc")
    p.add_argument("--trials", type=int, default=30)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--jobs", type=int, default=2)
    add_executor_arguments(p)
    p.add_argument("--lut-grid", type=int, default=1025)
    p.add_argument("--preset", default="paper",
                   help=f"one of {', '.join(PRESETS)}, or a comma list of them: each runs on the same "
                        "walks and the table compares them (the first is the reference), e.g. "
                        "realistic-nomap,realistic")
    p.add_argument("--no-odometry-noise", action="store_true",
                   help="paper preset: feed the true step (the authors' code)")
    p.add_argument("--out", default="docs/results/heldout")
    args = p.parse_args(argv)
    if any("=" not in s for s in args.fold_dir):
        p.error("--fold-dir must be RECIPE=DIR")
    presets = [q.strip() for q in args.preset.split(",") if q.strip()]
    if not presets or any(q not in PRESETS for q in presets) or len(set(presets)) < len(presets):
        p.error(f"--preset == {args.preset!r}, must be one or more of {', '.join(PRESETS)} (no repeats)")

    def run() -> int:
        recipes = [s.split("=", 1)[0] for s in args.fold_dir]
        table: dict[str, Any] = {}
        for preset in presets:   # the same walks under each preset; columns "RECIPE PRESET" if several
            part = heldout_table(
                dict(spec.split("=", 1) for spec in args.fold_dir), args.layouts, out=args.out,
                folds=args.folds, only=args.only.split(",") if args.only else None,
                algos=tuple(args.algos.split(",")), modes=tuple(args.modes.split(",")), trials=args.trials,
                seed=args.seed, jobs=args.jobs, lut_grid=args.lut_grid, preset=preset,
                odometry_noise=not args.no_odometry_noise, executor=Executor.from_args(args))
            for name, by_recipe in part.items():
                for recipe, summary in by_recipe.items():
                    key = recipe if len(presets) == 1 else f"{recipe} {preset}"
                    table.setdefault(name, {})[key] = summary
        columns = [r if len(presets) == 1 else f"{r} {q}" for q in presets for r in recipes]
        md = markdown(table, columns)
        with open(os.path.join(args.out, "heldout.json"), "w") as fh:
            json.dump(json_clean({"args": vars(args), "table": table}), fh, indent=1)
        with open(os.path.join(args.out, "heldout.md"), "w") as fh:
            fh.write(md + "\n")
        print(md)
        return 0

    return guarded("python -m deeplocnet.experiments.heldout", run)


if __name__ == "__main__":
    sys.exit(main())
