"""``deeplocnet evaluate-traces``: score pdr, wknn, apmodel, pf and fastslam on a floor's traces by folds.

    deeplocnet evaluate-traces --floor ../shared/data/ilc2020/site1/F1 --folds 5 --seed 0 --json
    deeplocnet evaluate-traces --floor ../shared/data/ilc2020/site1/F2 --start unknown --plot-dir plots
    deeplocnet evaluate-traces --floor DIR --survey-traces 10 --methods pdr,wknn,pf --json

Options: ``--survey-traces N|all``, ``--start known|unknown``, ``--heading gyro|compass``,
``--methods`` (a comma list), ``--particles``, ``--traces ID ...``, ``--per-trace``.

K folds by trace; each fold's traces are tracked with an AP map calibrated on
the other folds (``experiments/traces.py`` has the protocol). ``--json``
prints ``{"methods": {name: {"mean_m", "median_m", "p90_m", "n",
"missing_traces"}}, "traces", "waypoints", "config", ...}``; progress goes to
stderr. ``--plot-dir`` writes ``error_cdf.png`` and ``tracks.png`` (a few
traces over ``floor_image.png``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from deeplocnet.experiments.traces import HEADINGS, METHODS, STARTS, TraceEvalConfig, evaluate_traces
from deeplocnet.output import dumps

PROG = "deeplocnet evaluate-traces"
DESCRIPTION = "folds by trace on a phone-trace floor: pdr, wknn, apmodel, pf, fastslam waypoint errors"


def _survey(value: str) -> int | None:
    if value == "all":
        return None
    try:
        n = int(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{value!r}: must be an integer >= 1 or 'all'") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"{value!r}: must be an integer >= 1 or 'all'")
    return n


def _methods(value: str) -> tuple[str, ...]:
    names = tuple(v.strip() for v in value.split(",") if v.strip())
    bad = [n for n in names if n not in METHODS]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"{value!r}: must be some of {','.join(METHODS)}")
    return names


def add_arguments(parser: argparse.ArgumentParser) -> None:
    d = TraceEvalConfig()
    parser.add_argument("--floor", required=True,
                        help="floor folder (path_data_files/, floor_info.json, geojson_map.json)")
    parser.add_argument("--folds", type=int, default=d.folds, help="K folds by trace (>= 2)")
    parser.add_argument("--survey-traces", type=_survey, default=None, metavar="N|all",
                        help="calibrate each fold on N traces drawn from the other folds (default all)")
    parser.add_argument("--start", choices=STARTS, default=d.start)
    parser.add_argument("--heading", choices=HEADINGS, default=d.heading,
                        help="step headings: gyro (aligned to the compass at the start) or compass")
    parser.add_argument("--methods", type=_methods, default=d.methods, help=f"default {','.join(METHODS)}")
    parser.add_argument("--particles", type=int, default=d.n_particles)
    parser.add_argument("--seed", type=int, default=d.seed)
    parser.add_argument("--traces", nargs="+", default=None, metavar="ID",
                        help="only these traces of the floor")
    parser.add_argument("--plot-dir", default=None, help="write error_cdf.png and tracks.png here")
    parser.add_argument("--per-trace", action="store_true", help="keep the per-trace rows in the JSON")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def run(args: argparse.Namespace) -> int:
    floor = Path(args.floor)
    if not floor.is_dir():
        raise FileNotFoundError(f"--floor {args.floor}: no such folder")
    if args.particles < 1:
        raise ValueError(f"--particles == {args.particles}, must be >= 1")
    plot_dir = Path(args.plot_dir) if args.plot_dir else None
    if plot_dir is not None:
        plot_dir.mkdir(parents=True, exist_ok=True)
    cfg = TraceEvalConfig(folds=args.folds, seed=args.seed, survey_traces=args.survey_traces,
                          start=args.start, heading=args.heading, methods=args.methods,
                          n_particles=args.particles).check()
    out = evaluate_traces(floor, cfg, trace_ids=args.traces, progress=True, keep_tracks=3 if plot_dir else 0)
    tracks = out.pop("_tracks", None)
    errors = out.pop("_errors", None)
    if not args.per_trace:
        out.pop("per_trace", None)
    if plot_dir is not None and tracks is not None and errors is not None:
        from deeplocnet.experiments.traces import plot_cdf, plot_tracks

        title = f"{out['config']['floor']}: {cfg.folds} folds, {cfg.start} start"
        out["plots"] = [plot_cdf(errors, plot_dir / "error_cdf.png", title),
                        plot_tracks(floor, tracks, plot_dir / "tracks.png")]
    if args.json:
        print(dumps(out, schema="deeplocnet-evaluate-traces/1"))
    else:
        _table(out)
    return 0


def _table(out: dict[str, Any]) -> None:
    print(f"{out['config']['floor']}: {out['traces']} traces, {out['waypoints']} waypoints, "
          f"{out['config']['folds']} folds, {out['config']['start']} start")
    print(f"{'method':10s} {'mean m':>8s} {'median m':>9s} {'p90 m':>8s} {'n':>6s}")
    for m, s in out["methods"].items():
        if s["n"]:
            print(f"{m:10s} {s['mean_m']:8.2f} {s['median_m']:9.2f} {s['p90_m']:8.2f} {s['n']:6d}")
    for m, why in out.get("skipped_methods", {}).items():
        print(f"{m:10s} skipped: {why}")


def main(argv: list[str] | None = None) -> int:
    from deeplocnet.cli_support import run_command

    return run_command(PROG, __name__, list(sys.argv[1:] if argv is None else argv), DESCRIPTION)


if __name__ == "__main__":
    sys.exit(main())
