"""Memory: state size, construction peak, per-step allocations, resident-set growth.

    run(ctx)    # rows memory.<filter id>.<metric>, value in MiB

Per configuration (ids as in suite_filters, e.g. ``fs.sc.3d.n3000.m45``):

- ``nbytes``: the filter's own count of its state and work buffers;
- ``construct_peak``: tracemalloc peak while the constructor runs;
- ``working_set``: traced bytes still held after construction and one step
  (adds what the first step allocates for good: the LUT's work buffers);
- ``step_peak``: the most a steady-state step allocates on top of that
  (temporaries), max over 20 steps;
- ``step_growth``: traced bytes gained over 50 steady-state steps (a leak
  shows here);
- ``peak``: tracemalloc peak from construction through 20 steps: the most
  the filter ever needs (the one figure comparable with the reference,
  which allocates its temporaries afresh every step; 5 steps for it);
- ``lut_table``: what the LUT holds once loaded (its table, as stored: uint16
  for the shipped file, and its axes' lookup arrays), loaded before the filter
  is built (so in none of the above; the runtime's ``nbytes`` does count it);
- ``footprint``: ``peak`` + ``lut_table``, what a phone holds for one filter
  and its classifier;
- ``rss_growth``: resident-set growth over 1000 steps, without tracemalloc
  (the operating system's view; not deterministic, never gated by
  ``--check memory``); only for the RSS_CONFIGS (1000 steps of 10,000
  particles x 45 APs would take minutes).

Also ``memory.classifier.lut.held`` (traced bytes ``Classifier.load`` of the
LUT in use leaves held) and ``memory.classifier.lut.load_peak`` (its traced
peak while loading: the decompressed table and its dr-major copy).

numpy reports its buffers to tracemalloc, so all but ``rss_growth`` are
deterministic for a given numpy. Each configuration gets a freshly loaded
LUT so no earlier benchmark's buffers are counted or hidden.
"""

from __future__ import annotations

import os
import tracemalloc
from typing import Any

from deeplocnet.bench.context import Context
from deeplocnet.bench.scenario import make_scenario
from deeplocnet.bench.suite_filters import config_id, make_filter, make_reference

MIB = 2.0**20
METRICS = ("nbytes", "construct_peak", "working_set", "step_peak", "step_growth", "peak", "lut_table",
           "footprint", "rss_growth")
QUICK = [("fs", 3000, 45, 3, "sc"), ("pf", 3000, 20, 2, "sc"), ("fs", 3000, 20, 2, "sc")]
FULL = QUICK + [("pf", 10_000, 45, 3, "sc"), ("fs", 10_000, 45, 3, "sc")]
REF_METRICS = ("nbytes", "construct_peak", "peak")
CLASSIFIER_METRICS = ("held", "load_peak")
RSS_STEPS = 1000
REF_STEPS = 5
GROWTH_STEPS = 50
RSS_CONFIGS = ("pf.sc.2d.n3000.m20", "fs.sc.2d.n3000.m20")   # 1000 steps each: these two only


def configs(quick: bool) -> list[tuple[str, int, int, int, str]]:
    return QUICK if quick else FULL


def ids(quick: bool = False) -> list[str]:
    out = [f"memory.{config_id(*c)}.{m}" for c in configs(quick) for m in METRICS]
    out += [f"memory.classifier.lut.{m}" for m in CLASSIFIER_METRICS]
    return out + [f"memory.ref.{config_id(*configs(quick)[0])}.{m}" for m in REF_METRICS]


def rss_bytes() -> int | None:
    """Current resident set size (Linux /proc), or None where unavailable."""
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return None


def _fresh_lut(ctx: Context) -> Any:
    from deeplocnet.runtime import Classifier

    return Classifier.load(ctx.files.lut)


def _traced(kind: str, n: int, m: int, dim: int, mode: str, ctx: Context) -> dict[str, float]:
    sc = make_scenario(m, dim)
    lut = _fresh_lut(ctx)
    lut_held = lut.nbytes          # nothing reserved yet: the table and its axes
    out: dict[str, float] = {}

    def step(f: Any, i: int) -> None:
        delta, rssi = sc.step(i)
        f.predict(delta)
        f.update(rssi)

    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        tracemalloc.reset_peak()
        f = make_filter(kind, sc, n, mode, lut)
        out["construct_peak"] = tracemalloc.get_traced_memory()[1] - base
        out["nbytes"] = float(f.nbytes)
        step(f, 0)
        out["working_set"] = tracemalloc.get_traced_memory()[0] - base
        overall = tracemalloc.get_traced_memory()[1]
        peak = 0
        for i in range(1, 21):
            now = tracemalloc.get_traced_memory()[0]
            tracemalloc.reset_peak()
            step(f, i)
            top = tracemalloc.get_traced_memory()[1]
            overall, peak = max(overall, top), max(peak, top - now)
        out["step_peak"] = peak
        out["peak"] = overall - base
        out["lut_table"] = float(lut_held)
        out["footprint"] = out["peak"] + out["lut_table"]
        before = tracemalloc.get_traced_memory()[0]
        for i in range(21, 21 + GROWTH_STEPS):
            step(f, i)
        out["step_growth"] = tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()
    cid = config_id(kind, n, m, dim, mode)
    if ctx.rss and cid in RSS_CONFIGS and ctx.wanted(f"memory.{cid}.rss_growth", kind="rss"):
        for i in range(10):
            step(f, i)
        r0 = rss_bytes()
        for i in range(RSS_STEPS):
            step(f, i)
        r1 = rss_bytes()
        if r0 is not None and r1 is not None:
            out["rss_growth"] = r1 - r0
    return out


def _reference(kind: str, n: int, m: int, dim: int, mode: str, ctx: Context) -> dict[str, float]:
    sc = make_scenario(m, dim)
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        tracemalloc.reset_peak()
        f = make_reference(kind, sc, n, mode, _fresh_lut(ctx))
        construct = tracemalloc.get_traced_memory()[1] - base
        for i in range(REF_STEPS):          # its temporaries are the same every step
            delta, rssi = sc.step(i)
            f.predict(delta)
            f.update(rssi)
        peak = tracemalloc.get_traced_memory()[1] - base
    finally:
        tracemalloc.stop()
    return {"nbytes": float(f.nbytes), "construct_peak": float(construct), "peak": float(peak)}


def classifier_memory(ctx: Context) -> dict[str, float]:
    """Traced bytes held after loading the LUT in use, and the load's traced peak (the second
    load: the first one's imports and interpreter caches are not the classifier's)."""
    _fresh_lut(ctx)
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        tracemalloc.reset_peak()
        lut = _fresh_lut(ctx)
        held, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    del lut
    return {"held": float(held - base), "load_peak": float(peak - base)}


def run(ctx: Context) -> None:
    if any(ctx.wanted(f"memory.classifier.lut.{m}", kind="memory") for m in CLASSIFIER_METRICS):
        ctx.log("memory classifier")
        for metric, v in classifier_memory(ctx).items():
            if ctx.wanted(f"memory.classifier.lut.{metric}", kind="memory"):
                ctx.record(f"memory.classifier.lut.{metric}", group="memory",
                           label=f"LUT classifier {metric}", value=v / MIB, unit="MiB", bytes=int(v),
                           deterministic=True)
    todo = configs(ctx.quick)
    for c in todo:
        cid = config_id(*c)
        if not any(ctx.wanted(f"memory.{cid}.{m}", kind="memory") for m in METRICS):
            continue
        ctx.log(f"memory {cid}")
        try:
            values = _traced(*c, ctx)
        except Exception as exc:  # a runtime bug: the budgets on these rows then report "missing"
            ctx.record(f"memory.{cid}", group="memory", label=cid,
                       skipped=f"raised {type(exc).__name__}: {exc}")
            continue
        for metric in METRICS:
            if metric in values and ctx.wanted(f"memory.{cid}.{metric}", kind="memory"):
                ctx.record(f"memory.{cid}.{metric}", group="memory", label=f"{cid} {metric}",
                           value=values[metric] / MIB, unit="MiB", bytes=int(values[metric]),
                           deterministic=metric != "rss_growth",
                           **({"steps": RSS_STEPS} if metric == "rss_growth" else {}))
    cid = config_id(*todo[0])
    if ctx.wanted(f"memory.ref.{cid}.nbytes", kind="memory"):
        ctx.log(f"memory ref.{cid}")
        values = _reference(*todo[0], ctx)
        for metric, v in values.items():
            row = ctx.record(f"memory.ref.{cid}.{metric}", group="memory", label=f"reference {cid} {metric}",
                             value=v / MIB, unit="MiB", bytes=int(v), deterministic=True)
            mine = ctx.row(f"memory.{cid}.{metric}")
            if mine is not None and mine["bytes"] > 0:
                row["x_runtime"] = v / mine["bytes"]
