"""Honest evaluation in one command: leave-layouts-out folds, or the paper's random split.

    python -m deeplocnet.train.crossval --data all.npz --arch D --folds 4 --json
    python -m deeplocnet.train.crossval --data all.npz --arch D --split random --json

``--split layouts`` (default): layouts sorted by name are dealt round-robin
into ``--folds`` folds; each fold's layouts are the test set of a model
trained on every other layout, so every layout is tested once by a model that
never saw it. ``--split random``: one seeded ``--test-fraction`` of the pairs
is the test set (the paper's protocol: the same buildings on both sides).

Metrics are on test pairs with ``de <= --max-distance`` (15 m, the sensing
range: the pairs the filter uses; each fold's model runs through the runtime's
``MLPClassifier``, as its model.npz would), per fold, per layout and pooled over all
out-of-fold predictions (the top-level keys, as evaluate-classifier prints
them); ``per_layout_band`` gives each layout's pairs and recall of each
class per distance band (``--bands``: where the errors are). Training uses
the shipped recipe (``train.recipe.DEFAULT_RECIPE``) unless
overridden; ``--max-pairs`` subsamples each training set. One JSON object on stdout with ``--json``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
from dataclasses import dataclass
from typing import Any

import numpy as np

from deeplocnet.cli_support import guarded
from deeplocnet.executor import Executor, run_tasks
from deeplocnet.executor import add_arguments as add_executor_arguments
from deeplocnet.sim.dataset import FORMATS, load_pairs
from deeplocnet.train.metrics import check_band_edges
from deeplocnet.train.models import ARCHITECTURES
from deeplocnet.train.recipe import DEFAULT_RECIPE
from deeplocnet.train.trainer import CALIBRATE, CLASS_WEIGHTS, DISTANCE_POWER

SPLITS = ("layouts", "random")


def layout_folds(names: list[str], folds: int) -> list[list[str]]:
    """Sorted layout names dealt round-robin into ``folds`` groups."""
    names = sorted(set(names))
    if not 2 <= folds <= len(names):
        raise ValueError(f"folds == {folds}, must be in [2, {len(names)}] for {len(names)} layouts")
    return [names[i::folds] for i in range(folds)]


@dataclass(frozen=True)
class CrossvalConfig:
    """What :func:`crossval` runs: the data, the split and the training recipe (typed, validated here)."""

    data: str
    arch: str
    format: str = "auto"
    split: str = "layouts"
    folds: int = 4
    test_fraction: float = 0.2
    deduplicate: bool = False
    max_distance: float | None = 15.0
    max_pairs: int | None = None
    bands: tuple[float, ...] = (0.0, 2.0, 5.0, 10.0, 15.0)
    seed: int = 0
    epochs: int = DEFAULT_RECIPE["epochs"]
    batch_size: int = DEFAULT_RECIPE["batch_size"]
    lr: float = DEFAULT_RECIPE["learning_rate"]
    patience: int = DEFAULT_RECIPE["patience"]
    val_fraction: float = DEFAULT_RECIPE["val_fraction"]
    class_weight: str = DEFAULT_RECIPE["class_weight"]
    distance_power: float = DISTANCE_POWER
    calibrate: str = DEFAULT_RECIPE["calibrate"]
    val_layouts: int = 0
    save_dir: str | None = None
    time_inference: bool = False
    quiet: bool = False

    def __post_init__(self) -> None:
        if self.split not in SPLITS:
            raise ValueError(f"split == {self.split!r}, must be one of {SPLITS}")
        check_band_edges(list(self.bands))


# the recipe keys echoed in the output, as the command line names them
RECIPE_KEYS = ("epochs", "batch_size", "lr", "patience", "val_fraction", "class_weight",
               "distance_power", "calibrate", "max_pairs", "seed", "test_fraction")


def main(argv: list[str] | None = None) -> int:
    prog = "python -m deeplocnet.train.crossval"
    ap = argparse.ArgumentParser(prog=prog, description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", required=True)
    ap.add_argument("--format", default="auto", choices=FORMATS)
    ap.add_argument("--arch", required=True, choices=list(ARCHITECTURES))
    ap.add_argument("--split", default="layouts", choices=SPLITS)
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
    ap.add_argument("--calibrate", default=DEFAULT_RECIPE["calibrate"], choices=list(CALIBRATE))
    ap.add_argument("--val-layouts", type=int, default=0, metavar="K",
                    help="validate (early stopping, calibration) on K whole training layouts of each "
                         "fold instead of a random share (default 0: random share)")
    ap.add_argument("--save-dir", default=None, help="keep each fold's checkpoint here")
    ap.add_argument("--time-inference", action="store_true")
    ap.add_argument("--jobs", type=int, default=1, help="folds trained at once (default 1)")
    add_executor_arguments(ap)
    ap.add_argument("--quiet", action="store_true")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)

    def run() -> int:
        try:
            bands = tuple(float(v) for v in args.bands.split(","))
        except ValueError:
            raise ValueError(f"--bands == {args.bands!r}, must be comma-separated numbers") from None
        fields = {f.name for f in dataclasses.fields(CrossvalConfig)} - {"bands"}
        out = crossval(CrossvalConfig(bands=bands, **{k: getattr(args, k) for k in fields}),
                       Executor.from_args(args))
        if args.json:
            print(json.dumps(out))
        else:
            print(f"pooled: balanced accuracy {out['balanced_accuracy']:.4f}, ECE {out['ece']:.4f}, "
                  f"n {out['n']}")
        return 0

    return guarded(prog, run)


# the fold task's inputs, set once per worker process by _hold (deeplocnet.executor's init)
_FOLD_INPUT: dict[str, Any] = {}


def _hold(cfg: CrossvalConfig, pairs: Any, n_folds: int) -> None:
    _FOLD_INPUT.update(cfg=cfg, pairs=pairs, n_folds=n_folds)


def _fold(task: tuple[int, list[str] | None]) -> dict[str, Any]:
    """Fold ``k`` trained (seeded by cfg.seed) and its test pairs predicted: metrics, arrays, checkpoint."""
    from deeplocnet.train.data import describe, select_pairs
    from deeplocnet.train.inference import checkpoint_predictor
    from deeplocnet.train.metrics import classification_metrics
    from deeplocnet.train.split import split_pairs
    from deeplocnet.train.trainer import train_classifier

    k, test_layouts = task
    cfg: CrossvalConfig = _FOLD_INPUT["cfg"]
    pairs = _FOLD_INPUT["pairs"]
    if test_layouts is None:
        train, test = split_pairs(pairs, test_fraction=cfg.test_fraction, seed=cfg.seed)
    else:
        train, test = split_pairs(pairs, test_layouts=test_layouts)
    train = select_pairs(train, max_pairs=cfg.max_pairs, seed=cfg.seed)
    test = select_pairs(test, max_distance=cfg.max_distance)
    if not cfg.quiet:
        print(f"fold {k + 1}/{_FOLD_INPUT['n_folds']}: test {test_layouts or 'random'}; "
              f"train {describe(train)}", file=sys.stderr)
    val_layouts = None
    if cfg.val_layouts:
        # K of the fold's training layouts, picked by seed: buildings the model does not train on
        names = sorted(set(train.layout.tolist()))
        pick = np.random.default_rng([cfg.seed, k]).permutation(len(names))[:cfg.val_layouts]
        val_layouts = [names[i] for i in sorted(pick)]
    ckpt = train_classifier(
        train, arch=cfg.arch, seed=cfg.seed, epochs=cfg.epochs, val_layouts=val_layouts,
        batch_size=cfg.batch_size, learning_rate=cfg.lr, val_fraction=cfg.val_fraction,
        patience=cfg.patience, class_weight=cfg.class_weight,
        distance_power=cfg.distance_power, calibrate=cfg.calibrate,
        data_description=describe(train), progress=not cfg.quiet)
    p = checkpoint_predictor(ckpt).predict_proba(test.de, test.dr)[:, 0]
    m = classification_metrics(test.los, p)
    m.update({"fold": k, "test_layouts": test_layouts or "random", "val_layouts": val_layouts,
              "n_train": len(train),
              "temperature": ckpt["temperature"], "train_seconds": ckpt["training"]["seconds"],
              "epochs_run": ckpt["metrics"]["epochs_run"], "validation": ckpt["metrics"]})
    if not cfg.quiet:
        print(f"fold {k + 1}: balanced accuracy {m['balanced_accuracy']:.4f}, "
              f"ECE {m['ece']:.4f}", file=sys.stderr)
    return {"metrics": m, "los": test.los, "p": p, "layout": test.layout, "de": test.de, "checkpoint": ckpt}


def crossval(cfg: CrossvalConfig, executor: Executor | None = None) -> dict[str, Any]:
    """Train and test every fold of ``cfg`` (module docstring): pooled, per-fold and per-layout metrics.

    Each fold is one task on ``executor`` (default: this process); the driver writes the checkpoints.
    """
    from deeplocnet.train.checkpoint import save_checkpoint
    from deeplocnet.train.data import select_pairs
    from deeplocnet.train.inference import checkpoint_predictor, time_inference
    from deeplocnet.train.metrics import classification_metrics, json_safe, recall_by_band

    pairs = select_pairs(load_pairs(cfg.data, cfg.format), deduplicate_rows=cfg.deduplicate)
    if cfg.split == "layouts":
        groups: list[list[str] | None] = list(layout_folds(pairs.layout.tolist(), cfg.folds))
    else:
        groups = [None]
    done = run_tasks(_fold, list(enumerate(groups)), executor, ids=[f"fold {k}" for k in range(len(groups))],
                     init=_hold, init_args=(cfg, pairs, len(groups)), progress=not cfg.quiet, unit="fold")
    for k, r in enumerate(done):
        if cfg.save_dir:
            os.makedirs(cfg.save_dir, exist_ok=True)
            save_checkpoint(r["checkpoint"], os.path.join(cfg.save_dir, f"{cfg.arch}_fold{k}.pt"))
    folds_out = [r["metrics"] for r in done]
    mlp = checkpoint_predictor(done[-1]["checkpoint"])
    los, p, lay, de = (np.concatenate([r[key] for r in done]) for key in ("los", "p", "layout", "de"))
    out: dict[str, Any] = classification_metrics(los, p)
    names = sorted(set(lay.tolist()))
    out["per_layout"] = {name: classification_metrics(los[lay == name], p[lay == name]) for name in names}
    out["per_layout_band"] = {
        name: recall_by_band(los[lay == name], p[lay == name], de[lay == name], list(cfg.bands))
        for name in names}
    out.update({"arch": cfg.arch, "parameters": mlp.meta["parameters"], "split": cfg.split,
                "data": cfg.data, "max_distance": cfg.max_distance, "folds": folds_out,
                "recipe": {k: getattr(cfg, k) for k in RECIPE_KEYS}})
    if cfg.time_inference:
        out["seconds_per_60000"] = time_inference(mlp)
    return json_safe(out)


if __name__ == "__main__":
    # through the importable module: Ray pickles __main__'s functions by value, each with its own
    # copy of _FOLD_INPUT, so _hold's data would never reach _fold
    from deeplocnet.train.crossval import main as module_main

    sys.exit(module_main())
