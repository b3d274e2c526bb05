"""Line-level profile of one filter step (line_profiler, from the ``dev`` extra).

    python -m deeplocnet.bench.profile pf --particles 3000 --aps 20 --dim 2 --mode sc
    python -m deeplocnet.bench.profile fs --steps 300 --min-share 2

Profiles the runtime's hot functions (measurement model, LUT, distances,
weights, resampling) over ``--steps`` steps after 20 warm-up steps, and
prints the lines taking at least ``--min-share`` percent of their
function. For a sampling view of the same loop use py-spy::

    py-spy record -r 500 -o step.svg -- python -m deeplocnet.bench.profile pf --no-lines
"""

from __future__ import annotations

import argparse
import io
import sys
import tempfile
from typing import Any

from deeplocnet.cli_support import guarded


def hot_functions() -> list[Any]:
    from deeplocnet.runtime import _base, classifier, fastslam, measurement, particle_filter, weights

    return [measurement.pair_loglik, classifier.LUTClassifier.p_los, classifier.LUTClassifier._coord,
            _base.FilterBase.update, _base.FilterBase.predict, _base.FilterBase._distances,
            _base.FilterBase._resample, particle_filter.ParticleFilter._measure, fastslam.FastSLAM._measure,
            weights.normalise, weights.systematic_indices]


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
    args = p.parse_args(argv)

    def run() -> int:

        from deeplocnet.bench.context import Context
        from deeplocnet.bench.scenario import make_scenario
        from deeplocnet.bench.suite_filters import make_filter

        ctx = Context(quick=True, threads=1, workdir=tempfile.mkdtemp(prefix="deeplocnet-profile-"))
        sc = make_scenario(args.aps, args.dim)
        f = make_filter(args.kind, sc, args.particles, args.mode, ctx.lut)

        def step(i: int) -> None:
            delta, rssi = sc.step(i)
            f.predict(delta)
            f.update(rssi)

        for i in range(20):
            step(i)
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
        for fn in hot_functions():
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


if __name__ == "__main__":
    sys.exit(main())
