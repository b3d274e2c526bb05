"""Split a dataset into train/test files: at random, or by layout (leave-layouts-out).

    python -m deeplocnet.train.split --data all.npz --test-layouts defstr,TA-Office \
        --train-out train.npz --test-out test.npz
    python -m deeplocnet.train.split --data trainS.csv --format deeplocnet-csv \
        --deduplicate --test-fraction 0.2 --seed 0 --train-out a.npz --test-out b.npz

Outputs are ``save_pairs`` files (units kept: the authors' file stays in its
map units), so ``deeplocnet train`` and ``evaluate-classifier`` read them.
Prints one JSON line describing both parts on stdout.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from deeplocnet.cli_support import guarded
from deeplocnet.sim.dataset import FORMATS, LabelledPairs, load_pairs, save_pairs


def split_pairs(pairs: LabelledPairs, *, test_fraction: float | None = None,
                test_layouts: list[str] | None = None, seed: int = 0
                ) -> tuple[LabelledPairs, LabelledPairs]:
    """(train, test): a seeded random share, or every pair of the named layouts."""
    if (test_fraction is None) == (test_layouts is None):
        raise ValueError("give exactly one of test_fraction and test_layouts")
    if test_layouts is not None:
        mask = pairs.layout_mask(test_layouts, "test layouts")
    else:
        assert test_fraction is not None
        if not 0 < test_fraction < 1:
            raise ValueError(f"test_fraction == {test_fraction}, must be in (0, 1)")
        n_test = int(round(len(pairs) * test_fraction))
        mask = np.zeros(len(pairs), dtype=bool)
        mask[np.random.default_rng(seed).permutation(len(pairs))[:n_test]] = True
    if mask.all() or not mask.any():
        raise ValueError("the split leaves one side empty")
    return pairs.subset(~mask), pairs.subset(mask)


def main(argv: list[str] | None = None) -> int:
    from deeplocnet.train.data import select_pairs

    ap = argparse.ArgumentParser(prog="python -m deeplocnet.train.split", description=__doc__)
    ap.add_argument("--data", required=True)
    ap.add_argument("--format", default="auto", choices=FORMATS)
    ap.add_argument("--deduplicate", action="store_true")
    ap.add_argument("--max-pairs", type=int, default=None)
    group = ap.add_mutually_exclusive_group(required=True)
    group.add_argument("--test-fraction", type=float)
    group.add_argument("--test-layouts", help="comma list of layouts held out for test")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--train-out", required=True)
    ap.add_argument("--test-out", required=True)
    args = ap.parse_args(argv)

    def run() -> int:
        pairs = select_pairs(load_pairs(args.data, args.format), deduplicate_rows=args.deduplicate,
                             max_pairs=args.max_pairs, seed=args.seed)
        layouts = None if args.test_layouts is None else [
            s.strip() for s in args.test_layouts.split(",") if s.strip()]
        train, test = split_pairs(pairs, test_fraction=args.test_fraction,
                                  test_layouts=layouts, seed=args.seed)
        for part, path in ((train, args.train_out), (test, args.test_out)):
            part.source = path
            save_pairs(path, part)
        print(json.dumps({"train": {"path": args.train_out, "n": len(train),
                                    "layouts": sorted(set(train.layout.tolist()))},
                          "test": {"path": args.test_out, "n": len(test),
                                   "layouts": sorted(set(test.layout.tolist()))}}))
        return 0

    return guarded(ap.prog, run)


if __name__ == "__main__":
    sys.exit(main())
