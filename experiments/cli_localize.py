"""``deeplocnet localize``: simulated localisation trials for one (algo, mode, dim).

    deeplocnet localize --layout TA-Office.lay --ini TA-Office.ini --algo pf --mode sc \\
        --dim 2 --trials 10 --seed 1 \\
        [--preset paper|realistic|realistic-hcdrop|realistic-noterm|realistic-nomap|...] \\
        [--particles N] [--json] [--plot out.png]

``--json`` prints one object: ``rmse_m`` {mean, median, std, per_trial},
``crlb_m`` (mean over waypoints and trials), ``rmse_over_crlb``, ``config``
(every parameter used) and, for FastSLAM, ``ap_error_m`` {prior, final}.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from deeplocnet.executor import Executor
from deeplocnet.executor import add_arguments as add_executor_arguments
from deeplocnet.experiments.grid import Cell, paper_comparable, run_grid, summarise
from deeplocnet.experiments.localize import ALGOS, MODES, PRESETS, LocalizeConfig, make_world
from deeplocnet.experiments.localize_models import resolve_classifier
from deeplocnet.output import dumps
from deeplocnet.runtime.measurement import NLOS_DRAWS, NLOS_MODELS


def add_common(parser: argparse.ArgumentParser) -> None:
    """Options shared by ``localize``, ``experiments`` and ``demo``."""
    parser.add_argument("--preset", choices=PRESETS, default="paper",
                        help="paper: Table III, known start (default); realistic: unknown start, "
                             "drifting odometry, a scan every 5 steps, and a filter with the layout's "
                             "walls, the pose state and the dB likelihood with a wall loss each particle "
                             "learns, hc weighing its NLOS calls by the NLOS branch (PF and FastSLAM); "
                             "realistic-hcdrop: the same with hc dropping them (hc_nlos drop, the set "
                             "before); realistic-noterm: without the wall term (and hc dropping); "
                             "realistic-nomap: "
                             "the first realistic filter (no map, no pose, range likelihood); "
                             "realistic-walls: a fixed 3 dB per wall instead (measured, not adopted); "
                             "realistic-walls-learned: the name realistic's wall term was measured under "
                             "(the same filter). docs/RESULTS.md")
    parser.add_argument("--particles", type=int, default=None, help="particles (default 3000)")
    parser.add_argument("--model", default=None,
                        help="classifier: model.npz / lut.npz path, 'default' (the shipped model, "
                             "the default) or 'ratio-rule' (an analytic stand-in)")
    parser.add_argument("--scan-every", type=int, default=None,
                        help="a scan at every k-th waypoint (paper 1, the realistic presets 5)")
    parser.add_argument("--seed", type=int, default=1, help="seed of the trials (default 1)")
    parser.add_argument("--odometry-noise", action="store_true",
                        help="paper preset: also add the motion noise to the step fed "
                             "(the authors feed the true one)")
    parser.add_argument("--nlos-draw", choices=NLOS_DRAWS, default=None,
                        help="sc's dn: per particle-AP pair (default, Algorithm 1) or once per "
                             "AP and scan, shared by the particles")
    parser.add_argument("--nlos-model", choices=NLOS_MODELS, default=None,
                        help="mix's NLOS range density: fixed log(dr/de) ~ N(0.7, 0.6^2) (default) or "
                             "the classifier file's learned mu(de), sigma(de) (meta nlos_range)")
    parser.add_argument("--measurement-std", default=None, metavar="S|LO,HI",
                        help="per-AP likelihood std in m: one value (as in replay), or a range drawn "
                             "uniformly per AP (paper 2.5,25; realistic 5)")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--layout", required=True, help="PyLayers .lay floor plan")
    parser.add_argument("--ini", required=True, help="PyLayers .ini with the access points")
    parser.add_argument("--algo", choices=ALGOS, default="pf")
    parser.add_argument("--mode", choices=MODES, default="sc")
    parser.add_argument("--dim", type=int, choices=(2, 3), default=2)
    parser.add_argument("--trials", type=int, default=10)
    parser.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    add_executor_arguments(parser)
    add_common(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument("--plot", default=None, help="PNG of trial 0's trajectory on the plan")


def build_config(args: argparse.Namespace, **fixed: Any) -> LocalizeConfig:
    over: dict[str, Any] = dict(fixed)
    if args.particles is not None:
        over["n_particles"] = args.particles
    if args.scan_every is not None:
        over["scan_every"] = args.scan_every
    if getattr(args, "odometry_noise", False):
        over["odometry_noise"] = True
    if getattr(args, "nlos_draw", None) is not None:
        over["nlos_draw"] = args.nlos_draw
    if getattr(args, "nlos_model", None) is not None:
        over["nlos_model"] = args.nlos_model
    if getattr(args, "measurement_std", None) is not None:
        try:
            parts = [float(v) for v in args.measurement_std.split(",")]
            lo, hi = parts * 2 if len(parts) == 1 else parts
        except ValueError:
            raise ValueError(f"--measurement-std == {args.measurement_std!r}, must be 'S' or 'LO,HI' "
                             "in metres") from None
        over["measurement_std_range_m"] = (lo, hi)
    return LocalizeConfig.from_preset(args.preset, **over)


def run(args: argparse.Namespace) -> int:
    if args.trials < 1:
        raise ValueError(f"--trials == {args.trials}, must be >= 1")
    cfg = build_config(args, algo=args.algo, mode=args.mode, dim=args.dim)
    _, clf_text = resolve_classifier(args.model, needed=args.mode != "nc")
    world = make_world(args.layout, args.ini, cfg)
    cell = Cell(args.dim, args.algo, args.mode)
    runs = run_grid(args.layout, args.ini, cfg, [cell], trials=args.trials, seed=args.seed,
                    model=args.model, executor=Executor.from_args(args),
                    progress=not args.json or sys.stderr.isatty())
    s = summarise(runs, paper=paper_comparable(world.layout.name, cfg))[cell.label]
    out: dict[str, Any] = {
        "rmse_m": s["rmse_m"], "crlb_m": s["crlb_m"], "rmse_over_crlb": s["rmse_over_crlb"],
        "pcrlb_m": s["pcrlb_m"], "rmse_over_pcrlb": s["rmse_over_pcrlb"],
        "paper_rmse_m": s["paper_rmse_m"], "n_heard_mean": s["n_heard_mean"],
        "config": {**cfg.to_json(), "layout": args.layout, "ini": args.ini, "trials": args.trials,
                   "seed": args.seed, "classifier": clf_text, "crlb_sigma_db": world.effective_sigma_db,
                   "ranging": repr(world.ranging),
                   "propagation": {k: v for k, v in vars(world.propagator.params).items()},
                   "measurement_std_use":
                   "std of the filter's range likelihood, per AP; no noise added to the ranges"},
    }
    if "ap_error_m" in s:
        out["ap_error_m"] = s["ap_error_m"]
    if args.plot:
        from deeplocnet.experiments.plots import trajectory_plot
        out["plot"] = trajectory_plot(world.layout, runs, args.plot, dim=args.dim)
    if args.json:
        print(dumps(out, schema="deeplocnet-localize/1", indent=2))
    else:
        r = s["rmse_m"]
        paper = f", paper {s['paper_rmse_m']:.2f} m" if s["paper_rmse_m"] else ""
        print(f"{cell.label}, {args.trials} trials ({cfg.preset} preset, {cfg.n_particles} particles): "
              f"RMSE mean {r['mean']:.2f} m, median {r['median']:.2f}, std {r['std']:.2f}{paper}")
        post = (f"posterior CRLB {s['pcrlb_m']:.2f} m, RMSE/PCRLB {s['rmse_over_pcrlb']:.1f}"
                if s["pcrlb_m"] > 0 else "posterior CRLB 0 (exact odometry from a known start)")
        print(f"CRLB (mean over waypoints) {s['crlb_m']:.2f} m, RMSE/CRLB {s['rmse_over_crlb']:.2f}; {post}")
        print(f"classifier: {clf_text}")
        if "ap_error_m" in s:
            ap = s["ap_error_m"]
            print(f"AP error: prior {ap['prior']:.2f} m -> final {ap['final']:.2f} m")
    return 0
