"""Honest evaluation in one command: leave-layouts-out folds, or the paper's random split.

    python -m deeplocnet.train.crossval --data all.npz --arch D --folds 4 --json
    python -m deeplocnet.train.crossval --data all.npz --arch D --split random --json

``--split layouts`` (default): layouts sorted by name are dealt round-robin
into ``--folds`` folds; each fold's layouts are the test set of a model
trained on every other layout, so every layout is tested once by a model that
never saw it. ``--split random``: one seeded ``--test-fraction`` of the pairs
is the test set (the paper's protocol: the same buildings on both sides).

Metrics are on test pairs with ``de <= --max-distance`` (15 m, the sensing
range: the pairs the filter uses), per fold, per layout and pooled over all
out-of-fold predictions (the top-level keys, as evaluate-classifier prints
them); ``per_layout_band`` gives each layout's pairs and recall of each
class per distance band (``--bands``: where the errors are). Training uses
the shipped recipe (``DEFAULT_RECIPE`` of build-default-model) unless
overridden; ``--max-pairs`` subsamples each training set. One JSON object on stdout with ``--json``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Any

import numpy as np

from deeplocnet.sim.dataset import FORMATS, load_pairs
from deeplocnet.train.models import ARCHITECTURES
from deeplocnet.train.recipe import DEFAULT_RECIPE
from deeplocnet.train.trainer import CLASS_WEIGHTS, DISTANCE_POWER


def layout_folds(names: list[str], folds: int) -> list[list[str]]:
    """Sorted layout names dealt round-robin into ``folds`` groups."""
    names = sorted(set(names))
    if not 2 <= folds <= len(names):
        raise ValueError(f"folds == {folds}, must be in [2, {len(names)}] for {len(names)} layouts")
    return [names[i::folds] for i in range(folds)]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m deeplocnet.train.crossval", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", required=True)
    ap.add_argument("--format", default="auto", choices=FORMATS)
    ap.add_argument("--arch", required=True, choices=list(ARCHITECTURES))
    ap.add_argument("--split", default="layouts", choices=["layouts", "random"])
    ap.add_argument("--folds", type=int, default=4)
    ap.add_argument("--test-fraction", type=float, default=0.2)
    ap.add_argument("--deduplicate", action="store_true")
    ap.add_argument("--max-distance", type=float, default=15.0, help="evaluate on de <= this")
    ap.add_argument("--max-pairs", type=int, default=None, help="subsample each training set")
    ap.add_argument("--bands", default="0,2,5,10,15",
                    help="edges of the distance bands of per_layout_band, metres (default 0,2,5,10,15)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--epochs", type=int, default=DEFAULT_RECIPE["epochs"])
    ap.add_argument("--batch-size", type=int, default=DEFAULT_RECIPE["batch_size"])
    ap.add_argument("--lr", type=float, default=DEFAULT_RECIPE["learning_rate"])
    ap.add_argument("--patience", type=int, default=DEFAULT_RECIPE["patience"])
    ap.add_argument("--val-fraction", type=float, default=DEFAULT_RECIPE["val_fraction"])
    ap.add_argument("--class-weight", default=DEFAULT_RECIPE["class_weight"],
                    choices=list(CLASS_WEIGHTS))
    ap.add_argument("--distance-power", type=float, default=DISTANCE_POWER,
                    help=f"class weight distance: exponent of the per-bin weight (default {DISTANCE_POWER})")
    ap.add_argument("--calibrate", default=DEFAULT_RECIPE["calibrate"],
                    choices=["auto", "always", "never"])
    ap.add_argument("--val-layouts", type=int, default=0, metavar="K",
                    help="validate (early stopping, calibration) on K whole training layouts of each "
                         "fold instead of a random share (default 0: random share)")
    ap.add_argument("--save-dir", default=None, help="keep each fold's checkpoint here")
    ap.add_argument("--time-inference", action="store_true")
    ap.add_argument("--quiet", action="store_true")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    try:
        out = crossval(args)
    except (ValueError, OSError) as exc:
        print(f"crossval: error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(out))
    else:
        print(f"pooled: balanced accuracy {out['balanced_accuracy']:.4f}, ECE {out['ece']:.4f}, "
              f"n {out['n']}")
    return 0


def crossval(args: argparse.Namespace) -> dict[str, Any]:
    from deeplocnet.train.checkpoint import save_checkpoint
    from deeplocnet.train.cli_evaluate import time_inference
    from deeplocnet.train.data import describe, select_pairs
    from deeplocnet.train.inference import NumpyMLP
    from deeplocnet.train.metrics import check_band_edges, classification_metrics, json_safe, recall_by_band
    from deeplocnet.train.split import split_pairs
    from deeplocnet.train.trainer import train_classifier

    try:
        bands = [float(v) for v in args.bands.split(",")]
    except ValueError:
        raise ValueError(f"--bands == {args.bands!r}, must be comma-separated numbers") from None
    check_band_edges(bands)
    pairs = select_pairs(load_pairs(args.data, args.format), deduplicate_rows=args.deduplicate)
    if args.split == "layouts":
        groups: list[list[str] | None] = list(layout_folds(pairs.layout.tolist(), args.folds))
    else:
        groups = [None]
    los_all, p_all, lay_all, de_all, folds_out = [], [], [], [], []
    mlp = None
    for k, test_layouts in enumerate(groups):
        if test_layouts is None:
            train, test = split_pairs(pairs, test_fraction=args.test_fraction, seed=args.seed)
        else:
            train, test = split_pairs(pairs, test_layouts=test_layouts)
        train = select_pairs(train, max_pairs=args.max_pairs, seed=args.seed)
        test = select_pairs(test, max_distance=args.max_distance)
        if not args.quiet:
            print(f"fold {k + 1}/{len(groups)}: test {test_layouts or 'random'}; "
                  f"train {describe(train)}", file=sys.stderr)
        val_layouts = None
        if args.val_layouts:
            # K of the fold's training layouts, picked by seed: buildings the model does not train on
            names = sorted(set(train.layout.tolist()))
            pick = np.random.default_rng([args.seed, k]).permutation(len(names))[:args.val_layouts]
            val_layouts = [names[i] for i in sorted(pick)]
        ckpt = train_classifier(
            train, arch=args.arch, seed=args.seed, epochs=args.epochs, val_layouts=val_layouts,
            batch_size=args.batch_size, learning_rate=args.lr, val_fraction=args.val_fraction,
            patience=args.patience, class_weight=args.class_weight,
            distance_power=args.distance_power, calibrate=args.calibrate,
            data_description=describe(train), progress=not args.quiet)
        if args.save_dir:
            os.makedirs(args.save_dir, exist_ok=True)
            save_checkpoint(ckpt, os.path.join(args.save_dir, f"{args.arch}_fold{k}.pt"))
        mlp = NumpyMLP.from_checkpoint(ckpt)
        p = mlp.predict_proba(test.de, test.dr)[:, 0]
        m = classification_metrics(test.los, p)
        m.update({"fold": k, "test_layouts": test_layouts or "random", "val_layouts": val_layouts,
                  "n_train": len(train),
                  "temperature": ckpt["temperature"], "train_seconds": ckpt["training"]["seconds"],
                  "epochs_run": ckpt["metrics"]["epochs_run"], "validation": ckpt["metrics"]})
        folds_out.append(m)
        los_all.append(test.los)
        p_all.append(p)
        lay_all.append(test.layout)
        de_all.append(test.de)
        if not args.quiet:
            print(f"fold {k + 1}: balanced accuracy {m['balanced_accuracy']:.4f}, "
                  f"ECE {m['ece']:.4f}", file=sys.stderr)
    los, p, lay, de = (np.concatenate(a) for a in (los_all, p_all, lay_all, de_all))
    out: dict[str, Any] = classification_metrics(los, p)
    names = sorted(set(lay.tolist()))
    out["per_layout"] = {name: classification_metrics(los[lay == name], p[lay == name]) for name in names}
    out["per_layout_band"] = {
        name: recall_by_band(los[lay == name], p[lay == name], de[lay == name], bands) for name in names}
    assert mlp is not None
    out.update({"arch": args.arch, "parameters": mlp.meta["parameters"], "split": args.split,
                "data": args.data, "max_distance": args.max_distance, "folds": folds_out,
                "recipe": {k: getattr(args, k) for k in (
                    "epochs", "batch_size", "lr", "patience", "val_fraction", "class_weight",
                    "distance_power", "calibrate", "max_pairs", "seed", "test_fraction")}})
    if args.time_inference:
        out["seconds_per_60000"] = time_inference(mlp)
    return json_safe(out)


if __name__ == "__main__":
    sys.exit(main())
