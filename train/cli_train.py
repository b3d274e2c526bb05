"""``deeplocnet train``: fit network A, B, C, D or tiny on labelled pairs.

    deeplocnet train --data data.npz --arch D --seed 0 --out model.pt
    deeplocnet train --data trainS.csv --format deeplocnet-csv --deduplicate \
        --arch D --seed 0 --out authors.pt --json

Writes a checkpoint (docs/FORMATS.md) holding the architecture, weights,
input transform, temperature, a description and SHA-256 of the training data
and the validation metrics, plus the NLOS range model fitted on the same pairs
(``train/nlos_range.py``: mix's learned q; ``--no-nlos-range`` skips it).
``--npz-out``/``--lut-out`` also export
model.npz/lut.npz: the command is registered through ``export/cli_train.py``,
which passes the exporter in (train/ may not import export/). Progress goes to stderr;
``--json`` prints one JSON object (the validation metrics and the run) on stdout.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from typing import Any

from deeplocnet.output import dumps
from deeplocnet.sim.dataset import FORMATS, load_pairs
from deeplocnet.train.models import ARCHITECTURES
from deeplocnet.train.trainer import CALIBRATE, CLASS_WEIGHTS


def add_data_arguments(parser: argparse.ArgumentParser) -> None:
    """--data/--format and the selection filters, shared with evaluate-classifier."""
    parser.add_argument("--data", required=True, help="data.npz (simulate) or the authors' CSV")
    parser.add_argument("--format", default="auto", choices=FORMATS,
                        help="file format (default: by extension)")
    parser.add_argument("--layouts", default=None, help="keep only these layouts (comma list)")
    parser.add_argument("--exclude-layouts", default=None, help="drop these layouts (comma list)")
    parser.add_argument("--deduplicate", action="store_true", help="drop exact duplicate rows")
    parser.add_argument("--max-pairs", type=int, default=None,
                        help="random subsample of this many pairs (seeded)")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_data_arguments(parser)
    parser.add_argument("--max-distance", type=float, default=None,
                        help="train only on pairs with de <= this (data units; default: all)")
    parser.add_argument("--arch", required=True, choices=list(ARCHITECTURES))
    parser.add_argument("--epochs", type=int, default=10, help="maximum epochs (default 10)")
    parser.add_argument("--seed", type=int, required=True)
    parser.add_argument("--out", required=True, help="checkpoint to write (model.pt)")
    parser.add_argument("--batch-size", type=int, default=2048)
    parser.add_argument("--lr", type=float, default=1e-3, help="Adam learning rate")
    parser.add_argument("--val-fraction", type=float, default=0.1)
    parser.add_argument("--val-layouts", default=None,
                        help="validate (early stopping, calibration) on these whole layouts "
                             "instead of a random share (comma list)")
    parser.add_argument("--patience", type=int, default=3, help="early-stopping patience (epochs)")
    parser.add_argument("--class-weight", default="distance", choices=list(CLASS_WEIGHTS),
                        help="distance (default, the shipped recipe): classes balanced halfway "
                             "within each distance bin; balanced: equal class weight; none")
    parser.add_argument("--calibrate", default="auto", choices=CALIBRATE,
                        help="temperature scaling on the validation split (auto: if ECE > 0.05)")
    add_nlos_range_arguments(parser)
    parser.add_argument("--npz-out", default=None, help="also write model.npz here")
    parser.add_argument("--lut-out", default=None, help="also write lut.npz here")
    parser.add_argument("--quiet", action="store_true", help="no progress output")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


Exporter = Callable[..., dict[str, Any]]


def run(args: argparse.Namespace, exporter: Exporter | None = None) -> int:
    """Train, save the checkpoint; ``exporter(ckpt, npz_out=, lut_out=)`` writes the extra files."""
    if exporter is None and (args.npz_out or args.lut_out):
        raise ValueError("--npz-out/--lut-out need the export step: run it as 'deeplocnet train'")
    from deeplocnet.train.checkpoint import save_checkpoint
    from deeplocnet.train.data import describe, select_pairs
    from deeplocnet.train.nlos_range import fit_nlos_range_into
    from deeplocnet.train.trainer import train_classifier

    pairs = select_pairs(
        load_pairs(args.data, args.format), layouts=args.layouts,
        exclude_layouts=args.exclude_layouts, max_distance=args.max_distance,
        deduplicate_rows=args.deduplicate, max_pairs=args.max_pairs, seed=args.seed)
    desc = describe(pairs)
    if not args.quiet:
        print(f"training {args.arch} on {desc}", file=sys.stderr)
    t0 = time.perf_counter()
    ckpt = train_classifier(
        pairs, arch=args.arch, seed=args.seed, epochs=args.epochs, batch_size=args.batch_size,
        learning_rate=args.lr, val_fraction=args.val_fraction, patience=args.patience,
        class_weight=args.class_weight, calibrate=args.calibrate, data_description=desc,
        val_layouts=None if args.val_layouts is None else
        [v.strip() for v in args.val_layouts.split(",") if v.strip()],
        progress=not args.quiet)
    nlos = None if args.no_nlos_range else fit_nlos_range_into(
        ckpt, pairs, max_distance=args.nlos_range_max_distance, seed=args.seed, quiet=args.quiet)
    save_checkpoint(ckpt, args.out)
    out: dict[str, Any] = {"out": args.out, "arch": args.arch, "parameters": ckpt["parameters"],
                           "paper_units": ckpt["paper_units"], "temperature": ckpt["temperature"],
                           "training_data": ckpt["training_data"],
                           "validation": ckpt["metrics"], "nlos_range": nlos,
                           "seconds": round(time.perf_counter() - t0, 2)}
    out["warnings"] = constant_warnings(ckpt["metrics"])
    out["constant_classifier"] = bool(out["warnings"])
    for w in out["warnings"]:  # shown even with --quiet: it is a result, not progress
        print(f"deeplocnet train: warning: {w}", file=sys.stderr)
    if exporter is not None:
        out.update(exporter(ckpt, npz_out=args.npz_out, lut_out=args.lut_out))
    if not args.quiet:
        m = ckpt["metrics"]
        print(f"wrote {args.out}: validation accuracy {m['accuracy']:.4f}, balanced "
              f"{m['balanced_accuracy']:.4f}, ECE {m['ece']:.4f}, T {ckpt['temperature']:.3f}, "
              f"{out['seconds']:.1f} s", file=sys.stderr)
    if args.json:
        print(dumps(out, schema="deeplocnet-train/1"))
    return 0


# balanced accuracy within this of 0.5 is chance: the network says one class (or guesses)
CONSTANT_EPS = 0.01


def constant_warnings(metrics: dict[str, Any]) -> list[str]:
    """A warning when the validation balanced accuracy is at chance (a constant classifier)."""
    bal = metrics.get("balanced_accuracy")
    if bal is None or not bal == bal or bal > 0.5 + CONSTANT_EPS:  # None / NaN: nothing to judge
        return []
    return [f"the classifier is constant or at chance: validation balanced accuracy {bal:.3f} "
            f"<= {0.5 + CONSTANT_EPS:.2f} (more epochs, more data or --class-weight balanced)"]


def add_nlos_range_arguments(parser: argparse.ArgumentParser) -> None:
    """The NLOS range model fitted beside the classifier (train/nlos_range.py), shared with build."""
    from deeplocnet.train.nlos_range import DEFAULT_MAX_DISTANCE

    parser.add_argument("--no-nlos-range", action="store_true",
                        help="do not fit the NLOS range model (mix's learned q) into the checkpoint")
    parser.add_argument("--nlos-range-max-distance", type=float, default=DEFAULT_MAX_DISTANCE,
                        help="fit it on NLOS pairs with de <= this "
                             "(default %(default)g m, the sensing range)")
