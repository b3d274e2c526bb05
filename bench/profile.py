"""Line-level profile of one filter step (line_profiler, from the ``dev`` extra).

    python -m deeplocnet.bench.profile pf --particles 3000 --aps 20 --dim 2 --mode sc
    python -m deeplocnet.bench.profile fs --steps 300 --min-share 2
    python -m deeplocnet.bench.profile pf --real       # issue 13: pose + floor map + dB likelihood
    python -m deeplocnet.bench.profile pf --real --parts   # CPU medians of the step's parts, no tracing

Profiles the runtime's hot functions (measurement model, LUT, distances,
weights, resampling) over ``--steps`` steps after 20 warm-up steps, and
prints the lines taking at least ``--min-share`` percent of their
function. ``--real`` profiles bench.suite_real's filter instead (the row
``real.<kind>.sc.2d.n3000.m20`` with any ``--particles`` / ``--aps``): the
pose walk, the wall check and the dB likelihood join the hot functions.
``--parts`` (no line_profiler) times the step, predict, update, the
pieces of predict the filter calls (the pose walk and rotation, the clip,
``segment_blocked``, the weighting and resampling after a penalty) and
the pieces of the update (rows ``u: ...``: distances, the dB residual, the
classifier and the rest of ``_p_los``, the dB log-likelihood and its mixture,
the weighting) with the thread's CPU clock, each call wrapped on the instance
(the dB functions on their module), and prints per-step medians; "predict,
rest" is what predict spends outside them (its noise draw, the copies, the
penalty), "u: rest" what the update spends outside its parts (the checks, the
AP gathers, the resampling). The wrappers add about 1 us per call.
For a sampling view of the same loop use py-spy::

    py-spy record -r 500 -o step.svg -- python -m deeplocnet.bench.profile pf --no-lines
"""

from __future__ import annotations

import argparse
import io
import sys
import tempfile
from typing import Any

from deeplocnet.cli_support import guarded


def hot_functions(real: bool = False) -> list[Any]:
    from deeplocnet.runtime import (
        _base,
        classifier,
        db_likelihood,
        fastslam,
        floormap,
        measurement,
        particle_filter,
        weights,
    )

    lut = classifier.LUTClassifier
    base = _base.FilterBase
    fns = [lut.p_los, lut._p_los_rows, lut._fine, base.update, base.predict, base._distances,
           base._resample, weights.normalise, weights.systematic_indices]
    if not real:
        return fns + [measurement.pair_loglik, particle_filter.ParticleFilter._measure,
                      fastslam.FastSLAM._measure]
    return fns + [base._move, base._walls, base._p_los,
                  particle_filter.ParticleFilter._measure_db, fastslam.FastSLAM._measure_db,
                  db_likelihood.residual, db_likelihood.loglik, db_likelihood._mixture,
                  db_likelihood._student_mixture, floormap.FloorMap.segment_blocked, floormap.FloorMap._walk]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m deeplocnet.bench.profile",
                                description=__doc__.splitlines()[0])
    p.add_argument("kind", choices=("pf", "fs"))
    p.add_argument("--particles", type=int, default=3000)
    p.add_argument("--aps", type=int, default=20)
    p.add_argument("--dim", type=int, choices=(2, 3), default=2)
    p.add_argument("--mode", choices=("nc", "hc", "sc"), default="sc")
    p.add_argument("--steps", type=int, default=500)
    p.add_argument("--min-share", type=float, default=3.0, help="hide lines below this %% of their function")
    p.add_argument("--no-lines", action="store_true", help="just run the loop (for py-spy)")
    p.add_argument("--real", action="store_true",
                   help="the issue-13 filter of bench.suite_real (pose + floor map + dB likelihood, 2D sc)")
    p.add_argument("--parts", action="store_true",
                   help="CPU medians per step of the step's parts instead of a line profile")
    args = p.parse_args(argv)

    def run() -> int:

        from deeplocnet.bench.context import Context
        from deeplocnet.bench.scenario import make_scenario
        from deeplocnet.bench.suite_filters import make_filter

        ctx = Context(quick=True, threads=1, workdir=tempfile.mkdtemp(prefix="deeplocnet-profile-"))
        if args.real and (args.dim, args.mode) != (2, "sc"):
            raise ValueError(f"--real is the 2D sc filter, got --dim {args.dim} --mode {args.mode}")
        sc = make_scenario(args.aps, args.dim)
        if args.real:
            from deeplocnet.bench.suite_real import floor_map, make_real_filter

            f = make_real_filter(args.kind, sc, args.particles, args.mode, ctx.lut, floor_map())
        else:
            f = make_filter(args.kind, sc, args.particles, args.mode, ctx.lut)

        def step(i: int) -> None:
            delta, rssi = sc.step(i)
            f.predict(delta)
            f.update(rssi)

        for i in range(20):
            step(i)
        if args.parts:
            print(parts_table(f, sc, args.steps))
            return 0
        if args.no_lines:
            for i in range(args.steps):
                step(i)
            return 0
        try:
            from line_profiler import LineProfiler
        except ImportError:
            print("line_profiler is not installed: pip install -e '.[dev]'", file=sys.stderr)
            return 2
        lp = LineProfiler()
        for fn in hot_functions(args.real):
            lp.add_function(fn)
        lp.enable_by_count()
        for i in range(args.steps):
            step(i)
        lp.disable_by_count()
        buf = io.StringIO()
        lp.print_stats(stream=buf, output_unit=1e-6, stripzeros=True)
        for line in buf.getvalue().splitlines():
            cols = line.split()
            if cols[:1] and cols[0].isdigit():          # a source line: keep hit lines above the share
                hit = len(cols) > 5 and cols[1].isdigit()
                if hit and float(cols[4]) >= args.min_share:
                    print(line[:160])
            elif line.startswith(("Total time", "Function")):
                print(line)
        return 0

    return guarded(p.prog, run)


def parts_table(f: Any, sc: Any, steps: int, start: int = 20) -> str:
    """Per-step CPU medians (ms) of ``f``'s step parts over scenario steps ``start ..``."""
    import time

    import numpy as np

    from deeplocnet.runtime import db_likelihood

    clock = time.thread_time_ns
    spent: dict[str, int] = {}

    def wrap(obj: Any, name: str, label: str) -> Any:
        fn = getattr(obj, name)

        def timed(*a: Any, **k: Any) -> Any:
            t0 = clock()
            try:
                return fn(*a, **k)
            finally:
                spent[label] = spent.get(label, 0) + clock() - t0
        setattr(obj, name, timed)
        return fn

    inner = [("_clip", "clip + float32 mirror"), ("_penalise_weights", "soft penalty on the weights"),
             ("_renormalise", "renormalise (after a hard penalty)"),
             ("_settle", "resample check (after a penalty)")]
    if f._pose is not None:
        wrap(f._pose, "walk", "pose walk (draws, trig)")
        wrap(f._pose, "rotate_into", "pose rotation")
    if f.floor_map is not None:
        wrap(f.floor_map, "segment_blocked", "segment_blocked")
    # the update's parts: wrapped for the whole run (predict calls none of them), the dB
    # likelihood's module functions on the module (the filters call them through it)
    upd = [(f, "_distances", "u: distances"), (f, "_weigh", "u: weigh + normalise")]
    if f.db is not None:
        upd += [(db_likelihood, "residual", "u: residual"), (db_likelihood, "loglik", "u: loglik (all)"),
                (db_likelihood, "_mixture", "u: loglik: mixture"), (f, "_p_los", "u: p_los (all)")]
    if f.classifier is not None and f.mode != "nc":
        upd.append((f.classifier, "p_los", "u: p_los: classifier"))
    restore = [(obj, name, wrap(obj, name, label)) for obj, name, label in upd]
    upd_labels = {label for *_, label in upd}
    rows: dict[str, list[int]] = {}
    try:
        for i in range(start, start + steps):
            delta, rssi = sc.step(i)
            spent.clear()
            for name, label in inner:      # inside predict only: update calls them too
                wrap(f, name, label)
            t0 = clock()
            f.predict(delta)
            t1 = clock()
            for name, _ in inner:
                delattr(f, name)
            f.update(rssi)
            t2 = clock()
            in_predict = sum(ns for label, ns in spent.items() if label not in upd_labels)
            top = [label for label in ("u: distances", "u: residual", "u: p_los (all)", "u: loglik (all)",
                                       "u: weigh + normalise") if label in spent]
            in_update = sum(spent[label] for label in top)
            for label, ns in [("step", t2 - t0), ("predict", t1 - t0), ("update", t2 - t1),
                              *spent.items(), ("predict, rest", t1 - t0 - in_predict),
                              ("u: rest (checks, settle, ...)", t2 - t1 - in_update)]:
                rows.setdefault(label, []).append(ns)
    finally:
        for obj, name, fn in restore:
            if obj is f or obj is f.classifier:
                delattr(obj, name)
            else:
                setattr(obj, name, fn)
    order = sorted(rows, key=lambda label: label.startswith("u: "))   # predict's parts first
    lines = [f"{'part':34s} {'median ms':>10s} {'mean ms':>9s} {'calls':>6s}"]
    for label in order:       # ns per step
        times = rows[label]
        ms = np.median(times) / 1e6, np.mean(times) / 1e6
        lines.append(f"{label:34s} {ms[0]:10.3f} {ms[1]:9.3f} {len(times):6d}")
    lines.append(f"({steps} steps after {start}; medians and means over the steps that call the part; "
                 "'u:' rows split the update, '(all)' includes the rows below it)")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
