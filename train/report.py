"""Markdown table rows from ``evaluate-classifier --json`` outputs (for docs/MODEL.md).

    python -m deeplocnet.train.report "LLO D=llo_D.eval.json" "random D=rnd_D.eval.json"

Columns: label, arch, true parameters, float32 bytes, n, accuracy, balanced
accuracy, ROC AUC, ECE, LOS share and the numpy time for 60,000 pairs (when
the evaluation ran with ``--time-inference``). Only formats numbers; every
value comes from the JSON files given.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from deeplocnet.cli_support import guarded
from deeplocnet.output import md_table

COLUMNS = ["row", "arch", "true params", "float32 bytes", "n", "accuracy", "balanced acc.", "ROC AUC",
           "ECE", "LOS share", "numpy ms / 60k"]
ALIGN = "llrrrrrrrrr"
HEADER = md_table(COLUMNS, [], align=ALIGN)


def _f(v: Any, fmt: str) -> str:
    return "-" if v is None else format(v, fmt)


def cells(label: str, r: dict[str, Any]) -> list[str]:
    params = r.get("parameters")
    t = r.get("seconds_per_60000")
    return [label, str(r.get("arch")), _f(params, ","), _f(None if params is None else 4 * params, ","),
            f"{r['n']:,}", _f(r["accuracy"], ".4f"), _f(r["balanced_accuracy"], ".4f"),
            _f(r["roc_auc"], ".4f"), _f(r["ece"], ".4f"), _f(r["los_share"], ".3f"),
            _f(None if t is None else 1e3 * t, ".1f")]


def row(label: str, r: dict[str, Any]) -> str:
    """One table row (under :data:`HEADER`), through the one Markdown table writer."""
    return md_table(COLUMNS, [cells(label, r)], align=ALIGN).splitlines()[-1]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m deeplocnet.train.report")
    ap.add_argument("items", nargs="+", help="LABEL=FILE.json pairs")
    args = ap.parse_args(argv)

    def run() -> int:
        print(HEADER)
        for item in args.items:
            label, sep, path = item.partition("=")
            if not sep:
                raise ValueError(f"{item!r} is not LABEL=FILE.json")
            with open(path) as f:
                print(row(label, json.load(f)))
        return 0

    return guarded(ap.prog, run)


if __name__ == "__main__":
    sys.exit(main())
