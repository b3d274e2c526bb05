"""``deeplocnet calibrate``: fit an AP map from a floor's survey traces.

    deeplocnet calibrate --floor ../shared/data/ilc2020/site1/F1 --out apmap.json --json
    deeplocnet calibrate --floor DIR --traces 5dd9e7aac5b77e0006b1732b 5dd9e7abc5b77e0006b1732d --out m.json

Reads ``DIR/path_data_files/*.txt[.gz]`` (all traces, or those named by
``--traces``: trace ids or file names), fits every BSSID heard in a fresh
reading (``sites/apmap_calibration.py``) and writes the map (docs/FORMATS.md,
"AP map"). ``--fingerprints FILE.npz`` also writes the same traces' WKNN
fingerprints (docs/FORMATS.md, "Fingerprints"): what ``track``, ``evaluate-traces``
and the Android bridge use to start without a known position. ``--json`` prints
one object: the counts per quality flag, the readings and traces used, the
in-sample median absolute residual, seconds (and the fingerprints written).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

from deeplocnet.output import dumps
from deeplocnet.runtime.apmap import QUALITY_FLAGS
from deeplocnet.sites.apmap_calibration import (
    LOSSES,
    CalibrationConfig,
    _trace_id,
    calibrate_traces,
    read_floor_traces,
    survey_fingerprints,
)

PROG = "deeplocnet calibrate"
DESCRIPTION = "fit an AP map (position, level at 1 m, exponent per BSSID) from survey traces"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    d = CalibrationConfig()
    parser.add_argument("--floor", required=True, help="floor folder (path_data_files/, floor_info.json)")
    parser.add_argument("--traces", nargs="+", default=None, metavar="ID",
                        help="survey traces (ids or file names); default all of the floor")
    parser.add_argument("--out", required=True, help="AP map JSON to write")
    parser.add_argument("--loss", choices=LOSSES, default=d.loss, help="robust loss of the fit")
    parser.add_argument("--min-readings", type=int, default=d.min_readings,
                        help="fewer fresh readings than this: flagged few_readings")
    parser.add_argument("--fingerprints", default=None, metavar="FILE.npz",
                        help="also write the traces' WiFi fingerprints (for a start without a position)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def run(args: argparse.Namespace) -> int:
    floor = Path(args.floor)
    if not floor.is_dir():
        raise FileNotFoundError(f"--floor {args.floor}: no such folder")
    out_path = Path(args.out)
    if not out_path.parent.is_dir():
        raise FileNotFoundError(f"--out {args.out}: folder {out_path.parent} does not exist")
    fp_path = None if args.fingerprints is None else Path(args.fingerprints)
    if fp_path is not None:
        if fp_path.suffix.lower() != ".npz":
            raise ValueError(f"--fingerprints {args.fingerprints}: must end in .npz")
        if not fp_path.parent.is_dir():
            raise FileNotFoundError(f"--fingerprints {args.fingerprints}: folder {fp_path.parent} "
                                    "does not exist")
    cfg = CalibrationConfig(loss=args.loss, min_readings=args.min_readings).check()
    t0 = time.perf_counter()
    paths, traces = read_floor_traces(floor, args.traces, progress=not args.json)
    amap = calibrate_traces(floor, paths, traces, cfg)
    fps = None
    if fp_path is not None:
        fps = survey_fingerprints(traces)   # before any file is written: a survey without one fails here
    amap.save(out_path)
    if fps is not None and fp_path is not None:
        fps.save(fp_path, [_trace_id(p) for p in paths])
    counts = Counter(amap.quality)
    res: dict[str, Any] = {
        "out": str(out_path), "floor": amap.floor, "bssids": amap.n_aps,
        "quality": {q: counts.get(q, 0) for q in QUALITY_FLAGS},
        "traces": amap.meta.get("traces"), "readings": amap.meta.get("readings"),
        "in_sample_median_abs_residual_db": round(float(amap.meta["in_sample_median_abs_residual_db"]), 3),
        "seconds": round(time.perf_counter() - t0, 2), "fit_seconds": amap.meta.get("seconds"),
        "config": amap.meta.get("config"),
    }
    if fps is not None:
        res["fingerprints"] = {"out": str(fp_path), "fingerprints": int(fps.positions.shape[0]),
                               "bssids": len(fps.vocab), "bytes": int(fp_path.stat().st_size)}
    if args.json:
        print(dumps(res, schema="deeplocnet-calibrate/1"))
    else:
        print(f"{out_path}: {amap.n_aps} BSSIDs, {counts.get('ok', 0)} ok "
              f"({', '.join(f'{k} {v}' for k, v in counts.items() if k != 'ok')}); "
              f"{res['readings']} readings of {res['traces']} traces; median |residual| "
              f"{res['in_sample_median_abs_residual_db']:.2f} dB; {res['seconds']:.1f} s")
        if fps is not None:
            f = res["fingerprints"]
            print(f"{f['out']}: {f['fingerprints']} fingerprints over {f['bssids']} BSSIDs, "
                  f"{f['bytes']} bytes")
    return 0


def main(argv: list[str] | None = None) -> int:
    from deeplocnet.cli_support import run_command

    return run_command(PROG, __name__, list(sys.argv[1:] if argv is None else argv), DESCRIPTION)


if __name__ == "__main__":
    sys.exit(main())
