"""PDR against the waypoints of real phone traces: step count x length vs distance, heading error.

    python -m deeplocnet.experiments.pdr_eval --floor ../shared/data/ilc2020/site1/F1 --json

Per trace (only the part between its first and last waypoint):

* ``ratio`` = sum of the step lengths / the length of the waypoint polyline. The polyline cuts the
  corners between waypoints, so a perfect PDR reads a little above 1. Also reported for a fixed
  0.7 m step (``ratio_fixed``) and per trace the Weinberg constant that would make it 1
  (``k_fit``); the shipped ``WEINBERG_K`` is the median ``k_fit`` of site1/F1.
* Heading on straight segments: a segment between consecutive waypoints at least ``min_seg_m``
  long over which the step headings stay within ``max_spread_deg`` (circular std); its error is
  the length-weighted mean step heading minus the segment's bearing, wrapped to (-180, 180].
  Reported raw (``heading_err_abs_deg``; ``heading_offset_deg`` is the signed error), and after
  removing the trace's median offset over its other segments (``heading_err_detrended_abs_deg``:
  roughly what a filter with a heading-offset state faces).
* ``dead_reckoning_err_m``: PDR alone started at the first waypoint (no map, no offset), the
  error at every later waypoint (position interpolated at its time).

The streams are fed in time order, one second at a time (rotation first, then accelerometer),
as a phone would hand them over.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from deeplocnet.cli_support import guarded
from deeplocnet.runtime.pdr import PDR, WEINBERG_K, StepDetector, StepEvent
from deeplocnet.sites.phone_trace import PhoneTrace, list_traces, load_trace

CHUNK_S = 1.0


def run_pdr(tr: PhoneTrace, k: float = WEINBERG_K, **detector: Any) -> tuple[PDR, NDArray[np.float64]]:
    """Replay a trace through PDR; returns the PDR and its steps as ``(n, 3)``: t, length, heading."""
    pdr = PDR(k=k, detector=StepDetector(**detector))
    acc, rot = tr.accel, tr.rotvec
    t_start = min(acc[0, 0] if len(acc) else np.inf, rot[0, 0] if len(rot) else np.inf)
    t_end = max(acc[-1, 0] if len(acc) else -np.inf, rot[-1, 0] if len(rot) else -np.inf)
    events: list[StepEvent] = []
    ia = ir = 0
    edge = t_start
    while ia < len(acc) or ir < len(rot):
        edge += CHUNK_S
        jr = int(np.searchsorted(rot[:, 0], edge, side="right"))
        ja = int(np.searchsorted(acc[:, 0], edge, side="right"))
        if jr > ir:
            r = rot[ir:jr]
            pdr.feed_rotation(r[:, 0], r[:, 1], r[:, 2], r[:, 3])
        if ja > ia:
            a = acc[ia:ja]
            events += pdr.feed_accel(a[:, 0], a[:, 1], a[:, 2], a[:, 3])
        ia, ir = ja, jr
        if edge > t_end + CHUNK_S:
            break
    steps = np.array(events, dtype=np.float64).reshape(-1, 3)
    return pdr, steps


def _wrap_deg(a: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.asarray((a + 180.0) % 360.0 - 180.0)


def trace_report(tr: PhoneTrace, k: float = WEINBERG_K, min_seg_m: float = 3.0,
                 max_spread_deg: float = 15.0, **detector: Any) -> dict[str, Any]:
    _, steps = run_pdr(tr, k, **detector)
    wp = tr.waypoints
    seg = np.diff(wp[:, 1:], axis=0)
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    dist = float(seg_len.sum())
    inside = (steps[:, 0] >= wp[0, 0]) & (steps[:, 0] <= wp[-1, 0])
    s = steps[inside]
    swing4 = float(s[:, 1].sum()) / k  # sum of (a_max - a_min)^(1/4)
    errs: list[float] = []
    for i in range(len(seg)):
        if seg_len[i] < min_seg_m:
            continue
        m = (s[:, 0] > wp[i, 0]) & (s[:, 0] <= wp[i + 1, 0])
        if m.sum() < 3:
            continue
        h, w = s[m, 2], s[m, 1]
        resultant = float(np.hypot(np.mean(np.cos(h)), np.mean(np.sin(h))))
        spread = math.degrees(math.sqrt(max(-2.0 * math.log(max(resultant, 1e-12)), 0.0)))
        if spread > max_spread_deg:
            continue
        mean_h = math.atan2(float(np.sum(w * np.sin(h))), float(np.sum(w * np.cos(h))))
        errs.append(math.degrees(mean_h - math.atan2(seg[i, 1], seg[i, 0])))
    e = _wrap_deg(np.array(errs))
    # dead reckoning alone from the first waypoint, heading as measured (no offset, no map):
    # the error at every later waypoint, the position interpolated at its time
    xy = wp[0, 1:] + np.cumsum(np.c_[s[:, 1] * np.cos(s[:, 2]), s[:, 1] * np.sin(s[:, 2])], axis=0)
    tt = np.r_[wp[0, 0], s[:, 0]]
    xy = np.vstack([wp[0, 1:], xy])
    est = np.c_[np.interp(wp[1:, 0], tt, xy[:, 0]), np.interp(wp[1:, 0], tt, xy[:, 1])]
    dr_err = np.hypot(*(est - wp[1:, 1:]).T)
    return {
        "trace": Path(tr.path).name.split(".")[0],
        "duration_s": float(wp[-1, 0] - wp[0, 0]),
        "distance_m": dist,
        "steps": int(inside.sum()),
        "length_m": float(s[:, 1].sum()),
        "ratio": float(s[:, 1].sum() / dist) if dist > 0 else math.nan,
        "ratio_fixed": float(0.7 * inside.sum() / dist) if dist > 0 else math.nan,
        "k_fit": dist / swing4 if swing4 > 0 else math.nan,
        "heading_err_deg": e.tolist(),
        "dr_err_m": dr_err.tolist(),
    }


def _stats(a: NDArray[np.float64]) -> dict[str, float]:
    a = a[np.isfinite(a)]
    if a.size == 0:
        return {"n": 0}
    p10, p25, p50, p75, p90 = np.percentile(a, [10, 25, 50, 75, 90])
    return {"n": int(a.size), "mean": float(a.mean()), "p10": float(p10), "p25": float(p25),
            "median": float(p50), "p75": float(p75), "p90": float(p90)}


def evaluate(paths: list[Path], k: float = WEINBERG_K, min_distance_m: float = 5.0,
             **detector: Any) -> dict[str, Any]:
    """Reports over traces whose waypoint polyline is at least ``min_distance_m`` long."""
    reps = []
    for p in paths:
        tr = load_trace(p)
        if len(tr.waypoints) < 2:
            continue
        r = trace_report(tr, k, **detector)
        if r["distance_m"] >= min_distance_m:
            reps.append(r)
    ratio = np.array([r["ratio"] for r in reps])
    fixed = np.array([r["ratio_fixed"] for r in reps])
    kfit = np.array([r["k_fit"] for r in reps])
    err_raw: list[float] = []
    err_det: list[float] = []
    for r in reps:
        e = np.array(r["heading_err_deg"])
        err_raw += e.tolist()
        # each segment against its trace's median offset over the *other* segments (leave one
        # out: its own error must not set the offset); traces with one segment have none
        for i in range(e.size if e.size >= 2 else 0):
            err_det.append(float(_wrap_deg(e[i] - np.median(np.delete(e, i)))))
    raw = np.array(err_raw)
    return {
        "traces": len(reps),
        "k": k,
        "distance_m": float(sum(r["distance_m"] for r in reps)),
        "ratio": _stats(ratio),
        "ratio_cv": float(ratio.std() / ratio.mean()) if len(ratio) else math.nan,
        "ratio_fixed_0p7": _stats(fixed),
        "ratio_fixed_cv": float(fixed.std() / fixed.mean()) if len(fixed) else math.nan,
        "k_fit": _stats(kfit),
        "total_ratio": float(sum(r["length_m"] for r in reps) / sum(r["distance_m"] for r in reps)),
        "heading_segments": int(raw.size),
        "heading_offset_deg": _stats(raw),
        "heading_err_abs_deg": _stats(np.abs(raw)),
        "heading_err_detrended_abs_deg": _stats(np.abs(np.array(err_det))),
        "dead_reckoning_err_m": _stats(np.concatenate([r["dr_err_m"] for r in reps])),
        "per_trace": [{k2: v for k2, v in r.items() if k2 not in ("heading_err_deg", "dr_err_m")}
                      for r in reps],
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--floor", action="append", required=True, help="floor folder (repeatable)")
    ap.add_argument("--k", type=float, default=WEINBERG_K, help="Weinberg constant")
    ap.add_argument("--json", action="store_true", help="one JSON object on stdout")
    ap.add_argument("--per-trace", action="store_true", help="include per-trace rows in the JSON")
    a = ap.parse_args(argv)

    def run() -> int:
        out: dict[str, Any] = {}
        for floor in a.floor:
            rep = evaluate(list_traces(floor), k=a.k)
            if not a.per_trace:
                rep.pop("per_trace")
            out[floor] = rep
            print(f"{floor}: {rep['traces']} traces, {rep['distance_m']:.0f} m; ratio median "
                  f"{rep['ratio']['median']:.3f} "
                  f"(p10-p90 {rep['ratio']['p10']:.3f}-{rep['ratio']['p90']:.3f}); "
                  f"heading |err| median {rep['heading_err_abs_deg']['median']:.1f} deg "
                  f"({rep['heading_segments']} straight segments), offset median "
                  f"{rep['heading_offset_deg']['median']:.1f} deg; dead reckoning from the first waypoint: "
                  f"mean {rep['dead_reckoning_err_m']['mean']:.1f} m", file=sys.stderr)
        if a.json:
            print(json.dumps(out))
        return 0

    return guarded("python -m deeplocnet.experiments.pdr_eval", run)


if __name__ == "__main__":
    sys.exit(main())
