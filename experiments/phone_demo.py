"""The phone part of ``deeplocnet demo``: one real trace of site1/F1, shipped with the package.

    python -m deeplocnet.experiments.phone_demo build --floor ../shared/data/ilc2020/site1/F1 \\
        --out experiments/phone_demo_data          # regenerate the shipped files (deterministic)
    python -m deeplocnet.experiments.phone_demo run [--seed 1] [--plot phone.png]   # track it, print

The shipped folder (``phone_demo_data/``, package data; its README.md says where
the data came from, MIT) is a floor folder as ``sites/`` reads one, plus:

* ``trace.txt.gz``: the demo trace, chosen by :func:`pick_trace`'s rule (the
  lower-median length among the floor's traces of 60-120 s from the first to
  the last waypoint; length only, no error looked at). The lines the demo reads,
  each byte for byte (:func:`trim_trace`): metadata, waypoints, accelerometer,
  gyroscope, the rotation vector's first ``ALIGN_S + ROTATION_MARGIN_S`` s (the
  gyro heading's compass offset reads no more), the fresh WiFi readings of the
  BSSIDs below; :func:`check_trimmed` fails the build unless the demo reads
  the same from it as from the full trace (steps included).
* ``apmap.json``: ``fit_apmap`` (the calibration ``deeplocnet calibrate`` runs,
  default config) on the floor's OTHER traces: the demo trace is not in its
  survey (leave-one-out). Only the usable APs the demo trace hears (the filter
  reads no other), positions rounded to 1 mm. The filter's track is the one
  over all usable APs: ``trace_filters.strongest`` keeps each scan's 30
  strongest readings with a stable sort, so ties at the cut do not depend on
  the number of columns (with ``argpartition`` they did: seed 1 at 89e5c29,
  PF 4.32 m mean with all usable APs, 4.03 m with these).
* ``floor_info.json`` byte for byte; ``geojson_map.json`` with each feature's
  geometry and name only, coordinates to ``GEOJSON_DECIMALS`` places
  (:func:`check_same_floor_map`: the same walkable map, cell for cell);
  ``floor_image.png`` in a 64-colour palette (mean error 0.5 of 255 per channel).
* ``fingerprints.npz``: WKNN fingerprints of the same other traces
  (``experiments.wknn.WKNN.from_traces``) on the BSSIDs the demo trace hears
  fresh, in a sparse form: ``heard_bits`` (a bit per BSSID and fingerprint,
  BSSID-major), ``rssi_dbm`` int8 (the readings are whole dBm, so exact), the
  positions float32 (within 1e-5 m), and ``rest_sq_db2``: per fingerprint, what
  the other BSSIDs add to the squared distance from a query that hears none of
  them (runtime/fingerprints.py's format, docs/FORMATS.md). ``WKNN.load`` gives it back; its
  distances from the demo trace's scans are those over the full vocabulary (the same WKNN track, to the bit).

:func:`run_phone_demo` tracks the trace with PDR alone, WKNN and the particle
filter (pose states, the floor map, the dB likelihood from the AP map, known
start at the first waypoint) through ``experiments.traces.track_methods``, then
with the filter again as an app without a tap runs it (``NO_TAP``: the unknown
start, 10x the particles over the floor, its first scans weighed by the shipped
fingerprints), and scores them at every waypoint after the first as
``evaluate-traces`` does.
"""

from __future__ import annotations

import argparse
import gzip
import hashlib
import json
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from deeplocnet.experiments.gyro_heading import ALIGN_S

DATA_DIR = Path(__file__).with_name("phone_demo_data")
TRACE = "trace.txt.gz"
APMAP = "apmap.json"
FINGERPRINTS = "fingerprints.npz"
FLOOR_FILES = ("floor_info.json", "geojson_map.json", "floor_image.png")
FILES = (TRACE, APMAP, FINGERPRINTS, *FLOOR_FILES, "LICENSE", "README.md")
KEPT_TYPES = ("TYPE_WAYPOINT", "TYPE_ACCELEROMETER", "TYPE_GYROSCOPE", "TYPE_ROTATION_VECTOR", "TYPE_WIFI")
MIN_S, MAX_S = 60.0, 120.0   # the demo trace's length range (first to last waypoint)
METHODS = ("pdr", "wknn", "pf")
NO_TAP = "pf_no_tap"         # the PF again, without a start: the fingerprints weigh its first scans
N_PARTICLES = 1000           # as evaluate-traces
# rotation-vector lines kept: the gyro heading reads the compass over its first ALIGN_S s only
# (experiments.gyro_heading), plus a margin holding the next sample for its interpolation
ROTATION_MARGIN_S = 1.0
# the ILC's 6-decimal degrees carry float noise near 1e-12; at 9 places one cell of the map moves
GEOJSON_DECIMALS = 10
FLOOR_IMAGE_COLOURS = 64    # palette of the shipped floor image (the source has 4519 RGBA colours)


# -- building the shipped files --------------------------------------------------------------

def pick_trace(durations: dict[str, float]) -> str:
    """The demo trace's id: among the traces of ``MIN_S``-``MAX_S`` s (first to last waypoint),
    the lower median by length (ties by id). Length only: the rule sees no error."""
    cand = sorted((d, i) for i, d in durations.items() if MIN_S <= d <= MAX_S)
    if not cand:
        raise ValueError(f"no trace of {MIN_S:.0f}-{MAX_S:.0f} s between its first and last waypoint")
    return cand[(len(cand) - 1) // 2][1]


def trim_trace(src: str | Path, dst: str | Path, *, bssids: set[str] | None = None,
               rotation_until_s: float | None = None) -> dict[str, int]:
    """Copy ``src`` (.txt or .txt.gz) to ``dst`` (.txt.gz): the ``#`` lines and the ``KEPT_TYPES``
    lines, each byte for byte, grouped by type in file order (the reader sorts every type by
    time; grouped, gzip packs them 15 % smaller). With ``bssids``, of the WiFi lines only the
    fresh readings of those BSSIDs, and each scan's first line (so every scan stays); with
    ``rotation_until_s``, only the rotation-vector lines up to that time. gzip level 9 without a
    name or time stamp (same bytes every build)."""
    from deeplocnet.sites.phone_trace import CACHED_AGE_S, _read_bytes

    raw, _ = _read_bytes(Path(src))
    groups: dict[bytes, list[bytes]] = {t: [] for t in (b"#", *(t.encode() for t in KEPT_TYPES))}
    dropped = 0
    scans: set[bytes] = set()
    for line in raw.split(b"\n"):
        if not line:
            continue
        f = line.split(b"\t")
        kind = b"#" if line.startswith(b"#") else f[1] if len(f) > 1 else b""
        keep = kind in groups
        if keep and kind == b"TYPE_WIFI" and bssids is not None and len(f) >= 7:
            # as the reader: cached when the scan's time minus the last-seen time > CACHED_AGE_S
            fresh = float(f[0]) * 1e-3 - float(f[-1]) * 1e-3 <= CACHED_AGE_S
            keep = f[0] not in scans or (fresh and f[-4].decode("utf-8", "replace").lower() in bssids)
            scans.add(f[0])
        if keep and kind == b"TYPE_ROTATION_VECTOR" and rotation_until_s is not None:
            keep = float(f[0]) * 1e-3 <= rotation_until_s
        if keep:
            groups[kind].append(line)
        else:
            dropped += 1
    kept = [line for lines in groups.values() for line in lines]
    data = b"\n".join(kept) + b"\n"
    with open(dst, "wb") as fh, gzip.GzipFile(filename="", mode="wb", fileobj=fh, compresslevel=9,
                                              mtime=0) as gz:
        gz.write(data)
    return {"lines_kept": len(kept), "lines_dropped": dropped}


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
    tr = traces[demo]
    amap = fit_apmap(survey_readings(survey, fresh_only=cfg.calibration.fresh_only, trace_ids=others),
                     cfg.calibration, floor=floor_id(floor))
    wk = WKNN.from_traces(survey, k=cfg.wknn_k, missing_dbm=cfg.missing_dbm)
    # the demo reads the trace's fresh readings of BSSIDs in the fingerprints or the usable map
    heard = fresh_bssids(tr)
    used = amap.usable & np.isin(amap.bssids, sorted(heard))
    ok = amap.select(used)   # the filter reads no other AP (other flags, or never heard here)
    ok.positions = np.round(ok.positions, 3)
    ok.meta.pop("seconds", None)    # the fit's run time: not the same twice
    ok.meta.update(left_out=demo, shipped=f"the usable APs the demo trace hears: {ok.n_aps} of "
                                          f"{int(amap.usable.sum())} usable, {amap.n_aps} fitted; "
                                          f"positions to 1 mm")
    ok.save(dst / APMAP)
    wk.save(dst / FINGERPRINTS, others, keep=heard)
    read = heard & (set(wk.vocab) | set(ok.bssids))
    lines = trim_trace(path_of[demo], dst / TRACE, bssids=read,
                       rotation_until_s=float(tr.gyro[0, 0]) + ALIGN_S + ROTATION_MARGIN_S)
    check_trimmed(tr, load_trace(dst / TRACE), sorted(read))
    shutil.copyfile(floor / "floor_info.json", dst / "floor_info.json")
    slim_geojson(floor / "geojson_map.json", dst / "geojson_map.json")
    check_same_floor_map(floor, dst)
    image_error = palette_png(floor / "floor_image.png", dst / "floor_image.png")
    lic = floor.parent.parent / "LICENSE"
    if not lic.is_file():
        raise FileNotFoundError(f"{lic}: the data's licence is not there (two levels above the floor)")
    shutil.copyfile(lic, dst / "LICENSE")
    shipped = np.isin(wk.vocab, sorted(heard))
    info: dict[str, Any] = {
        "floor": floor_id(floor), "trace": demo, "source_file": path_of[demo].name,
        "duration_s": round(tr.duration_s, 1), "waypoints": int(tr.waypoints.shape[0]),
        "scans": int(tr.wifi.n_scans), "phone": tr.phone, "survey_traces": len(others),
        "candidates_60_120_s": sum(MIN_S <= d <= MAX_S for d in durations.values()),
        "aps": amap.n_aps, "usable_aps": int(amap.usable.sum()), "shipped_aps": ok.n_aps,
        "fingerprints": int(wk.fingerprints.shape[0]), "vocab": len(wk.vocab),
        "shipped_vocab": int(shipped.sum()),
        "readings": int((wk.fingerprints != wk.missing_dbm).sum()),
        "shipped_readings": int((wk.fingerprints[:, shipped] != wk.missing_dbm).sum()),
        "floor_image_mean_abs_error": round(image_error, 3), **lines,
    }
    (dst / "README.md").write_text(_readme(info, dst), encoding="utf-8")
    info["bytes"] = {n: (dst / n).stat().st_size for n in FILES}
    info["sha256"] = {n: hashlib.sha256((dst / n).read_bytes()).hexdigest()[:16] for n in FILES}
    return info


def fresh_bssids(trace: Any) -> set[str]:
    """The BSSIDs of a trace's fresh readings: all the WKNN and the filter read of its WiFi."""
    w = trace.wifi
    return {w.bssids[i] for i in np.unique(w.bssid[~w.cached]).tolist()}


def check_trimmed(full: Any, trimmed: Any, bssids: list[str]) -> None:
    """Raise unless the trimmed trace gives the demo what the full one does: waypoints, the
    accelerometer and gyroscope, the scans, the fresh readings of ``bssids``, the PDR steps."""
    from deeplocnet.experiments.traces import steps_of

    same = {
        "waypoints": np.array_equal(full.waypoints, trimmed.waypoints),
        "accel": np.array_equal(full.accel, trimmed.accel),
        "gyro": np.array_equal(full.gyro, trimmed.gyro),
        "scan times": np.array_equal(full.wifi.t, trimmed.wifi.t),
        "readings": np.array_equal(full.wifi.matrix(bssids), trimmed.wifi.matrix(bssids), equal_nan=True),
        "steps": np.array_equal(steps_of(full, "gyro"), steps_of(trimmed, "gyro")),
    }
    bad = [k for k, v in same.items() if not v]
    if bad:
        raise ValueError(f"the trimmed trace changes what the demo reads: {', '.join(bad)}")


def slim_geojson(src: Path, dst: Path) -> None:
    """``geojson_map.json`` with what ``sites.floorplans`` reads - each feature's geometry and
    name - in compact JSON, coordinates rounded to ``GEOJSON_DECIMALS``."""
    def rounded(c: Any) -> Any:
        return round(c, GEOJSON_DECIMALS) if isinstance(c, float) else [rounded(x) for x in c]

    geo = json.loads(src.read_text(encoding="utf-8"))
    feats = []
    for f in geo["features"]:
        props = f.get("properties") or {}
        g = f.get("geometry")
        if isinstance(g, dict) and "coordinates" in g:
            g = {"type": g.get("type"), "coordinates": rounded(g["coordinates"])}
        feats.append({"type": "Feature", "properties": {"name": props["name"]} if "name" in props else {},
                      "geometry": g})
    out = {"type": geo.get("type", "FeatureCollection"), "features": feats}
    dst.write_text(json.dumps(out, separators=(",", ":"), ensure_ascii=False) + "\n", encoding="utf-8")


def check_same_floor_map(src: Path, dst: Path) -> None:
    """Raise unless the slimmed GeoJSON gives the walkable map of the source's, cell for cell."""
    from deeplocnet.sites.floorplans import floor_map_from_geojson

    a, b = floor_map_from_geojson(src), floor_map_from_geojson(dst)
    if not (np.array_equal(a.occupied, b.occupied) and np.array_equal(a.origin, b.origin)
            and a.resolution == b.resolution):
        raise ValueError(f"{dst / 'geojson_map.json'}: the slimmed GeoJSON changes the floor map")


def palette_png(src: Path, dst: Path) -> float:
    """The floor image as a ``FLOOR_IMAGE_COLOURS``-colour palette PNG (Pillow, no dithering);
    returns the mean absolute difference per RGBA channel, on 0-255."""
    from PIL import Image

    with Image.open(src) as im:
        rgba = im.convert("RGBA")
    q = rgba.quantize(colors=FLOOR_IMAGE_COLOURS, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE)
    q.save(dst, format="PNG", optimize=True)
    with Image.open(dst) as back:
        diff = np.asarray(back.convert("RGBA"), dtype=np.int16) - np.asarray(rgba, dtype=np.int16)
    return float(np.abs(diff).mean())


def _readme(info: dict[str, Any], dst: Path) -> str:
    size = {n: (dst / n).stat().st_size for n in FILES if n != "README.md"}
    total = sum(size.values())
    rows = "\n".join(f"| `{n}` | {size[n] / 1024:.0f} KB |" for n in size)
    return f"""# The phone demo's data (`deeplocnet demo`)

Real data from the Indoor Location Competition 2.0 sample repository
(`location-competition/indoor-location-competition-20` on GitHub, MIT licence: `LICENSE` here,
copied from `../shared/data/ilc2020/LICENSE`), floor {info['floor']} of a shopping mall
(Hangzhou). Regenerate every file (same bytes, with the same Pillow for the image) with

    python -m deeplocnet.experiments.phone_demo build --floor ../shared/data/ilc2020/site1/F1 \\
        --out experiments/phone_demo_data

| file | size |
|---|---|
{rows}
| total (without this README) | {total / 1024:.0f} KB |

* `floor_info.json`: the floor's, byte for byte. `geojson_map.json`: the floor's with each
  feature's geometry and name only (what `sites.floorplans` reads), coordinates rounded to
  {GEOJSON_DECIMALS} decimal places (the build checks: the same walkable map, cell for cell).
  `floor_image.png`: the floor's in a {FLOOR_IMAGE_COLOURS}-colour palette (Pillow, no dithering;
  mean difference {info['floor_image_mean_abs_error']} of 255 per RGBA channel).
* `trace.txt.gz`: trace `{info['source_file']}` ({info['phone']}, {info['duration_s']} s from
  the first to the last of its {info['waypoints']} waypoints, {info['scans']} WiFi scans).
  Picked by a rule before any error was looked at: the lower median by length among the
  floor's {info['candidates_60_120_s']} traces of 60-120 s. The lines the demo reads, each byte
  for byte and grouped by type ({info['lines_kept']} lines; {info['lines_dropped']} dropped): the `#`
  metadata, `TYPE_WAYPOINT`, `TYPE_ACCELEROMETER`, `TYPE_GYROSCOPE`, the first
  {ALIGN_S + ROTATION_MARGIN_S:g} s of `TYPE_ROTATION_VECTOR` (the gyro heading takes its compass
  offset from the first {ALIGN_S:g} s), and the `TYPE_WIFI` lines of fresh readings of BSSIDs in
  the AP map or the fingerprints (plus each scan's first line). The build checks that the demo
  reads the same from it as from the full trace (steps, scans, readings).
* `apmap.json`: the AP map calibrated (`deeplocnet calibrate`'s fit, default config) on the
  floor's other {info['survey_traces']} traces, not this one: of its {info['aps']} BSSIDs, the
  {info['shipped_aps']} of the {info['usable_aps']} usable ones (quality "ok", the only ones the
  filter reads) that the demo trace hears, positions rounded to 1 mm (docs/FORMATS.md, "AP map").
* `fingerprints.npz`: WKNN fingerprints of the same {info['survey_traces']} traces
  ({info['fingerprints']} fingerprints, {info['vocab']} BSSIDs, {info['readings']} readings) on
  the {info['shipped_vocab']} BSSIDs the demo trace hears ({info['shipped_readings']} readings):
  `heard_bits` (one bit per BSSID and fingerprint), `rssi_dbm` int8 (not heard = -100 dBm, not
  stored), `positions` float32 m, `rest_sq_db2` (per fingerprint, the squared distance the
  other BSSIDs add for a query that hears none of them);
  `deeplocnet.runtime.fingerprints.Fingerprints.load` reads it.
"""


# -- running it --------------------------------------------------------------------------------

def run_phone_demo(data_dir: str | Path = DATA_DIR, *, seed: int = 1, n_particles: int = N_PARTICLES,
                   plot: str | Path | None = None) -> dict[str, Any]:
    """Track the shipped trace with ``METHODS``; ``{"trace", "methods": {m: summary}, "plot", ...}``."""
    from deeplocnet.experiments.trace_filters import UNKNOWN_PARTICLE_FACTOR
    from deeplocnet.experiments.traces import (
        TraceEvalConfig,
        build_survey,
        floor_bounds,
        summary,
        track_methods,
        waypoint_errors,
    )
    from deeplocnet.experiments.wknn import WKNN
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
    survey.wknn = WKNN.load(d / FINGERPRINTS, k=cfg.wknn_k)
    tracks, why = track_methods(tr, survey, cfg, np.random.default_rng(seed))
    if why:
        what = ", ".join(f"{m} ({w})" for m, w in why.items())
        raise ValueError(f"{d}: the phone demo could not run {what}")
    errors: dict[str, NDArray[np.float64]] = {
        m: waypoint_errors(tracks[m], tr.waypoints, tr.waypoints[0, 1:])[0] for m in METHODS}
    # the same walk as an app without a tap runs it (the bridge's "fingerprints" config): the
    # unknown start of evaluate-traces, 10x the particles over the floor, its own generator
    free = TraceEvalConfig(methods=("pf",), start="unknown", n_particles=n_particles)
    no_tap, why = track_methods(tr, survey, free, np.random.default_rng(seed))
    if why:
        raise ValueError(f"{d}: the phone demo could not run pf without a start ({why['pf']})")
    tracks[NO_TAP] = no_tap["pf"]
    errors[NO_TAP] = waypoint_errors(tracks[NO_TAP], tr.waypoints, bounds.mean(axis=0))[0]
    trace_id = str(amap.meta.get("left_out", Path(tr.path).name))
    png: str | None = None
    if plot is not None:
        png = _plot(d, trace_id, tr, tracks, errors, plot)
    return {"trace": trace_id, "floor": amap.floor,
            "phone": tr.phone, "duration_s": round(tr.duration_s, 1), "waypoints": int(tr.waypoints.shape[0]),
            "scans": int(tr.wifi.n_scans), "particles": n_particles, "seed": seed, "start": "known",
            "particles_no_tap": n_particles * UNKNOWN_PARTICLE_FACTOR,
            "methods": {m: summary(e) for m, e in errors.items()}, "plot": png,
            "seconds": round(time.perf_counter() - t0, 1), "_tracks": tracks}


def _plot(d: Path, trace_id: str, tr: Any, tracks: dict[str, Any], errors: dict[str, NDArray[np.float64]],
          path: str | Path) -> str:
    """The floor image with the waypoints and each method's track (or a note without matplotlib)."""
    try:
        from deeplocnet.experiments.traces import plot_tracks
    except ImportError:
        return "(no PNG: matplotlib is not installed; pip install 'deeplocnet[sim]')"
    named = {f"{LABELS[m]} ({float(np.mean(errors[m])):.1f} m)": tracks[m] for m in errors}
    try:
        return plot_tracks(d, [{"trace": trace_id, "fold": "left out", "waypoints": tr.waypoints,
                                "tracks": named}], path)
    except ImportError:
        return "(no PNG: matplotlib is not installed; pip install 'deeplocnet[sim]')"


LABELS = {"pdr": "PDR alone", "wknn": "WKNN fingerprinting", "pf": "PF: PDR + floor map + AP map",
          NO_TAP: "PF without a start tap (fingerprints)"}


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
