"""Import time of the runtime, and the app bridge's cost per line (if the bridge is there).

    run(ctx)    # rows import.runtime, import.numpy, bridge.scan, bridge.motion, bridge.config

Import time is wall time of ``import deeplocnet.runtime`` in a fresh
interpreter (numpy included: a phone app pays for both), median of several
processes started with the same thread settings; ``import.numpy`` alone is
shown for scale. ``peak_rss_mib`` is the child's peak resident set after
the import (Linux ``VmHWM``; 0 elsewhere): the interpreter, numpy and the
runtime, before any filter exists. The bridge rows come from
``deeplocnet.bench.bridge.bench_bridge`` when it exists; any failure there
skips the rows with a note rather than stopping the benchmark.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np

from deeplocnet.bench.context import Context
from deeplocnet.bench.timing import summarise

# VmHWM, not ru_maxrss: Linux carries ru_maxrss across exec, so a child of a big process inherits it
SNIPPET = ("import time; t, c = time.perf_counter_ns(), time.process_time_ns(); import {mod}; "
           "w, u = time.perf_counter_ns() - t, time.process_time_ns() - c\n"
           "try:\n    hwm = next(int(x.split()[1]) for x in open('/proc/self/status')\n"
           "               if x.startswith('VmHWM'))\n"
           "except (OSError, StopIteration):\n    hwm = 0\n"
           "print(w, u, hwm)")
BRIDGE_PARTICLES = 1000


def ids() -> list[str]:
    return ["import.runtime", "import.numpy", "bridge.scan", "bridge.motion", "bridge.config"]


def import_ns(module: str) -> tuple[int, int, int]:
    """Wall and CPU nanoseconds to import ``module`` in a fresh interpreter, and its peak RSS (KiB)."""
    out = subprocess.run([sys.executable, "-c", SNIPPET.format(mod=module)], check=True,
                         capture_output=True, text=True, env=dict(os.environ), timeout=60)
    wall, cpu, rss = out.stdout.strip().splitlines()[-1].split()
    return int(wall), int(cpu), int(rss)


def _imports(ctx: Context) -> None:
    runs = 5 if ctx.quick else 11
    for bench_id, module in (("import.runtime", "deeplocnet.runtime"), ("import.numpy", "numpy")):
        if not ctx.wanted(bench_id):
            continue
        ctx.log(f"{bench_id}: {runs} fresh interpreters")
        import_ns(module)      # warm the file cache
        wall, cpu, rss = zip(*(import_ns(module) for _ in range(runs)), strict=True)
        stats = summarise(list(wall), list(cpu))
        ctx.record(bench_id, group="startup", label=f"import {module} (fresh process)", **stats.as_dict(),
                   peak_rss_mib=float(np.median(rss)) / 1024)


def _bridge(ctx: Context) -> None:
    if not ctx.wanted("bridge.scan"):
        return
    try:
        from deeplocnet.bench.bridge import bench_bridge

        ctx.log(f"bridge: bench_bridge(n_particles={BRIDGE_PARTICLES})")
        res = bench_bridge(n_particles=BRIDGE_PARTICLES, repeats=1 if ctx.quick else 3)
    except Exception as exc:  # another team's code: report, never stop the run
        ctx.record("bridge.scan", group="bridge", label="bridge: one scan line",
                   skipped=f"bench_bridge unavailable ({type(exc).__name__}: {exc})")
        return
    what = f"{res.get('n_particles')} particles x {res.get('n_aps')} APs, {res.get('mode')}"
    ctx.record("bridge.scan", group="bridge", label=f"bridge: one scan line ({what})",
               median_ms=float(res["scan_ms"]), p90_ms=float(res.get("scan_p90_ms", res["scan_ms"])),
               runs=int(res.get("n_scans", 0)))
    ctx.record("bridge.motion", group="bridge", label="bridge: one motion line",
               median_ms=float(res["motion_us"]) / 1e3, runs=int(res.get("n_motion_lines", 0)))
    ctx.record("bridge.config", group="bridge", label="bridge: config line (builds the filter)",
               median_ms=float(res["config_ms"]), runs=1)


def run(ctx: Context) -> None:
    _imports(ctx)
    _bridge(ctx)
