"""Real phone traces: track one (``deeplocnet track``) and score methods by folds (``evaluate-traces``).

    from deeplocnet.experiments.traces import TraceEvalConfig, evaluate_traces
    out = evaluate_traces("site1/F1", TraceEvalConfig(folds=5, seed=0))     # the JSON object
    out["methods"]["wknn"]["mean_m"]

Protocol (issue 14, items 4-5):

* The floor's traces are split into ``folds`` folds at random (``seed``).
  For each fold the AP map is calibrated on the other folds' traces (all,
  or ``survey_traces`` of them drawn at random) and every trace of the fold
  is tracked by every method in ``methods`` on that same survey.
* Error of a trace: at every waypoint after the first, the distance from the
  waypoint to the method's estimate interpolated linearly in time at the
  waypoint's time (clamped to the first/last estimate). A method that gave
  no estimate for a trace (a trace without a usable scan, say) scores the
  known start, or the floor's centre with an unknown start; ``missing``
  counts them.
* Methods (``METHODS``, declared once; argparse reads it):
  ``pdr``  - the trace's own steps (``runtime.pdr.PDR``, Weinberg length;
             heading ``gyro``: the integrated gyroscope aligned to the compass
             over the first 3 s, ``experiments.gyro_heading``; or ``compass``:
             the rotation vector's) from the start, no correction;
  ``wknn`` - fingerprinting on the survey (``experiments.wknn``);
  ``apmodel`` - the per-scan ML position on the calibrated map
             (``experiments.apmodel``), usable APs only;
  ``pf``, ``fastslam`` - the runtime filters fed the steps and the fresh
             scans in time order with the floor map (``experiments.trace_filters``);
             online: each estimate from the events up to its time;
  ``pf_smoothed``, ``fastslam_smoothed`` - the same runs' smoothed tracks (the
             particles the final cloud descends from): they use the whole trace,
             no online estimate.
* Start: ``known`` puts PDR and the filters at the first waypoint. With
  ``unknown`` PDR starts at the first scan's fix (:func:`first_fix`: one scan
  and the survey, what an app without a start has); the filters start over the
  whole walkable floor and weigh their first scans by the survey's fingerprints
  as well (``trace_filters``: a multi-hypothesis start, not one fix). A magnetic
  map of the survey walks as more evidence (``build_survey(..., magnetic=True)``)
  was measured and is not adopted: evaluate-traces builds none.
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from deeplocnet.experiments.apmodel import APModelLocator
from deeplocnet.experiments.wknn import WKNN
from deeplocnet.runtime.apmap import APMap
from deeplocnet.sites.apmap_calibration import (
    CalibrationConfig,
    _trace_id,
    fit_apmap,
    floor_id,
    survey_readings,
    trace_paths,
)
from deeplocnet.sites.magmap import fit_magmap

METHODS = ("pdr", "wknn", "apmodel", "pf", "fastslam", "pf_smoothed", "fastslam_smoothed")
STARTS = ("known", "unknown")
HEADINGS = ("gyro", "compass")  # step headings: experiments.gyro_heading, or the runtime PDR's compass
# methods whose estimate depends on the start (the per-scan ones do not)
_STARTED = ("pdr", "pf", "fastslam", "pf_smoothed", "fastslam_smoothed")


@dataclass(frozen=True)
class TraceEvalConfig:
    """Every choice of an evaluation, declared once (the CLI and the JSON ``config`` read it)."""

    folds: int = 5
    seed: int = 0
    survey_traces: int | None = None
    start: str = "known"
    heading: str = "gyro"
    methods: tuple[str, ...] = METHODS
    wknn_k: int = 5
    missing_dbm: float = -100.0
    apmodel_grid_m: float = 2.0
    n_particles: int = 1000
    calibration: CalibrationConfig = field(default_factory=CalibrationConfig)

    def check(self) -> TraceEvalConfig:
        if isinstance(self.folds, bool) or not isinstance(self.folds, int) or self.folds < 2:
            raise ValueError(f"folds == {self.folds!r}, must be an integer >= 2")
        st = self.survey_traces
        if st is not None and (isinstance(st, bool) or not isinstance(st, int) or st < 1):
            raise ValueError(f"survey_traces == {self.survey_traces!r}, must be an integer >= 1 (or all)")
        if self.start not in STARTS:
            raise ValueError(f"start == {self.start!r}, must be one of {', '.join(STARTS)}")
        if self.heading not in HEADINGS:
            raise ValueError(f"heading == {self.heading!r}, must be one of {', '.join(HEADINGS)}")
        bad = [m for m in self.methods if m not in METHODS]
        if bad or not self.methods:
            raise ValueError(f"methods == {','.join(self.methods)!r}, must be some of {', '.join(METHODS)}")
        self.calibration.check()
        return self

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["methods"] = list(self.methods)
        d["calibration"]["exponent_range"] = list(self.calibration.exponent_range)
        return d


@dataclass
class Track:
    """A method's estimates: ``t (T,)`` s and ``xy (T, 2)`` m (NaN rows = no estimate at that time)."""

    t: NDArray[np.float64]
    xy: NDArray[np.float64]


# -- scoring -------------------------------------------------------------------------

def waypoint_errors(track: Track, waypoints: NDArray[np.float64], fallback: NDArray[np.float64]
                    ) -> tuple[NDArray[np.float64], bool]:
    """Errors ``(K-1,)`` m at waypoints 1..K-1 and whether ``fallback`` ((2,)) had to stand in.

    The estimate is interpolated linearly in time at each waypoint's time,
    held constant before the first and after the last finite estimate.
    """
    wp = waypoints[np.argsort(waypoints[:, 0], kind="stable")]
    ok = np.all(np.isfinite(track.xy), axis=1) & np.isfinite(track.t)
    t, xy = track.t[ok], track.xy[ok]
    tw = wp[1:, 0]
    if t.size == 0:
        est = np.broadcast_to(fallback, (tw.size, 2))
        missing = True
    else:
        order = np.argsort(t, kind="stable")
        t, xy = t[order], xy[order]
        est = np.column_stack([np.interp(tw, t, xy[:, 0]), np.interp(tw, t, xy[:, 1])])
        missing = False
    return np.hypot(est[:, 0] - wp[1:, 1], est[:, 1] - wp[1:, 2]), missing


def summary(errors: NDArray[np.float64]) -> dict[str, Any]:
    """``{"mean_m", "median_m", "p90_m", "n"}`` (NaN-free; ``n`` = 0 gives None values)."""
    e = errors[np.isfinite(errors)]
    if e.size == 0:
        return {"mean_m": None, "median_m": None, "p90_m": None, "n": 0}
    return {"mean_m": round(float(e.mean()), 4), "median_m": round(float(np.median(e)), 4),
            "p90_m": round(float(np.percentile(e, 90)), 4), "n": int(e.size)}


def fold_assignment(n: int, folds: int, seed: int) -> NDArray[np.intp]:
    """``(n,)`` fold of each trace: a seeded permutation dealt round-robin (sizes differ by <= 1)."""
    rng = np.random.default_rng(seed)
    out = np.empty(n, dtype=np.intp)
    out[rng.permutation(n)] = np.arange(n) % folds
    return out


# -- the floor -----------------------------------------------------------------------

def floor_bounds(floor_dir: str | Path) -> NDArray[np.float64]:
    """``[[0, 0], [width, height]]`` m from ``floor_info.json`` (the floor image's extent)."""
    p = Path(floor_dir) / "floor_info.json"
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such file (a floor folder holds floor_info.json)")
    try:
        info = json.loads(p.read_text(encoding="utf-8"))
        w = float(info["map_info"]["width"])
        h = float(info["map_info"]["height"])
    except (ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"{p}: field map_info.width/height unreadable ({exc})") from None
    if not (w > 0 and h > 0 and math.isfinite(w) and math.isfinite(h)):
        raise ValueError(f"{p}: field map_info == {{'width': {w}, 'height': {h}}}, must be > 0")
    return np.array([[0.0, 0.0], [w, h]])


def load_floor_map(floor_dir: str | Path) -> Any | None:
    """The floor's walkable map from ``geojson_map.json`` (``sites.floorplans``); None, with a
    line on stderr, when the folder has no such file (the filters then run without walls)."""
    from deeplocnet.sites.floorplans import floor_map_from_geojson

    if not (Path(floor_dir) / "geojson_map.json").is_file():
        path = Path(floor_dir) / "geojson_map.json"
        print(f"note: {path} not found: the filters run without a floor map", file=sys.stderr)
        return None
    return floor_map_from_geojson(floor_dir)


# -- methods ---------------------------------------------------------------------------

def steps_of(trace: Any, heading: str = "gyro") -> NDArray[np.float64]:
    """The trace's PDR steps ``(n, 3)``: t s, length m, heading rad (map frame, no offset).

    Steps and lengths from ``runtime.pdr.PDR``; the heading its compass one, or
    (``"gyro"``) the integrated gyroscope aligned to the compass at the start.
    """
    from deeplocnet.experiments.pdr_eval import run_pdr

    steps = run_pdr(trace)[1]
    if heading == "gyro":
        from deeplocnet.experiments.gyro_heading import with_gyro_heading

        steps = with_gyro_heading(steps, trace)
    return steps


def pdr_track(steps: NDArray[np.float64], start_xy: NDArray[np.float64], start_t: float) -> Track:
    """Dead reckoning from ``start_xy`` at ``start_t``: the steps after it, summed."""
    s = steps[steps[:, 0] > start_t]
    dx = s[:, 1] * np.cos(s[:, 2])
    dy = s[:, 1] * np.sin(s[:, 2])
    xy = np.vstack([start_xy[None, :], start_xy + np.column_stack([np.cumsum(dx), np.cumsum(dy)])])
    return Track(np.concatenate([[start_t], s[:, 0]]), xy)


@dataclass
class Survey:
    """What a fold's survey provides to the methods."""

    amap: APMap
    wknn: WKNN | None
    apmodel: APModelLocator | None
    bounds: NDArray[np.float64]
    floor_map: Any | None
    survey_ids: list[str]
    calibration_s: float
    magmap: Any | None = None   # runtime.magmap.MagMap from the survey walks (the unknown start's)

    def locator(self, grid_m: float = 2.0) -> APModelLocator | None:
        """The apmodel locator on the usable APs (built on first use), None if none is usable."""
        if self.apmodel is None:
            usable = self.amap.select(self.amap.usable)
            if usable.n_aps == 0:
                return None
            self.apmodel = APModelLocator(usable, self.bounds, grid_m=grid_m)
        return self.apmodel


def build_survey(traces: Sequence[Any], ids: Sequence[str], cfg: TraceEvalConfig, bounds: NDArray[np.float64],
                 floor_map: Any | None, floor: str = "", amap: APMap | None = None, *,
                 magnetic: bool = False) -> Survey:
    """Calibrate on ``traces`` (unless ``amap`` is given) and set up the survey-based methods.
    ``magnetic``: also the survey walks' magnetic map for the unknown start (measured, not
    adopted: experiments/trace_filters.py's docstring; off in evaluate-traces and the table)."""
    t0 = time.perf_counter()
    if amap is None:
        amap = fit_apmap(survey_readings(traces, fresh_only=cfg.calibration.fresh_only, trace_ids=list(ids)),
                         cfg.calibration, floor=floor)
    cal_s = time.perf_counter() - t0
    need_wknn = "wknn" in cfg.methods or cfg.start == "unknown"   # the unknown start uses its fix
    wk = (WKNN.from_traces(traces, k=cfg.wknn_k, missing_dbm=cfg.missing_dbm)
          if need_wknn and len(traces) else None)
    usable = amap.select(amap.usable)
    apm = (APModelLocator(usable, bounds, grid_m=cfg.apmodel_grid_m)
           if "apmodel" in cfg.methods and usable.n_aps > 0 else None)
    # the magnetic map: evidence for the unknown start (experiments/trace_filters.py), off by default
    mm = fit_magmap(traces) if magnetic and cfg.start == "unknown" and len(traces) else None
    return Survey(amap, wk, apm, bounds, floor_map, list(ids), cal_s, mm)


def track_methods(trace: Any, survey: Survey, cfg: TraceEvalConfig, rng: np.random.Generator,
                  methods: Sequence[str] | None = None, timing: dict[str, float] | None = None
                  ) -> tuple[dict[str, Track], dict[str, str]]:
    """Run ``methods`` on one trace; returns tracks and, for methods that could not run, why.

    ``timing`` (optional) accumulates seconds per method under ``"<method>_s"``.
    """
    wp = trace.waypoints
    start_t = float(wp[0, 0])
    tracks: dict[str, Track] = {}
    skipped: dict[str, str] = {}
    t_scan = np.asarray(trace.wifi.t, dtype=np.float64)
    want = list(methods or cfg.methods)
    clock = timing if timing is not None else {}

    def tick(name: str, t0: float) -> None:
        clock[f"{name}_s"] = clock.get(f"{name}_s", 0.0) + time.perf_counter() - t0

    if "wknn" in want and survey.wknn is not None:
        t0 = time.perf_counter()
        q = trace.wifi.matrix(survey.wknn.vocab, fresh_only=True)
        tracks["wknn"] = Track(t_scan, survey.wknn.locate(q) if t_scan.size else np.zeros((0, 2)))
        tick("wknn", t0)
    if "apmodel" in want:
        t0 = time.perf_counter()
        if survey.apmodel is None:
            skipped["apmodel"] = "the AP map has no usable AP"
        else:
            z = trace.wifi.matrix(survey.apmodel.amap.bssids, fresh_only=True)
            tracks["apmodel"] = Track(t_scan, survey.apmodel.locate(z) if t_scan.size else np.zeros((0, 2)))
        tick("apmodel", t0)
    t0 = time.perf_counter()
    steps = steps_of(trace, cfg.heading) if any(m in want for m in _STARTED) else np.zeros((0, 3))
    start_xy = start_position(trace, cfg.start, survey) if any(m in want for m in _STARTED) else None
    if "pdr" in want:
        if start_xy is None:
            skipped["pdr"] = "unknown start and no scan to take a first fix from"
        else:
            tracks["pdr"] = pdr_track(steps, start_xy, start_t)
    tick("pdr", t0)
    for algo in ("pf", "fastslam"):
        smoothed = f"{algo}_smoothed"
        if algo not in want and smoothed not in want:
            continue
        t0 = time.perf_counter()
        try:
            from deeplocnet.experiments.trace_filters import filter_track
        except ImportError as exc:
            skipped[algo] = f"the filter API is not available ({exc})"
            continue
        online, smooth = filter_track(trace, steps, survey, algo=algo, start=cfg.start, start_xy=start_xy,
                                      n_particles=cfg.n_particles, rng=rng, smooth=smoothed in want)
        if algo in want:
            tracks[algo] = online
        if smooth is not None:
            tracks[smoothed] = smooth
        tick(algo, t0)
    return tracks, skipped


def start_position(trace: Any, start: str, survey: Survey) -> NDArray[np.float64] | None:
    """Known: the first waypoint. Unknown: the first scan's fix (what an app without a start
    has: one scan and the survey; PDR's start, the filters do not use it), None without one;
    see :func:`first_fix`."""
    if start == "known":
        return np.asarray(trace.waypoints[0, 1:], dtype=np.float64).copy()
    fix = first_fix(trace, survey)
    return None if fix is None else fix[1]


def first_fix(trace: Any, survey: Survey) -> tuple[float, NDArray[np.float64]] | None:
    """``(t, xy)`` of the first scan that can be placed (>= 3 fresh readings), or None.

    By WKNN on the survey's fingerprints when the survey has them, else by the apmodel on the
    AP map: per scan WKNN is the closer of the two on both ILC floors (6.5 against 8.4 / 10.9 m
    mean), and a filter started around it ended closer too (unknown start, 5 folds, PF: F1
    6.05 -> 5.02 m, F2 11.19 -> 5.33 m), before the filters' multi-hypothesis start replaced
    it (``trace_filters``)."""
    if survey.wknn is not None and trace.wifi.n_scans > 0:
        q = trace.wifi.matrix(survey.wknn.vocab, fresh_only=True)
        for s in np.flatnonzero(np.isfinite(q).sum(axis=1) >= 3)[:1]:
            xy = survey.wknn.locate(q[s : s + 1])[0]
            if np.all(np.isfinite(xy)):
                return float(trace.wifi.t[s]), xy
    loc = survey.locator()
    if loc is None or trace.wifi.n_scans == 0:
        return None
    z = trace.wifi.matrix(loc.amap.bssids, fresh_only=True)
    for s in np.flatnonzero(np.isfinite(z).sum(axis=1) >= loc.min_aps)[:1]:
        xy = loc.locate(z[s : s + 1])[0]
        if np.all(np.isfinite(xy)):
            return float(trace.wifi.t[s]), xy
    return None


# -- the evaluation ----------------------------------------------------------------------

def evaluate_traces(floor_dir: str | Path, config: TraceEvalConfig | None = None, *,
                    trace_ids: Sequence[str] | None = None, progress: bool = True,
                    keep_tracks: int = 0) -> dict[str, Any]:
    """Folds by trace on one floor; the JSON object of ``evaluate-traces`` (module docstring).

    ``keep_tracks`` > 0 keeps that many traces' tracks (the first of fold 0,
    1, ...) in ``out["_tracks"]`` for plots (not JSON; the CLI pops it).
    """
    from deeplocnet.sites.phone_trace import load_trace

    cfg = (config or TraceEvalConfig()).check()
    t_start = time.perf_counter()
    bounds = floor_bounds(floor_dir)
    paths = trace_paths(floor_dir, trace_ids)
    traces, ids, bad = [], [], []
    for p in _progress(paths, progress, "read traces"):
        try:
            tr = load_trace(p)
        except ValueError as exc:  # TraceFormatError: nothing usable in that file
            bad.append(f"{p.name}: {exc}")
            continue
        if tr.waypoints.shape[0] < 2:
            bad.append(f"{p.name}: fewer than 2 waypoints")
            continue
        traces.append(tr)
        ids.append(_trace_id(p))
    if len(traces) < cfg.folds:
        raise ValueError(f"{floor_dir}: {len(traces)} usable traces, fewer than folds == {cfg.folds}")
    floor_map = load_floor_map(floor_dir) if any(m in cfg.methods for m in ("pf", "fastslam")) else None
    fold = fold_assignment(len(traces), cfg.folds, cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    errors: dict[str, list[NDArray[np.float64]]] = {m: [] for m in cfg.methods}
    missing = dict.fromkeys(cfg.methods, 0)
    skipped: dict[str, str] = {}
    per_trace: list[dict[str, Any]] = []
    kept: list[dict[str, Any]] = []
    timing = {"calibrate_s": 0.0, **{f"{m}_s": 0.0 for m in cfg.methods}}
    bar = _bar(len(traces), progress)
    floor = floor_id(floor_dir)
    for f in range(cfg.folds):
        train = np.flatnonzero(fold != f)
        if cfg.survey_traces is not None and cfg.survey_traces < train.size:
            train = np.sort(rng.choice(train, size=cfg.survey_traces, replace=False))
        survey = build_survey([traces[i] for i in train], [ids[i] for i in train], cfg, bounds,
                              floor_map, floor)
        timing["calibrate_s"] += survey.calibration_s
        for i in np.flatnonzero(fold == f):
            tr = traces[i]
            row: dict[str, Any] = {"trace": ids[i], "fold": f, "waypoints": int(tr.waypoints.shape[0] - 1)}
            tracks, why = track_methods(tr, survey, cfg, rng, timing=timing)
            skipped.update(why)
            for m in cfg.methods:
                if m not in tracks:
                    continue
                fallback = tr.waypoints[0, 1:] if cfg.start == "known" else bounds.mean(axis=0)
                e, miss = waypoint_errors(tracks[m], tr.waypoints, fallback)
                missing[m] += int(miss)
                errors[m].append(e)
                row[m] = round(float(e.mean()), 3)
            per_trace.append(row)
            if len(kept) < keep_tracks and not any(k["fold"] == f for k in kept):
                kept.append({"trace": ids[i], "fold": f, "waypoints": tr.waypoints, "tracks": tracks})
            bar.update(1)
    bar.close()
    methods_out: dict[str, Any] = {}
    for m in cfg.methods:
        if m in skipped and not errors[m]:
            continue
        e = np.concatenate(errors[m]) if errors[m] else np.zeros(0)
        methods_out[m] = {**summary(e), "missing_traces": missing[m]}
    out: dict[str, Any] = {
        "methods": methods_out,
        "traces": len(traces),
        "waypoints": int(sum(tr.waypoints.shape[0] - 1 for tr in traces)),
        "config": {**cfg.to_json(), "floor": floor, "floor_dir": str(floor_dir),
                   "floor_map": None if floor_map is None else repr(floor_map)},
        "skipped_methods": skipped,
        "bad_traces": bad,
        "per_trace": per_trace,
        "seconds": {k: round(v, 2) for k, v in timing.items()} | {
            "total_s": round(time.perf_counter() - t_start, 2)},
    }
    if keep_tracks:
        out["_tracks"] = kept
        out["_errors"] = {m: np.concatenate(v) for m, v in errors.items() if v}
    return out


def _progress(items: Sequence[Any], on: bool, desc: str) -> Any:
    """``items``, with the shared progress bar (deeplocnet/progress.py) while iterating."""
    if not on:
        yield from items
        return
    from deeplocnet.progress import bar

    with bar(total=len(items), desc=desc) as b:
        for item in items:
            yield item
            b.update(1)


def _bar(total: int, on: bool) -> Any:
    """The shared progress bar (off unless stderr is a terminal, or when ``on`` is False)."""
    from deeplocnet.progress import bar

    return bar(total=total, desc="track traces", disable=not on)


# -- plots ---------------------------------------------------------------------------------

def plot_cdf(errors: dict[str, NDArray[np.float64]], path: str | Path, title: str = "") -> str:
    """Error CDF per method (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for m, e in errors.items():
        e = np.sort(e[np.isfinite(e)])
        if e.size:
            ax.plot(e, np.arange(1, e.size + 1) / e.size, label=f"{m} (mean {e.mean():.1f} m)")
    ax.set_xlabel("waypoint error (m)")
    ax.set_ylabel("fraction of waypoints")
    ax.set_xlim(0, None)
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return str(path)


def plot_tracks(floor_dir: str | Path, kept: Sequence[dict[str, Any]], path: str | Path,
                bounds: NDArray[np.float64] | None = None) -> str:
    """A few traces' tracks over ``floor_image.png`` with their waypoints (PNG, one panel each)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    b = floor_bounds(floor_dir) if bounds is None else bounds
    img_path = Path(floor_dir) / "floor_image.png"
    img = plt.imread(img_path) if img_path.is_file() else None
    n = max(len(kept), 1)
    fig, axes = plt.subplots(1, n, figsize=(5.5 * n, 4.5), squeeze=False)
    for ax, k in zip(axes[0], kept, strict=False):
        if img is not None:
            ax.imshow(img, extent=(b[0, 0], b[1, 0], b[0, 1], b[1, 1]), origin="upper", alpha=0.6)
        wp = k["waypoints"]
        ax.plot(wp[:, 1], wp[:, 2], "k.-", lw=2, label="waypoints")
        for m, tr in k["tracks"].items():
            ok = np.all(np.isfinite(tr.xy), axis=1)
            ax.plot(tr.xy[ok, 0], tr.xy[ok, 1], "-", lw=1, label=m)
        ax.set_title(f"{k['trace'][:10]}… (fold {k['fold']})")
        # zoom on the walk: its waypoints and estimates, padded 10 m, within the floor
        pts = np.vstack([wp[:, 1:]] + [t.xy[np.all(np.isfinite(t.xy), axis=1)] for t in k["tracks"].values()])
        lo = np.maximum(pts.min(axis=0) - 10.0, b[0])
        hi = np.minimum(pts.max(axis=0) + 10.0, b[1])
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return str(path)

