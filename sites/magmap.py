"""The magnetic map of a floor from survey walks (phone traces with waypoints).

    mm = fit_magmap(traces)            # runtime.magmap.MagMap, or None without usable samples
    python -m deeplocnet.sites.magmap --floor DIR [--traces ID ...] --out magmap.npz

Each survey trace's calibrated magnetometer (``TYPE_MAGNETIC_FIELD``, ``trace.magnet``
``(n, 5)``: t, x, y, z uT, accuracy) gives the field's magnitude, resampled at ``SAMPLE_HZ``
inside its waypoints' span, at positions interpolated linearly in time between the waypoints
(``apmap_calibration.interpolate_positions``); the samples of every trace go into
``MagMap.from_samples`` (runtime/magmap.py: a kernel-regression grid, ``cell_m`` cells,
``bandwidth_m`` kernel). Traces without magnetometer samples inside their waypoints' span add
nothing. The file format is runtime/magmap.py's (docs/FORMATS.md, "Magnetic map").
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from deeplocnet.runtime.magmap import MagMap, save_magmap
from deeplocnet.sites.apmap_calibration import interpolate_positions

SAMPLE_HZ = 10.0      # survey samples per second into the map (the magnetometer runs at ~50 Hz)
CELL_M = 0.5          # m: the map's cells
BANDWIDTH_M = 2.0     # m: the kernel (chosen on site1/F1 folds 0-1: 1 m worse, 3 m the same)


def magnet_samples(trace: Any, sample_hz: float = SAMPLE_HZ
                   ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(S, 2)`` positions and ``(S,)`` magnitudes (uT) of one trace, at ``sample_hz`` inside its
    waypoints' span (none without magnetometer samples or two waypoints)."""
    m = np.asarray(getattr(trace, "magnet", np.zeros((0, 5))), dtype=np.float64)
    wp = np.asarray(trace.waypoints, dtype=np.float64)
    empty = (np.zeros((0, 2)), np.zeros(0))
    if m.ndim != 2 or m.shape[0] < 2 or m.shape[1] < 4 or wp.shape[0] < 2:
        return empty
    ok = np.isfinite(m[:, :4]).all(axis=1)
    m = m[ok][np.argsort(m[ok, 0], kind="stable")]
    if m.shape[0] < 2:
        return empty
    lo, hi = max(float(m[0, 0]), float(wp[:, 0].min())), min(float(m[-1, 0]), float(wp[:, 0].max()))
    if hi <= lo:
        return empty
    t = np.arange(lo, hi, 1.0 / sample_hz)
    mag = np.sqrt((m[:, 1:4] ** 2).sum(axis=1))
    xy, valid = interpolate_positions(wp, t)
    return xy[valid], np.interp(t[valid], m[:, 0], mag)


def fit_magmap(traces: Sequence[Any], *, cell_m: float = CELL_M, bandwidth_m: float = BANDWIDTH_M,
               sample_hz: float = SAMPLE_HZ, source: str = "") -> MagMap | None:
    """The floor's magnitude map from ``traces`` (module docstring); None if fewer than 2 samples."""
    if not (sample_hz > 0):
        raise ValueError(f"sample_hz == {sample_hz!r}, must be > 0")
    parts = [magnet_samples(tr, sample_hz) for tr in traces]
    xy = np.concatenate([p[0] for p in parts]) if parts else np.zeros((0, 2))
    v = np.concatenate([p[1] for p in parts]) if parts else np.zeros(0)
    if v.size < 2:
        return None
    meta = {"n_traces": int(sum(p[1].size > 0 for p in parts)), "sample_hz": float(sample_hz)}
    if source:
        meta["source"] = source
    return MagMap.from_samples(xy, v, cell_m=cell_m, bandwidth_m=bandwidth_m, meta=meta)


def main(argv: Sequence[str] | None = None) -> int:
    """CLI: a floor folder's traces (or the named ones) -> a magnetic map file."""
    from deeplocnet.sites.apmap_calibration import trace_paths
    from deeplocnet.sites.phone_trace import load_trace

    ap = argparse.ArgumentParser(prog="python -m deeplocnet.sites.magmap", description=__doc__.split("\n")[0])
    ap.add_argument("--floor", required=True, help="floor folder with the traces")
    ap.add_argument("--traces", nargs="*", default=None, help="trace ids to use (default: all)")
    ap.add_argument("--out", required=True, help="magmap.npz to write")
    args = ap.parse_args(argv)
    try:
        paths = trace_paths(args.floor, args.traces)
    except (OSError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    traces = []
    for p in paths:
        try:
            traces.append(load_trace(p))
        except ValueError as exc:
            print(f"skipped {p}: {exc}", file=sys.stderr)
    mm = fit_magmap(traces, source=f"{args.floor}: {len(traces)} traces")
    if mm is None:
        print(f"error: {args.floor}: no magnetometer samples inside any trace's waypoints", file=sys.stderr)
        return 2
    save_magmap(mm, args.out)
    print(f"{args.out}: {mm.shape[0]} x {mm.shape[1]} cells of {mm.cell_m} m from "
          f"{mm.meta['n_samples']} samples of {mm.meta['n_traces']} traces", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
