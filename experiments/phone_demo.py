"""The phone part of ``deeplocnet demo``: one real trace of site1/F1, shipped with the package.

    python -m deeplocnet.experiments.phone_demo build --floor ../shared/data/ilc2020/site1/F1 \\
        --out experiments/phone_demo_data          # regenerate the shipped files (deterministic)
    python -m deeplocnet.experiments.phone_demo run [--seed 1] [--plot phone.png]   # track it, print

The shipped folder (``phone_demo_data/``, package data; its README.md says where
the data came from, MIT) is a floor folder as ``sites/`` reads one, plus:

* ``trace.txt.gz``: the demo trace, chosen by :func:`pick_trace`'s rule (the
  lower-median length among the floor's traces of 60-120 s from the first to
  the last waypoint; length only, no error looked at). Its metadata lines and
  the line types the demo reads (waypoints, accelerometer, gyroscope, rotation
  vector, WiFi) are kept byte for byte; the others (magnetometer, the
  uncalibrated sensors, Bluetooth beacons) are dropped to halve the file.
* ``apmap.json``: ``fit_apmap`` (the calibration ``deeplocnet calibrate`` runs,
  default config) on the floor's OTHER traces: the demo trace is not in its
  survey (leave-one-out). Only its usable APs (the filter reads no other),
  positions rounded to 1 mm.
* ``fingerprints.npz``: WKNN fingerprints of the same other traces
  (``experiments.wknn.WKNN.from_traces``) in a sparse form: per fingerprint
  (row) its heard BSSIDs as CSR (``indptr`` int32, ``indices`` uint16 into
  ``vocab``, ``rssi_dbm`` int8: the readings are whole dBm, so exact), the
  positions float32 (within 1e-5 m). :func:`load_fingerprints` gives the
  ``WKNN`` back, the same fingerprints as ``from_traces``.

:func:`run_phone_demo` tracks the trace with PDR alone, WKNN and the particle
filter (pose states, the floor map, the dB likelihood from the AP map, known
start at the first waypoint) through ``experiments.traces.track_methods`` and
scores them at every waypoint after the first as ``evaluate-traces`` does.
"""

from __future__ import annotations

import argparse
import gzip
import hashlib
import io
import json
import shutil
import sys
import time
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

DATA_DIR = Path(__file__).with_name("phone_demo_data")
TRACE = "trace.txt.gz"
APMAP = "apmap.json"
FINGERPRINTS = "fingerprints.npz"
FLOOR_FILES = ("floor_info.json", "geojson_map.json", "floor_image.png")
FILES = (TRACE, APMAP, FINGERPRINTS, *FLOOR_FILES, "LICENSE", "README.md")
KEPT_TYPES = ("TYPE_WAYPOINT", "TYPE_ACCELEROMETER", "TYPE_GYROSCOPE", "TYPE_ROTATION_VECTOR", "TYPE_WIFI")
MIN_S, MAX_S = 60.0, 120.0   # the demo trace's length range (first to last waypoint)
METHODS = ("pdr", "wknn", "pf")
N_PARTICLES = 1000           # as evaluate-traces
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)


# -- building the shipped files --------------------------------------------------------------

def pick_trace(durations: dict[str, float]) -> str:
    """The demo trace's id: among the traces of ``MIN_S``-``MAX_S`` s (first to last waypoint),
    the lower median by length (ties by id). Length only: the rule sees no error."""
    cand = sorted((d, i) for i, d in durations.items() if MIN_S <= d <= MAX_S)
    if not cand:
        raise ValueError(f"no trace of {MIN_S:.0f}-{MAX_S:.0f} s between its first and last waypoint")
    return cand[(len(cand) - 1) // 2][1]


def trim_trace(src: str | Path, dst: str | Path) -> dict[str, int]:
    """Copy ``src`` (.txt or .txt.gz) to ``dst`` (.txt.gz) keeping ``#`` lines and ``KEPT_TYPES``
    lines byte for byte; gzip level 9 without a name or time stamp (same bytes every build)."""
    from deeplocnet.sites.phone_trace import _read_bytes

    raw, _ = _read_bytes(Path(src))
    kept, dropped = [], 0
    keep = {t.encode() for t in KEPT_TYPES}
    for line in raw.split(b"\n"):
        if not line:
            continue
        parts = line.split(b"\t", 2)
        if line.startswith(b"#") or (len(parts) > 1 and parts[1] in keep):
            kept.append(line)
        else:
            dropped += 1
    data = b"\n".join(kept) + b"\n"
    with open(dst, "wb") as fh, gzip.GzipFile(filename="", mode="wb", fileobj=fh, compresslevel=9,
                                              mtime=0) as gz:
        gz.write(data)
    return {"lines_kept": len(kept), "lines_dropped": dropped}


def save_fingerprints(wk: Any, path: str | Path, survey_ids: list[str]) -> None:
    """``wk`` (a WKNN) as the sparse npz of the module docstring, byte-identical across builds."""
    fp = wk.fingerprints
    heard = fp != wk.missing_dbm
    if len(wk.vocab) > np.iinfo(np.uint16).max + 1:
        raise ValueError(f"{len(wk.vocab)} BSSIDs: more than a uint16 index holds")
    vals = fp[heard]
    if np.any(vals != np.round(vals)) or vals.min(initial=0) < -128 or vals.max(initial=-128) > 127:
        raise ValueError("fingerprint readings are not whole dBm in [-128, 127]: int8 would change them")
    rows, cols = np.nonzero(heard)
    arrays = {
        "vocab": np.array([b.encode("ascii") for b in wk.vocab], dtype=bytes),
        "positions": wk.positions.astype(np.float32),
        "indptr": np.concatenate([[0], np.cumsum(heard.sum(axis=1))]).astype(np.int32),
        "indices": cols.astype(np.uint16),
        "rssi_dbm": fp[rows, cols].astype(np.int8),
        "k": np.array(wk.k, dtype=np.int32),
        "missing_dbm": np.array(wk.missing_dbm, dtype=np.float64),
        "survey_traces": np.array([i.encode("ascii") for i in survey_ids], dtype=bytes),
    }
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=9) as zf:
        for name, a in arrays.items():
            buf = io.BytesIO()
            np.lib.format.write_array(buf, a, allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, buf.getvalue(), compresslevel=9)


def load_fingerprints(path: str | Path, k: int | None = None) -> Any:
    """The ``WKNN`` of a fingerprint file written by :func:`save_fingerprints`."""
    from deeplocnet.experiments.wknn import WKNN

    with np.load(path, allow_pickle=False) as z:
        vocab = [b.decode("ascii") for b in z["vocab"].tolist()]
        indptr, idx, val = z["indptr"].astype(np.intp), z["indices"].astype(np.intp), z["rssi_dbm"]
        pos = z["positions"].astype(np.float64)
        kk = int(z["k"]) if k is None else k
        missing = float(z["missing_dbm"])
    if indptr.shape != (pos.shape[0] + 1,) or indptr[-1] != idx.size or idx.size != val.size:
        raise ValueError(f"{path}: indptr/indices/rssi_dbm/positions disagree in length")
    fp = np.full((pos.shape[0], len(vocab)), np.nan)
    fp[np.repeat(np.arange(pos.shape[0]), np.diff(indptr)), idx] = val
    return WKNN(fp, pos, vocab, k=kk, missing_dbm=missing)


def build(floor_dir: str | Path, out: str | Path, *, trace_id: str | None = None) -> dict[str, Any]:
    """Write every file of ``FILES`` into ``out`` from a floor folder; returns what was done."""
    from deeplocnet.experiments.traces import TraceEvalConfig
    from deeplocnet.experiments.wknn import WKNN
    from deeplocnet.sites.apmap_calibration import (
        _trace_id,
        fit_apmap,
        floor_id,
        survey_readings,
        trace_paths,
    )
    from deeplocnet.sites.phone_trace import load_trace

    floor, dst = Path(floor_dir), Path(out)
    dst.mkdir(parents=True, exist_ok=True)
    paths = trace_paths(floor)
    traces = {_trace_id(p): load_trace(p) for p in paths}
    path_of = {_trace_id(p): p for p in paths}
    durations = {i: tr.duration_s for i, tr in traces.items()}
    demo = trace_id or pick_trace(durations)
    if demo not in traces:
        raise ValueError(f"--trace {demo}: not a trace of {floor}")
    others = sorted(i for i in traces if i != demo)
    cfg = TraceEvalConfig()
    survey = [traces[i] for i in others]
    amap = fit_apmap(survey_readings(survey, fresh_only=cfg.calibration.fresh_only, trace_ids=others),
                     cfg.calibration, floor=floor_id(floor))
    ok = amap.select(amap.usable)   # what the filter reads (the other flags' APs are never used)
    ok.positions = np.round(ok.positions, 3)
    ok.meta.pop("seconds", None)    # the fit's run time: not the same twice
    ok.meta.update(left_out=demo, shipped=f"usable APs only: {ok.n_aps} of {amap.n_aps}, positions to 1 mm")
    ok.save(dst / APMAP)
    wk = WKNN.from_traces(survey, k=cfg.wknn_k, missing_dbm=cfg.missing_dbm)
    save_fingerprints(wk, dst / FINGERPRINTS, others)
    lines = trim_trace(path_of[demo], dst / TRACE)
    for name in FLOOR_FILES:
        shutil.copyfile(floor / name, dst / name)
    lic = floor.parent.parent / "LICENSE"
    if not lic.is_file():
        raise FileNotFoundError(f"{lic}: the data's licence is not there (two levels above the floor)")
    shutil.copyfile(lic, dst / "LICENSE")
    tr = traces[demo]
    info = {"floor": floor_id(floor), "trace": demo, "source_file": path_of[demo].name,
            "duration_s": round(tr.duration_s, 1), "waypoints": int(tr.waypoints.shape[0]),
            "scans": int(tr.wifi.n_scans), "phone": tr.phone, "survey_traces": len(others),
            "candidates_60_120_s": sum(MIN_S <= d <= MAX_S for d in durations.values()),
            "aps": amap.n_aps, "usable_aps": ok.n_aps,
            "fingerprints": int(wk.fingerprints.shape[0]), "vocab": len(wk.vocab),
            "readings": int((wk.fingerprints != wk.missing_dbm).sum()), **lines}
    (dst / "README.md").write_text(_readme(info, dst), encoding="utf-8")
    info["bytes"] = {n: (dst / n).stat().st_size for n in FILES}
    info["sha256"] = {n: hashlib.sha256((dst / n).read_bytes()).hexdigest()[:16] for n in FILES}
    return info


def _readme(info: dict[str, Any], dst: Path) -> str:
    size = {n: (dst / n).stat().st_size for n in FILES if n != "README.md"}
    total = sum(size.values())
    rows = "\n".join(f"| `{n}` | {size[n] / 1024:.0f} KB |" for n in size)
    return f"""# The phone demo's data (`deeplocnet demo`)

Real data from the Indoor Location Competition 2.0 sample repository
(`location-competition/indoor-location-competition-20` on GitHub, MIT licence: `LICENSE` here,
copied from `../shared/data/ilc2020/LICENSE`), floor {info['floor']} of a shopping mall
(Hangzhou). Regenerate every file (same bytes) with

    python -m deeplocnet.experiments.phone_demo build --floor ../shared/data/ilc2020/site1/F1 \\
        --out experiments/phone_demo_data

| file | size |
|---|---|
{rows}
| total (without this README) | {total / 1024:.0f} KB |

* `floor_info.json`, `geojson_map.json`, `floor_image.png`: the floor's files, byte for byte.
* `trace.txt.gz`: trace `{info['source_file']}` ({info['phone']}, {info['duration_s']} s from
  the first to the last of its {info['waypoints']} waypoints, {info['scans']} WiFi scans).
  Picked by a rule before any error was looked at: the lower median by length among the
  floor's {info['candidates_60_120_s']} traces of 60-120 s. Its `#` metadata lines and its
  `TYPE_WAYPOINT`, `TYPE_ACCELEROMETER`, `TYPE_GYROSCOPE`, `TYPE_ROTATION_VECTOR` and
  `TYPE_WIFI` lines are kept byte for byte ({info['lines_kept']} lines); the other
  {info['lines_dropped']} (magnetometer, uncalibrated sensors, Bluetooth) are dropped.
* `apmap.json`: the AP map calibrated (`deeplocnet calibrate`'s fit, default config) on the
  floor's other {info['survey_traces']} traces, not this one: of its {info['aps']} BSSIDs the
  {info['usable_aps']} usable ones (quality "ok", the only ones the filter reads), positions rounded
  to 1 mm (docs/FORMATS.md, "AP map").
* `fingerprints.npz`: WKNN fingerprints of the same {info['survey_traces']} traces
  ({info['fingerprints']} fingerprints, {info['vocab']} BSSIDs, {info['readings']} readings),
  sparse: `indptr` int32, `indices` uint16 into `vocab`, `rssi_dbm` int8 (not heard = -100 dBm,
  not stored), `positions` float32 m; `experiments/phone_demo.py` `load_fingerprints` reads it.
"""


# -- running it --------------------------------------------------------------------------------

def run_phone_demo(data_dir: str | Path = DATA_DIR, *, seed: int = 1, n_particles: int = N_PARTICLES,
                   plot: str | Path | None = None) -> dict[str, Any]:
    """Track the shipped trace with ``METHODS``; ``{"trace", "methods": {m: summary}, "plot", ...}``."""
    from deeplocnet.experiments.traces import (
        TraceEvalConfig,
        build_survey,
        floor_bounds,
        summary,
        track_methods,
        waypoint_errors,
    )
    from deeplocnet.runtime.apmap import APMap
    from deeplocnet.sites.floorplans import floor_map_from_geojson
    from deeplocnet.sites.phone_trace import load_trace

    t0 = time.perf_counter()
    d = Path(data_dir)
    tr = load_trace(d / TRACE)
    amap = APMap.load(d / APMAP)
    bounds = floor_bounds(d)
    cfg = TraceEvalConfig(methods=METHODS, start="known", n_particles=n_particles)
    survey = build_survey([], [], cfg, bounds, floor_map_from_geojson(d), floor=amap.floor, amap=amap)
    survey.wknn = load_fingerprints(d / FINGERPRINTS, k=cfg.wknn_k)
    tracks, why = track_methods(tr, survey, cfg, np.random.default_rng(seed))
    if why:
        what = ", ".join(f"{m} ({w})" for m, w in why.items())
        raise ValueError(f"{d}: the phone demo could not run {what}")
    errors: dict[str, NDArray[np.float64]] = {
        m: waypoint_errors(tracks[m], tr.waypoints, tr.waypoints[0, 1:])[0] for m in METHODS}
    trace_id = str(amap.meta.get("left_out", Path(tr.path).name))
    png: str | None = None
    if plot is not None:
        png = _plot(d, trace_id, tr, tracks, errors, plot)
    return {"trace": trace_id, "floor": amap.floor,
            "phone": tr.phone, "duration_s": round(tr.duration_s, 1), "waypoints": int(tr.waypoints.shape[0]),
            "scans": int(tr.wifi.n_scans), "particles": n_particles, "seed": seed, "start": "known",
            "methods": {m: summary(e) for m, e in errors.items()}, "plot": png,
            "seconds": round(time.perf_counter() - t0, 1), "_tracks": tracks}


def _plot(d: Path, trace_id: str, tr: Any, tracks: dict[str, Any], errors: dict[str, NDArray[np.float64]],
          path: str | Path) -> str:
    """The floor image with the waypoints and each method's track (or a note without matplotlib)."""
    try:
        from deeplocnet.experiments.traces import plot_tracks
    except ImportError:
        return "(no PNG: matplotlib is not installed; pip install 'deeplocnet[sim]')"
    named = {f"{LABELS[m]} ({float(np.mean(errors[m])):.1f} m)": tracks[m] for m in METHODS}
    try:
        return plot_tracks(d, [{"trace": trace_id, "fold": "left out", "waypoints": tr.waypoints,
                                "tracks": named}], path)
    except ImportError:
        return "(no PNG: matplotlib is not installed; pip install 'deeplocnet[sim]')"


LABELS = {"pdr": "PDR alone", "wknn": "WKNN fingerprinting", "pf": "PF: PDR + floor map + AP map"}


def phone_table(res: dict[str, Any]) -> str:
    """The demo's Markdown table of the phone part."""
    from deeplocnet.output import md_table

    rows = [[LABELS[m], f"{s['mean_m']:.2f}", f"{s['median_m']:.2f}", f"{s['p90_m']:.2f}", str(s["n"])]
            for m, s in res["methods"].items()]
    return md_table(["real phone, site1/F1", "mean error (m)", "median", "p90", "waypoints"], rows)


def main(argv: list[str] | None = None) -> int:
    from deeplocnet.cli_support import guarded

    ap = argparse.ArgumentParser(prog="python -m deeplocnet.experiments.phone_demo", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    b = sub.add_parser("build", help="regenerate the shipped files from a floor folder")
    b.add_argument("--floor", required=True, help="floor folder (path_data_files/, floor_info.json, ...)")
    b.add_argument("--out", default=str(DATA_DIR), help="output folder (default: the package's)")
    b.add_argument("--trace", default=None, help="trace id instead of the rule's pick")
    r = sub.add_parser("run", help="track the shipped trace and print the table")
    r.add_argument("--data", default=str(DATA_DIR))
    r.add_argument("--seed", type=int, default=1)
    r.add_argument("--plot", default=None)
    r.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)

    def go() -> int:
        if args.cmd == "build":
            print(json.dumps(build(args.floor, args.out, trace_id=args.trace), indent=1))
            return 0
        res = run_phone_demo(args.data, seed=args.seed, plot=args.plot)
        res.pop("_tracks")
        print(json.dumps(res, indent=1) if args.json else phone_table(res))
        return 0

    return guarded("python -m deeplocnet.experiments.phone_demo", go)


if __name__ == "__main__":
    sys.exit(main())
