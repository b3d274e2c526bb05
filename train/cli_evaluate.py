"""``deeplocnet evaluate-classifier``: how good is a classifier on labelled pairs?

    deeplocnet evaluate-classifier --model model.pt --data test.npz --max-distance 15 --json
    deeplocnet evaluate-classifier --model default --data test.npz   # the shipped default_lut.npz

``--model`` is a checkpoint (run in numpy with its temperature folded, as
model.npz would be), a model.npz or a lut.npz (both through the runtime's
``Classifier``), or ``default``: the shipped ``default_lut.npz``, as in
``localize``, ``experiments`` and ``replay``. Reports ``accuracy``, ``balanced_accuracy``, ``confusion``
(TP/FP/TN/FN, LOS positive), ``roc_auc``, ``ece`` (10-bin, of p_LOS),
``nll``, ``los_share`` and ``n``; ``--time-inference`` adds the median time
of ``predict_proba`` on 60,000 pairs (3000 particles x 20 APs).
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import numpy as np

from deeplocnet.output import dumps
from deeplocnet.sim.dataset import load_pairs
from deeplocnet.train.cli_train import add_data_arguments
from deeplocnet.train.inference import N_TIMING, time_inference


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--model", required=True,
                        help="model.pt, model.npz, lut.npz, or 'default' (the shipped default_lut.npz, "
                             "what localize, experiments and replay use by default)")
    add_data_arguments(parser)
    parser.add_argument("--max-distance", type=float, default=None,
                        help="only pairs with de <= this (the sensing range, e.g. 15 m)")
    parser.add_argument("--seed", type=int, default=0, help="seed for --max-pairs")
    parser.add_argument("--time-inference", action="store_true",
                        help=f"also time predict_proba on {N_TIMING} pairs")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def shipped_path() -> str:
    """``--model default``: the shipped table the runtime loads (``Classifier.load_default()``)."""
    from importlib import resources

    return str(resources.files("deeplocnet.runtime").joinpath("models/default_lut.npz"))


def run(args: argparse.Namespace) -> int:
    from deeplocnet.train.data import describe, select_pairs
    from deeplocnet.train.inference import load_predictor
    from deeplocnet.train.metrics import classification_metrics

    predictor = load_predictor(shipped_path() if args.model == "default" else args.model)
    pairs = select_pairs(
        load_pairs(args.data, args.format), layouts=args.layouts,
        exclude_layouts=args.exclude_layouts, max_distance=args.max_distance,
        deduplicate_rows=args.deduplicate, max_pairs=args.max_pairs, seed=args.seed)
    meta = predictor.meta
    model_units = meta.get("units") or meta.get("source", {}).get("units", "m")
    if model_units != pairs.units:
        raise ValueError(f"{args.model} works in {model_units!r}, {args.data} is in {pairs.units!r}")
    p_los = predictor.predict_proba(pairs.de, pairs.dr)[:, 0]
    out: dict[str, Any] = classification_metrics(pairs.los, np.clip(p_los, 0.0, 1.0))
    src = meta.get("source", meta) if meta.get("kind") == "lut" else meta
    out.update({"model": args.model, "kind": meta.get("kind", "mlp"), "arch": src.get("arch"),
                "parameters": src.get("parameters"), "data": describe(pairs)})
    if args.time_inference:
        out["seconds_per_60000"] = time_inference(predictor)
    if args.json:
        print(dumps(out, schema="deeplocnet-evaluate-classifier/1"))
    else:
        c = out["confusion"]
        print(f"{out['n']} pairs ({out['data']})\n"
              f"accuracy {out['accuracy']:.4f}  balanced {out['balanced_accuracy']:.4f}  "
              f"AUC {out['roc_auc'] if out['roc_auc'] is None else round(out['roc_auc'], 4)}  "
              f"ECE {out['ece']:.4f}\nTP {c['TP']}  FP {c['FP']}  TN {c['TN']}  FN {c['FN']}",
              file=sys.stdout)
        if args.time_inference:
            print(f"predict_proba on {N_TIMING} pairs: {out['seconds_per_60000'] * 1e3:.1f} ms")
    return 0
