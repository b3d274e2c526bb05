"""The phone-trace table of docs/RESULTS.md: ``evaluate-traces`` on every floor, both starts.

    python -m deeplocnet.experiments.trace_table --floor ../shared/data/ilc2020/site1/F1 \\
        --floor ../shared/data/ilc2020/site1/F2 --folds 5 --seed 0 --out docs/results/phones

Runs ``evaluate_traces`` (experiments/traces.py, what ``deeplocnet evaluate-traces``
runs) for each floor with a known and an unknown start, writes each run's JSON
(``<floor>_<start>.json``, per-trace rows dropped) and ``phones.md``: mean / median
waypoint error per method, the filters' ratio to WKNN, and PDR alone.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

from deeplocnet.cli_support import guarded
from deeplocnet.experiments.traces import STARTS, TraceEvalConfig, evaluate_traces
from deeplocnet.output import md_table

__all__ = ["best_filter_ratio", "evaluate_and_save", "markdown", "mean_median"]

COLUMNS = ("pdr", "wknn", "apmodel", "pf", "fastslam", "pf_smoothed", "fastslam_smoothed")


def mean_median(methods: dict[str, Any], name: str) -> str:
    """``mean / median`` of one method's summary, ``-`` if it did not run or scored nothing."""
    s = methods.get(name)
    if not s or s.get("mean_m") is None:
        return "-"
    return f"{s['mean_m']:.2f} / {s['median_m']:.2f}"


def best_filter_ratio(methods: dict[str, Any]) -> str:
    """The better filter's mean over WKNN's, ``-`` without either."""
    means = [methods[c]["mean_m"] for c in ("pf", "fastslam") if methods.get(c, {}).get("mean_m") is not None]
    wknn = methods.get("wknn", {}).get("mean_m")
    return f"{min(means) / wknn:.2f}" if means and wknn else "-"


def markdown(runs: dict[tuple[str, str], dict[str, Any]]) -> str:
    rows = []
    for (floor, start), r in runs.items():
        m = r["methods"]
        rows.append([floor, start, r["traces"], r["waypoints"], *(mean_median(m, c) for c in COLUMNS),
                     best_filter_ratio(m)])
    table = md_table(["floor", "start", "traces", "waypoints", *COLUMNS, "best filter / WKNN"], rows)
    return ("Waypoint error in m, mean / median over every waypoint after the first, K folds by trace "
            "(calibrated on the other folds). pf / fastslam: PDR steps + floor map + calibrated AP map, "
            "online; *_smoothed: the same runs smoothed over the whole trace (not online; not in the "
            "ratio).\n\n"
            + table + "\n")


def evaluate_and_save(floor: str, cfg: TraceEvalConfig, path: str, label: str) -> dict[str, Any]:
    """``evaluate_traces`` on ``floor``, its JSON (per-trace rows dropped) written to ``path``,
    the means said on stderr as ``label: method mean, ...``; returns the result."""
    r = evaluate_traces(floor, cfg, progress=sys.stderr.isatty())
    r.pop("per_trace", None)
    with open(path, "w", encoding="utf-8") as fh:
        json.dump(r, fh, indent=1)
    means = ", ".join(f"{k} {v['mean_m']:.2f}" for k, v in r["methods"].items())
    print(f"{label}: {means}", file=sys.stderr, flush=True)
    return r


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m deeplocnet.experiments.trace_table", description=__doc__)
    ap.add_argument("--floor", action="append", required=True, help="a floor folder (repeat)")
    ap.add_argument("--folds", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--starts", default=",".join(STARTS), help=f"comma list (default {','.join(STARTS)})")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)

    def run() -> int:
        os.makedirs(args.out, exist_ok=True)
        runs: dict[tuple[str, str], dict[str, Any]] = {}
        for floor in args.floor:
            name = Path(floor).name
            for start in [s.strip() for s in args.starts.split(",") if s.strip()]:
                cfg = TraceEvalConfig(folds=args.folds, seed=args.seed, start=start).check()
                path = os.path.join(args.out, f"{name}_{start}.json")
                runs[(name, start)] = evaluate_and_save(floor, cfg, path, f"{name} {start}")
        md = markdown(runs)
        with open(os.path.join(args.out, "phones.md"), "w", encoding="utf-8") as fh:
            fh.write(md)
        print(md)
        return 0

    return guarded("python -m deeplocnet.experiments.trace_table", run)


if __name__ == "__main__":
    sys.exit(main())
