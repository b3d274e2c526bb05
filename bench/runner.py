"""Run the suites and assemble the report (the object ``--json`` prints).

    report = run_all(quick=True, threads=1, scope="memory", only=())
    report["results"]     # rows, see context.py
    report["headline"]    # the numbers docs/BENCHMARKS.md quotes, with the ratios
    report["classifier"]  # where network D and the LUT came from (None if no suite needed one)

Order matters a little: memory first (fresh heap, for the resident-set
figure), then the classifiers (the paper's per-pair cost feeds the filter
rows), the filters, and start-up. ``catalogue()`` lists every benchmark id a
full run can produce, without running anything (the budget tests use it).
"""

from __future__ import annotations

import datetime as dt
import os
import platform
import sys
import tempfile
import time
from typing import Any

from deeplocnet.bench import suite_classifier, suite_filters, suite_memory, suite_real, suite_startup
from deeplocnet.bench.context import Context
from deeplocnet.bench.models import n_parameters

SCHEMA = "deeplocnet-bench/1"
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "VECLIB_MAXIMUM_THREADS",
               "NUMEXPR_NUM_THREADS")
HEADLINE = {
    "pf_step_ms": ("pf.sc.2d.n3000.m20", "median_ms"),
    "pf_step_cpu_ms": ("pf.sc.2d.n3000.m20", "cpu_median_ms"),
    "fs_step_ms": ("fs.sc.2d.n3000.m20", "median_ms"),
    "fs_step_cpu_ms": ("fs.sc.2d.n3000.m20", "cpu_median_ms"),
    "pf_x_ref": ("pf.sc.2d.n3000.m20", "x_ref"),
    "fs_x_ref": ("fs.sc.2d.n3000.m20", "x_ref"),
    "pf_x_paper": ("pf.sc.2d.n3000.m20", "x_paper"),
    "fs_x_paper": ("fs.sc.2d.n3000.m20", "x_paper"),
    "paper_step_ms": ("pf.sc.2d.n3000.m20", "paper_ms"),
    "lut_60k_ms": ("classifier.lut.b60000", "median_ms"),
    "lut_60k_cpu_ms": ("classifier.lut.b60000", "cpu_median_ms"),
    "lut_rows_60k_cpu_ms": ("classifier.lut_rows.b60000", "cpu_median_ms"),
    "mlp_60k_ms": ("classifier.mlp.b60000", "median_ms"),
    "import_ms": ("import.runtime", "median_ms"),
    "fs_3d_45_construct_mib": ("memory.fs.sc.3d.n3000.m45.construct_peak", "value"),
    "fs_3d_45_nbytes_mib": ("memory.fs.sc.3d.n3000.m45.nbytes", "value"),
    "fs_3d_45_ref_construct_mib": ("memory.ref.fs.sc.3d.n3000.m45.construct_peak", "value"),
}


def catalogue() -> list[str]:
    """Every benchmark id a full (or quick) run can produce."""
    ids = suite_classifier.ids() + suite_filters.ids(False) + suite_filters.ids(True)
    ids += suite_memory.ids(False) + suite_startup.ids() + suite_real.ids()
    return sorted(set(ids))


def machine() -> dict[str, Any]:
    """What the numbers were measured on (and how busy it was)."""
    import numpy as np

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            cpu = next((ln.split(":", 1)[1].strip() for ln in fh if ln.startswith("model name")), cpu)
    except OSError:
        pass
    affinity = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    blas = "?"
    try:
        cfg = np.show_config(mode="dicts")
        blas = str(cfg["Build Dependencies"]["blas"].get("name", "?"))
    except Exception:  # older numpy: no dict mode; not worth failing for
        pass
    return {
        "cpu": cpu, "cores": os.cpu_count(), "usable_cores": affinity, "platform": platform.platform(),
        "python": platform.python_version(), "numpy": np.__version__, "blas": blas,
        "loadavg_start": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
        "env": {k: os.environ[k] for k in (*THREAD_VARS, "OPENBLAS_CORETYPE") if k in os.environ},
    }


def revision() -> dict[str, Any]:
    """The checkout measured: HEAD and whether runtime/ has uncommitted changes (None outside git)."""
    import subprocess
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, check=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--", "runtime"],
                               capture_output=True, text=True, check=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return {"head": None, "runtime_dirty": None}
    return {"head": head, "runtime_dirty": bool(dirty)}


def run_all(*, quick: bool, threads: int, scope: str = "all", only: tuple[str, ...] = ()) -> dict[str, Any]:
    start = time.perf_counter()
    started = dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds")
    info = machine()
    with tempfile.TemporaryDirectory(prefix="deeplocnet-bench-") as tmp:
        ctx = Context(quick=quick, threads=threads, workdir=tmp, only=only, scope=scope)
        for suite in (suite_memory, suite_classifier, suite_filters, suite_real, suite_startup):
            suite.run(ctx)
        classifier: dict[str, Any] | None = None
        if "files" in ctx.__dict__:          # built only if a suite needed a classifier
            layers = ctx.files.arrays["meta"].get("layers", [])
            classifier = {"origin": ctx.files.origin, "layers": layers,
                          "parameters": n_parameters(layers) if layers else None,
                          "lut_nodes": list(ctx.lut.table.shape)}
    info["loadavg_end"] = list(os.getloadavg()) if hasattr(os, "getloadavg") else None
    by_id = {r["id"]: r for r in ctx.rows}
    headline: dict[str, Any] = {k: by_id.get(i, {}).get(f) for k, (i, f) in HEADLINE.items()}
    # the paper's network batched over a whole step (60,000 pairs = 3000 x 20): the cheapest
    # single-threaded backend, in CPU time like the filter rows
    batched = [(by_id[f"classifier.{b}.b60000"]["cpu_median_ms"], b) for b in ("mlp", "ort1", "torch")
               if "cpu_median_ms" in by_id.get(f"classifier.{b}.b60000", {})]
    best = min(batched) if batched and threads == 1 else (None, None)
    headline["paper_batched_cpu_ms"], headline["paper_batched_backend"] = best
    for kind in ("pf", "fs"):
        step, paper = headline[f"{kind}_step_cpu_ms"], headline["paper_batched_cpu_ms"]
        headline[f"{kind}_x_paper_batched"] = paper / step if step and paper else None
    notes = [
        "timings: median and p90 of single runs after warm-up, wall time and the calling thread's CPU "
        "time; the machine is shared (preemption inflates wall time), so budgets and ratios use CPU "
        "time, and the ratios against the same-run baselines (x_ref, x_paper) are the robust figures",
        "x_paper: the paper's design, network D called once per particle-AP pair, extrapolated from "
        "a timed sample of calls (paper.pair_call x N x M); a lower bound, filter arithmetic excluded",
        "filter steps: every AP heard in every scan (worst case), LUT classifier, resampling included",
        *ctx.notes,
    ]
    if scope == "memory":
        notes.append("--check memory: timing limited to a small sample (" + ", ".join(
            r["id"] for r in ctx.rows if "median_ms" in r) + ")")
    skipped = [f"{r['id']}: {r['skipped']}" for r in ctx.rows if "skipped" in r]
    return {
        "schema": SCHEMA, "quick": quick, "threads": threads, "scope": scope, "only": list(only),
        "started_utc": started, "seconds": round(time.perf_counter() - start, 2),
        "argv": sys.argv[1:], "machine": info, "revision": revision(),
        "classifier": classifier,
        "results": ctx.rows, "headline": headline, "notes": notes, "skipped": skipped,
    }
