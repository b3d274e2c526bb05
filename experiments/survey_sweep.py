"""How few survey walks the AP map needs, against fingerprinting: ``evaluate-traces`` per survey size.

    python -m deeplocnet.experiments.survey_sweep --floor ../shared/data/ilc2020/site1/F1 \\
        --floor ../shared/data/ilc2020/site1/F2 --sizes 5 10 20 all --out docs/results/phones_survey

For each floor and each size N, ``evaluate_traces`` (experiments/traces.py, what ``deeplocnet
evaluate-traces --survey-traces N`` runs) with a known start, 5 folds, seed 0: each fold's
traces tracked with an AP map calibrated on N walks drawn at random from the other folds, and
WKNN fingerprinting on the same N walks. Writes ``<floor>_<N>.json`` (per-trace rows dropped)
and ``survey.md``: mean / median waypoint error per method and the filters' ratio to WKNN.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

from deeplocnet.cli_support import guarded
from deeplocnet.experiments.cli_evaluate_traces import survey_size
from deeplocnet.experiments.trace_table import best_filter_ratio, evaluate_and_save, mean_median
from deeplocnet.experiments.traces import TraceEvalConfig
from deeplocnet.output import md_table

METHODS = ("wknn", "apmodel", "pf", "fastslam")


def markdown(runs: dict[tuple[str, str], dict[str, Any]], folds: int = 5) -> str:
    rows = []
    for (floor, size), r in runs.items():
        m = r["methods"]
        rows.append([floor, size, r["traces"], r["waypoints"], *(mean_median(m, c) for c in METHODS),
                     best_filter_ratio(m)])
    return (f"Waypoint error in m, mean / median, known start, {folds} folds by trace; the AP map and the "
            "fingerprints from N walks of the other folds (all: every one of them).\n\n"
            + md_table(["floor", "survey walks", "traces", "waypoints", *METHODS, "best filter / WKNN"], rows)
            + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m deeplocnet.experiments.survey_sweep", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--floor", action="append", required=True, help="a floor folder (repeat)")
    ap.add_argument("--sizes", nargs="+", type=survey_size, default=[5, 10, 20, None], metavar="N|all")
    ap.add_argument("--folds", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)

    def run() -> int:
        os.makedirs(args.out, exist_ok=True)
        runs: dict[tuple[str, str], dict[str, Any]] = {}
        for floor in args.floor:
            name = Path(floor).name
            for n in args.sizes:
                label = "all" if n is None else str(n)
                cfg = TraceEvalConfig(folds=args.folds, seed=args.seed, start="known", methods=METHODS,
                                      survey_traces=n).check()
                path = os.path.join(args.out, f"{name}_{label}.json")
                runs[(name, label)] = evaluate_and_save(floor, cfg, path, f"{name} {label} walks")
        md = markdown(runs, args.folds)
        with open(os.path.join(args.out, "survey.md"), "w", encoding="utf-8") as fh:
            fh.write(md)
        print(md)
        return 0

    return guarded("python -m deeplocnet.experiments.survey_sweep", run)


if __name__ == "__main__":
    sys.exit(main())
