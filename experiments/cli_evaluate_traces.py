"""``deeplocnet evaluate-traces``: score pdr, wknn, apmodel, pf and fastslam on a floor's traces by folds.

    deeplocnet evaluate-traces --floor ../shared/data/ilc2020/site1/F1 --folds 5 --seed 0 --json
    deeplocnet evaluate-traces --floor ../shared/data/ilc2020/site1/F2 --start unknown --plot-dir plots
    deeplocnet evaluate-traces --floor DIR --survey-traces 10 --methods pdr,wknn,pf --json
    deeplocnet evaluate-traces --floor ../shared/data/ilc2020/site1/F1 ../shared/data/ilc2020/site1/F2 \\
        --executor ray --json

Options: ``--survey-traces N|all``, ``--start known|unknown``, ``--heading gyro|compass``,
``--methods`` (a comma list), ``--particles``, ``--traces ID ...``, ``--per-trace``.

K folds by trace; each fold's traces are tracked with an AP map calibrated on
the other folds (``experiments/traces.py`` has the protocol). ``--json``
prints ``{"methods": {name: {"mean_m", "median_m", "p90_m", "n",
"missing_traces"}}, "traces", "waypoints", "config", ...}``; progress goes to
stderr. ``--plot-dir`` writes ``error_cdf.png`` and ``tracks.png`` (a few
traces over ``floor_image.png``).

Several ``--floor`` folders: each floor is one task (``deeplocnet.executor``:
``--jobs`` local processes or ``--executor ray``), scored exactly as alone;
``--json`` prints ``{"floors": {floor: the object above}}`` and the plots go to
``PLOT_DIR/FLOOR/``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from deeplocnet.executor import Executor, run_tasks
from deeplocnet.executor import add_arguments as add_executor_arguments
from deeplocnet.experiments.traces import HEADINGS, METHODS, STARTS, TraceEvalConfig, evaluate_traces
from deeplocnet.output import dumps

PROG = "deeplocnet evaluate-traces"
DESCRIPTION = "folds by trace on a phone-trace floor: pdr, wknn, apmodel, pf, fastslam waypoint errors"


def survey_size(value: str) -> int | None:
    """``--survey-traces``' value: an integer >= 1, or None for ``all``."""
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
    parser.add_argument("--floor", required=True, nargs="+", action="extend", metavar="DIR",
                        help="floor folder(s) (path_data_files/, floor_info.json, geojson_map.json); "
                             "several after one --floor or one per --floor")
    parser.add_argument("--folds", type=int, default=d.folds, help="K folds by trace (>= 2)")
    parser.add_argument("--survey-traces", type=survey_size, default=None, metavar="N|all",
                        help="calibrate each fold on N traces drawn from the other folds (default all)")
    parser.add_argument("--start", choices=STARTS, default=d.start)
    parser.add_argument("--heading", choices=HEADINGS, default=d.heading,
                        help="step headings: gyro (aligned to the compass at the start) or compass")
    parser.add_argument("--methods", type=_methods, default=d.methods, help=f"default {','.join(METHODS)}")
    parser.add_argument("--particles", type=int, default=d.n_particles,
                        help="per filter; 10x with --start unknown (the cloud covers the floor)")
    parser.add_argument("--seed", type=int, default=d.seed)
    parser.add_argument("--traces", nargs="+", default=None, metavar="ID",
                        help="only these traces of the floor")
    parser.add_argument("--plot-dir", default=None, help="write error_cdf.png and tracks.png here")
    parser.add_argument("--per-trace", action="store_true", help="keep the per-trace rows in the JSON")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument("--jobs", type=int, default=1, help="floors scored at once (default 1)")
    add_executor_arguments(parser)


def _score_floor(task: tuple[str, TraceEvalConfig, list[str] | None, bool, int]) -> dict[str, Any]:
    floor, cfg, trace_ids, progress, keep_tracks = task
    return evaluate_traces(floor, cfg, trace_ids=trace_ids, progress=progress, keep_tracks=keep_tracks)


def run(args: argparse.Namespace) -> int:
    floors = [Path(f) for f in args.floor]
    for floor in floors:
        if not floor.is_dir():
            raise FileNotFoundError(f"--floor {floor}: no such folder")
    if len({f.resolve() for f in floors}) < len(floors):
        raise ValueError("--floor: a folder is given twice")
    if len(floors) > 1 and args.traces:
        raise ValueError("--traces names the traces of one floor: give one --floor with it")
    if args.particles < 1:
        raise ValueError(f"--particles == {args.particles}, must be >= 1")
    executor = Executor.from_args(args)
    plot_dir = Path(args.plot_dir) if args.plot_dir else None
    cfg = TraceEvalConfig(folds=args.folds, seed=args.seed, survey_traces=args.survey_traces,
                          start=args.start, heading=args.heading, methods=args.methods,
                          n_particles=args.particles).check()
    # one floor in this process keeps its own bars over traces; several get one bar over floors
    alone = len(floors) == 1 and executor.kind == "local"
    tasks = [(str(f.resolve()), cfg, args.traces, alone, 3 if plot_dir else 0) for f in floors]
    outs = run_tasks(_score_floor, tasks, executor, ids=[str(f) for f in floors], progress=not alone,
                     unit="floor")
    names = subdirs = [out["config"]["floor"] for out in outs]      # site/floor
    if len(set(names)) < len(names):    # the same site/floor names in two buildings: key by folder
        subdirs = [f"{i + 1}_{n.replace('/', '_')}" for i, n in enumerate(names)]
        names = [str(f) for f in floors]
    by_floor = {}
    for floor, out, name, sub in zip(floors, outs, names, subdirs, strict=True):
        here = plot_dir if plot_dir is None or len(floors) == 1 else plot_dir / sub
        by_floor[name] = _finish(floor, out, cfg, here, args.per_trace)
    if args.json:
        doc = next(iter(by_floor.values())) if len(floors) == 1 else {"floors": by_floor}
        print(dumps(doc, schema="deeplocnet-evaluate-traces/1"))
    else:
        for out in by_floor.values():
            _table(out)
    return 0


def _finish(floor: Path, out: dict[str, Any], cfg: TraceEvalConfig, plot_dir: Path | None,
            per_trace: bool) -> dict[str, Any]:
    """One floor's JSON object, its plots written (by the driver) when ``plot_dir`` is given."""
    out["config"]["floor_dir"] = str(floor)    # as given, not the absolute path the task was sent
    tracks = out.pop("_tracks", None)
    errors = out.pop("_errors", None)
    if not per_trace:
        out.pop("per_trace", None)
    if plot_dir is not None and tracks is not None and errors is not None:
        from deeplocnet.experiments.traces import plot_cdf, plot_tracks

        plot_dir.mkdir(parents=True, exist_ok=True)
        title = f"{out['config']['floor']}: {cfg.folds} folds, {cfg.start} start"
        out["plots"] = [plot_cdf(errors, plot_dir / "error_cdf.png", title),
                        plot_tracks(floor, tracks, plot_dir / "tracks.png")]
    return out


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
