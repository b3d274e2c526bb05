"""``deeplocnet simulate``: a labelled (de, dr, LOS) dataset from PyLayers floor plans.

    deeplocnet simulate --layout TA-Office.lay --ini TA-Office.ini --samples 100000 --seed 0 --out data.npz
    deeplocnet simulate --layouts ../shared/data/layouts --samples 10000000 --dim 3 --out big.npz --json

Progress goes to stderr; ``--json`` prints the report (samples/s, LOS share
and exact-vs-Bresenham agreement per layout, skipped layouts) on stdout.
"""

from __future__ import annotations

import argparse
import os
import sys

from deeplocnet.cli_support import deprecated_alias
from deeplocnet.executor import Executor
from deeplocnet.executor import add_arguments as add_executor_arguments
from deeplocnet.output import dumps
from deeplocnet.sim.dataset import save_pairs
from deeplocnet.sim.layout import Layout, LayoutError, load_layout, shared_layouts
from deeplocnet.sim.propagation import PropagationParams
from deeplocnet.sim.simulate import LABELS, SAMPLERS, simulate_dataset


def add_arguments(parser: argparse.ArgumentParser) -> None:
    src = parser.add_mutually_exclusive_group(required=True)
    src.add_argument("--layout", help="a PyLayers .lay file")
    src.add_argument("--layouts", metavar="DIR", help="use every .lay/.ini pair in DIR")
    parser.add_argument("--ini", help="the AP file for --layout (default: NAME.ini beside it)")
    parser.add_argument("--samples", type=int, required=True, help="labelled pairs to write")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--dim", type=int, choices=(2, 3), default=2,
                        help="2: receivers at 1.2 m; 3: anywhere between floor and ceiling")
    parser.add_argument("--out", required=True, help="output .npz")
    parser.add_argument("--sampler", choices=SAMPLERS, default="uniform",
                        help="receivers uniform over the plan, or the paper's random walks")
    parser.add_argument("--labels", choices=LABELS, default="exact",
                        help="exact 3D wall test, or the paper's Bresenham grid test")
    parser.add_argument("--max-range", type=float, default=None, metavar="M",
                        help="keep only pairs closer than M metres (default: every heard AP)")
    parser.add_argument("--jobs", type=int, default=None, help="processes (default: 2)")
    deprecated_alias(parser, "--workers", "--jobs")
    add_executor_arguments(parser)
    parser.add_argument("--doors-open", action="store_true",
                        help="doors (transition segments) are openings for radio too")
    d = PropagationParams()
    parser.add_argument("--sigma", type=float, default=d.shadowing_sigma_db,
                        help=f"shadowing sd of LOS links, dB (default {d.shadowing_sigma_db})")
    parser.add_argument("--sigma-nlos", type=float, default=d.shadowing_sigma_nlos_db,
                        help=f"shadowing sd of NLOS links, dB (default {d.shadowing_sigma_nlos_db})")
    parser.add_argument("--exponent", type=float, default=d.path_loss_exponent,
                        help="path-loss exponent")
    parser.add_argument("--sensitivity", type=float, default=d.sensitivity_dbm,
                        help="receiver floor, dBm")
    parser.add_argument("--rician-k", type=float, default=d.rician_k_db, help="LOS K factor, dB")
    parser.add_argument("--wall-scale", type=float, default=d.wall_loss_scale,
                        help="multiply every wall loss")
    parser.add_argument("--slab-loss", action="append", default=[], metavar="SLAB=DB",
                        help="override one slab's per-wall loss, e.g. PARTITION=5 (repeatable)")
    parser.add_argument("--tx-power", type=float, default=None,
                        help="override every AP's tx power, dBm")
    parser.add_argument("--no-fading", action="store_true", help="no small-scale fading")
    parser.add_argument("--agreement-pairs", type=int, default=20_000, metavar="N",
                        help="pairs per layout for the exact-vs-Bresenham agreement (0: skip)")
    parser.add_argument("--json", action="store_true", help="print the report as JSON on stdout")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    deprecated_alias(parser, "--no-progress", "--quiet")


def _slab_losses(items: list[str]) -> dict[str, float]:
    out = {}
    for it in items:
        name, sep, val = it.partition("=")
        try:
            loss = float(val)
        except ValueError:
            loss = float("nan")
        if not sep or not name or not (loss >= 0):
            raise ValueError(f"--slab-loss {it!r}: expected SLAB=DB with DB >= 0")
        out[name] = loss
    return out


def _layouts(args: argparse.Namespace) -> tuple[list[Layout], dict[str, str]]:
    over = _slab_losses(args.slab_loss)
    if args.layout:
        lay = load_layout(args.layout, args.ini, doors_open=args.doors_open)
        unknown = sorted(set(over) - set(lay.slab.tolist()))
        if unknown:
            raise ValueError(f"--slab-loss names slab(s) {', '.join(unknown)}, not in {args.layout}")
        lay.slab_loss_override_db.update(over)
        return [lay], {}
    if args.ini:
        raise ValueError("--ini goes with --layout, not --layouts")
    out, bad = [], {}
    for lay, ini in shared_layouts(args.layouts):
        try:
            one = load_layout(lay, ini, doors_open=args.doors_open)
        except LayoutError as e:        # one broken file does not stop a folder run
            bad[lay.stem] = str(e)
            continue
        one.slab_loss_override_db.update({k: v for k, v in over.items() if k in one.slabs})
        out.append(one)
    if not out:
        raise ValueError(f"{args.layouts}: no readable layout (.lay with an .ini naming it)")
    return out, bad


def run(args: argparse.Namespace) -> int:
    if args.samples <= 0:
        raise ValueError(f"--samples == {args.samples}, must be > 0")
    out_dir = os.path.dirname(os.path.abspath(args.out))
    if not os.path.isdir(out_dir):
        raise OSError(f"{args.out}: folder {out_dir} does not exist")
    params = PropagationParams(
        shadowing_sigma_db=args.sigma, shadowing_sigma_nlos_db=args.sigma_nlos,
        path_loss_exponent=args.exponent, sensitivity_dbm=args.sensitivity,
        rician_k_db=args.rician_k, wall_loss_scale=args.wall_scale, tx_power_dbm=args.tx_power,
        fading=not args.no_fading,
    )
    jobs = args.jobs if args.jobs is not None else min(2, os.cpu_count() or 1)
    executor = Executor.from_args(args, jobs=jobs)
    layouts, unreadable = _layouts(args)
    pairs, report = simulate_dataset(
        layouts, args.samples, seed=args.seed, params=params, dim=args.dim, sampler=args.sampler,
        labels=args.labels, max_range_m=args.max_range, workers=args.jobs, executor=executor,
        progress=not args.quiet, agreement_pairs=args.agreement_pairs,
    )
    skipped = dict(report["skipped"])  # type: ignore[call-overload]
    skipped.update(unreadable)
    report["skipped"] = skipped
    save_pairs(args.out, pairs)
    report["out"] = args.out
    for name, why in skipped.items():
        print(f"skipped {name}: {why}", file=sys.stderr)
    if args.json:
        print(dumps(report, schema="deeplocnet-simulate/1", sort_keys=True))
    else:
        print(f"wrote {report['samples']} pairs to {args.out} in {report['seconds']:.1f} s "
              f"({report['samples_per_second']:.0f} pairs/s), LOS share {report['los_share']:.3f}",
              file=sys.stderr)
        for name, st in report["layouts"].items():  # type: ignore[attr-defined]
            print(f"  {name:12s} LOS {st['los_share']:.3f}  heard {st['heard_share']:.3f}  "
                  f"exact~Bresenham {st.get('agreement_exact_bresenham', float('nan')):.3f}",
                  file=sys.stderr)
    return 0
