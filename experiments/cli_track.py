"""``deeplocnet track``: track one phone trace with the runtime (or a baseline) and write the trajectory.

    deeplocnet track --floor DIR --apmap apmap.json --trace TRACE.txt.gz --out traj.csv --json
    deeplocnet track --floor DIR --apmap apmap.json --trace FILE --algo fastslam --out t.csv --plot t.png

``--algo pf|fastslam|pdr|apmodel|wknn`` (default pf), ``--start known|unknown``, ``--seed``.

The trace's own stream drives it: PDR steps and fresh scans in time order, the
floor's map (``geojson_map.json``) for the filters, the AP map's usable APs
(``experiments/trace_filters.py``). ``wknn`` fingerprints on the floor's other
traces (the AP map is not used), and so does the filters' unknown start, as
``evaluate-traces`` does (the density of each of its first scans' nearest
fingerprints weighs the cloud); ``--fingerprints FILE`` (``deeplocnet calibrate
--fingerprints``) takes them from a file instead. A floor without other traces
and no file: the unknown start is uniform over the floor (said on stderr). ``--out NAME.csv`` writes the CSV
(``t_s,x_m,y_m,heading_rad``, the heading left empty) and ``NAME.tum`` (TUM,
for evo) beside it (``experiments/trajectory_io.py``, as ``replay --out``).
With waypoints in the trace, the JSON carries the
waypoint errors (``mean_m``, ``median_m``, ``p90_m``, ``n``) as
``evaluate-traces`` scores them.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from deeplocnet.experiments.traces import HEADINGS, METHODS, STARTS, TraceEvalConfig
from deeplocnet.output import dumps

PROG = "deeplocnet track"
DESCRIPTION = "track a phone trace (PDR steps + WiFi scans) on a floor with a calibrated AP map"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    d = TraceEvalConfig()
    parser.add_argument("--floor", required=True, help="floor folder (floor_info.json, geojson_map.json)")
    parser.add_argument("--apmap", required=True, help="AP map JSON (deeplocnet calibrate)")
    parser.add_argument("--trace", required=True, help="trace file (.txt or .txt.gz)")
    parser.add_argument("--algo", choices=METHODS, default="pf")
    parser.add_argument("--start", choices=STARTS, default=d.start)
    parser.add_argument("--heading", choices=HEADINGS, default=d.heading,
                        help="step headings: gyro (aligned to the compass at the start) or compass")
    parser.add_argument("--particles", type=int, default=d.n_particles,
                        help="per filter; 10x with --start unknown (the cloud covers the floor)")
    parser.add_argument("--fingerprints", default=None,
                        help="fingerprint file (deeplocnet calibrate --fingerprints) for wknn and the "
                             "unknown start; default: the floor's other traces")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", required=True,
                        help="trajectory NAME.csv (t_s,x_m,y_m,heading_rad) and NAME.tum (TUM) beside it")
    parser.add_argument("--plot", default=None, help="PNG: the trajectory and the waypoints over the floor")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def run(args: argparse.Namespace) -> int:
    from deeplocnet.experiments.traces import (
        build_survey,
        floor_bounds,
        load_floor_map,
        plot_tracks,
        summary,
        track_methods,
        waypoint_errors,
    )
    from deeplocnet.experiments.trajectory_io import write_trajectory
    from deeplocnet.runtime.apmap import APMap
    from deeplocnet.sites.apmap_calibration import _trace_id
    from deeplocnet.sites.phone_trace import load_trace

    floor = Path(args.floor)
    if not floor.is_dir():
        raise FileNotFoundError(f"--floor {args.floor}: no such folder")
    if args.particles < 1:
        raise ValueError(f"--particles == {args.particles}, must be >= 1")
    out_path = Path(args.out)
    if out_path.suffix.lower() != ".csv":
        raise ValueError(f"--out {args.out}: must end in .csv (NAME.tum is written beside it)")
    if not out_path.parent.is_dir():
        raise FileNotFoundError(f"--out {args.out}: folder {out_path.parent} does not exist")
    amap = APMap.load(args.apmap)
    trace = load_trace(args.trace, require_waypoints=args.start == "known")
    if args.start == "known" and trace.waypoints.shape[0] == 0:
        raise ValueError(f"{args.trace}: no waypoints, so no known start (use --start unknown)")
    bounds = floor_bounds(floor)
    cfg = TraceEvalConfig(start=args.start, heading=args.heading, methods=(args.algo,),
                          n_particles=args.particles)
    floor_map = load_floor_map(floor) if args.algo in ("pf", "fastslam") else None
    survey = build_survey([], [], cfg, bounds, floor_map, floor=amap.floor, amap=amap)
    fp_source = None
    if args.algo == "wknn" or (args.start == "unknown" and args.algo in ("pf", "fastslam")):
        survey.wknn, fp_source = _fingerprints(args, floor, cfg)
        if survey.wknn is None:
            if args.algo == "wknn":
                raise ValueError(f"--floor {args.floor}: no other trace to fingerprint (give --fingerprints)")
            print(f"{PROG}: --floor {args.floor} has no other trace and no --fingerprints: the unknown "
                  "start is uniform over the floor", file=sys.stderr)
    if trace.waypoints.shape[0] == 0:   # unknown start without waypoints: time from the first scan
        t0 = float(trace.wifi.t[0]) if trace.wifi.n_scans else 0.0
        trace.waypoints = np.array([[t0, *bounds.mean(axis=0)]])
    tracks, why = track_methods(trace, survey, cfg, np.random.default_rng(args.seed))
    if args.algo in why:
        raise ValueError(f"--algo {args.algo}: {why[args.algo]}")
    track = tracks[args.algo]
    res = {"algo": args.algo, "trace": _trace_id(Path(args.trace)), "start": args.start, "seed": args.seed,
           "fingerprints": fp_source, "estimates": int(np.all(np.isfinite(track.xy), axis=1).sum())}
    ok = np.all(np.isfinite(track.xy), axis=1)
    res["out"], res["tum"] = write_trajectory(out_path, track.t[ok], track.xy[ok])
    if trace.waypoints.shape[0] >= 2:
        fallback = trace.waypoints[0, 1:] if args.start == "known" else bounds.mean(axis=0)
        e, missing = waypoint_errors(track, trace.waypoints, fallback)
        res["waypoint_errors"] = {**summary(e), "missing": bool(missing)}
    if args.plot:
        res["plot"] = plot_tracks(floor, [{"trace": res["trace"], "fold": "-", "waypoints": trace.waypoints,
                                           "tracks": {args.algo: track}}], args.plot, bounds)
    if args.json:
        print(dumps(res, schema="deeplocnet-track/1"))
    else:
        err = res.get("waypoint_errors")
        extra = f"; waypoint error mean {err['mean_m']:.2f} m, median {err['median_m']:.2f} m" if err else ""
        print(f"{res['out']} and {res['tum']}: {res['estimates']} estimates ({args.algo}, {args.start} start)"
              f"{extra}")
    return 0


def _fingerprints(args: argparse.Namespace, floor: Path, cfg: TraceEvalConfig
                  ) -> tuple[object | None, str | None]:
    """The fingerprints (a ``WKNN``) and where they came from: ``--fingerprints``, else the
    floor's traces other than the tracked one; (None, None) when there are none."""
    from deeplocnet.experiments.wknn import WKNN
    from deeplocnet.sites.apmap_calibration import _trace_id, trace_paths
    from deeplocnet.sites.phone_trace import load_trace

    if args.fingerprints is not None:
        return WKNN.load(args.fingerprints, k=cfg.wknn_k), str(args.fingerprints)
    me = _trace_id(Path(args.trace))
    others, bad = [], 0
    for p in trace_paths(floor):
        if _trace_id(p) == me:
            continue
        try:
            others.append(load_trace(p))
        except ValueError as exc:   # a damaged survey walk costs its fingerprints, not the command
            bad += 1
            print(f"{PROG}: skipped for the fingerprints: {exc}", file=sys.stderr)
    try:
        wk = WKNN.from_traces(others, k=cfg.wknn_k, missing_dbm=cfg.missing_dbm)
    except ValueError:   # no fresh scan between two waypoints in any of them
        return None, None
    return wk, f"{len(others)} other traces of the floor" + (f" ({bad} unreadable, skipped)" if bad else "")


def main(argv: list[str] | None = None) -> int:
    from deeplocnet.cli_support import run_command

    return run_command(PROG, __name__, list(sys.argv[1:] if argv is None else argv), DESCRIPTION)


if __name__ == "__main__":
    sys.exit(main())
