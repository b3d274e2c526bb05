"""``deeplocnet build-default-model``: rebuild the shipped classifier, one command.

    deeplocnet build-default-model --layouts ../shared/data/layouts --work /tmp/dlnet/default

Simulates labelled pairs from every shared layout (``deeplocnet simulate``,
seeded), trains network D on all of them with the recipe in
``DEFAULT_RECIPE``, keeps the checkpoint in ``--work`` and exports
``default_model.npz`` and ``default_lut.npz`` (``deeplocnet.export``) into
``--out`` (default: the package's ``runtime/models``, which
``Classifier.load_default()`` reads). ``--data`` skips the simulation and
trains on an existing file. The NLOS range model of ``train/nlos_range.py``
(mix's learned q) is fitted on the same pairs and stored with the network
(``--no-nlos-range`` skips it). Prints one JSON summary with ``--json``.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import time

from deeplocnet.cli_support import deprecated_alias, run_command
from deeplocnet.output import dumps
from deeplocnet.train.recipe import DEFAULT_RECIPE, DEFAULT_SAMPLES, DEFAULT_SIMULATE_ARGS


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--layouts", default=None,
                        help="folder of .lay/.ini files to simulate (default: the shared ones)")
    parser.add_argument("--data", default=None, help="train on this data.npz instead of simulating")
    parser.add_argument("--samples", type=int, default=DEFAULT_SAMPLES,
                        help=f"pairs to simulate (default {DEFAULT_SAMPLES:,})")
    parser.add_argument("--simulate-args", default=DEFAULT_SIMULATE_ARGS,
                        help="extra arguments passed to 'deeplocnet simulate' (one string)")
    parser.add_argument("--seed", type=int, default=0, help="seed of simulation and training")
    parser.add_argument("--epochs", type=int, default=DEFAULT_RECIPE["epochs"])
    parser.add_argument("--work", default=os.path.join("build", "default-model"),
                        help="folder for the simulated data and the checkpoint")
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="where default_model.npz / default_lut.npz go "
                             "(default: the package's runtime/models)")
    deprecated_alias(parser, "--out-dir", "--out")
    from deeplocnet.train.cli_train import add_nlos_range_arguments

    add_nlos_range_arguments(parser)
    parser.add_argument("--quiet", action="store_true")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def run(args: argparse.Namespace) -> int:
    from deeplocnet.export import default_model_path
    from deeplocnet.export.from_checkpoint import export_files
    from deeplocnet.export.lut import THIN_THRESHOLD
    from deeplocnet.sim.dataset import load_pairs
    from deeplocnet.train.checkpoint import save_checkpoint
    from deeplocnet.train.data import describe
    from deeplocnet.train.nlos_range import fit_nlos_range_into
    from deeplocnet.train.trainer import train_classifier

    os.makedirs(args.work, exist_ok=True)
    out_dir = args.out or str(default_model_path().parent)
    os.makedirs(out_dir, exist_ok=True)
    t0 = time.perf_counter()
    data = args.data
    if data is None:
        data = os.path.join(args.work, "default_data.npz")
        from deeplocnet.sim.layout import default_layouts_dir

        argv = ["simulate", "--layouts", args.layouts or str(default_layouts_dir()),
                "--samples", str(args.samples), "--out", data, "--seed", str(args.seed)]
        argv += shlex.split(args.simulate_args)
        if not args.quiet:
            print("deeplocnet " + " ".join(shlex.quote(a) for a in argv), file=sys.stderr)
        if run_command("deeplocnet simulate", "deeplocnet.sim.cli_simulate", argv[1:],
                       "simulate a labelled (de, dr, LOS) dataset") != 0:
            raise ValueError("simulation failed (see above)")
    t_sim = time.perf_counter() - t0
    pairs = load_pairs(data)
    recipe = dict(DEFAULT_RECIPE, epochs=args.epochs)
    ckpt = train_classifier(pairs, seed=args.seed, data_description=describe(pairs),
                            progress=not args.quiet, **recipe)
    ckpt["training"]["build"] = {"data": data, "layouts": args.layouts, "seed": args.seed,
                                 "samples": args.samples, "simulate_args": args.simulate_args}
    nlos = None if args.no_nlos_range else fit_nlos_range_into(   # mix's learned q, same pairs
        ckpt, pairs, max_distance=args.nlos_range_max_distance, seed=args.seed, quiet=args.quiet)
    pt = os.path.join(args.work, "default_model.pt")
    save_checkpoint(ckpt, pt)
    written = export_files(ckpt, npz_out=os.path.join(out_dir, "default_model.npz"),
                           lut_out=os.path.join(out_dir, "default_lut.npz"),
                           thin_lut=THIN_THRESHOLD)   # thinned axes: 3.1 MiB in memory (issue 17)
    out = {"checkpoint": pt, **written, "data": data, "n_pairs": len(pairs),
           "recipe": recipe, "validation": ckpt["metrics"], "temperature": ckpt["temperature"],
           "nlos_range": nlos,
           "simulate_seconds": round(t_sim, 1),
           "train_seconds": ckpt["training"]["seconds"],
           "total_seconds": round(time.perf_counter() - t0, 1)}
    if not args.quiet:
        m = ckpt["metrics"]
        print(f"default model: {len(pairs)} pairs, validation balanced accuracy "
              f"{m['balanced_accuracy']:.4f}, ECE {m['ece']:.4f}; wrote {written}", file=sys.stderr)
    if args.json:
        print(dumps(out, schema="deeplocnet-build-default-model/1"))
    return 0
