"""``deeplocnet train``: train/cli_train.py's training, plus its ``--npz-out``/``--lut-out`` export.

    deeplocnet train --data data.npz --arch D --seed 0 --out model.pt
    deeplocnet train --data data.npz --arch tiny --seed 0 --out m.pt --npz-out m.npz --lut-out lut.npz --json

The training command lives in train/; writing model.npz / lut.npz is export's
job, and train/ may not import export/ (docs/ARCHITECTURE.md), so the
dispatcher registers this module, which hands the exporter in.
"""

from __future__ import annotations

import argparse

from deeplocnet.export.from_checkpoint import export_files
from deeplocnet.train import cli_train

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    cli_train.add_arguments(parser)


def run(args: argparse.Namespace) -> int:
    return cli_train.run(args, exporter=export_files)
