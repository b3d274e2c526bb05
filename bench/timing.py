"""Repeated timing after warm-up: medians and p90, in wall time and in CPU time.

    plan = Plan(warmup=3, min_runs=10, max_runs=200, min_time=0.3, max_time=2.0)
    stats = time_calls(fn, plan)          # Stats(median_ms=..., p90_ms=..., cpu_median_ms=...)
    stats = time_steps(step, plan)        # step(i) for a stream of distinct inputs
    both = time_interleaved({"runtime": a, "reference": b}, {"runtime": plan, "reference": plan})

Each run is timed on its own (no averaging over a loop, so p90 shows the
slow steps: resampling, a scheduler hiccup), twice: wall time
(``perf_counter_ns``, what a caller waits) and the calling thread's CPU time
(``thread_time_ns``, what the step costs on a core of its own). On a shared
machine a job longer than a scheduler slice is often preempted, which
inflates wall medians but not CPU time; with one thread (``--threads 1``)
all the arithmetic runs in the calling thread, so CPU time is the figure
budgets and ratios use. Runs stop once both ``min_runs`` and ``min_time``
are reached, or at ``max_runs`` / ``max_time``. The garbage collector is
disabled while timing, as a phone app's hot loop would not be interrupted
by it.

``time_interleaved`` alternates short blocks of each function until every
plan is met, so a change in the machine's load hits the runtime and its
baseline alike and their ratio holds. The first call of each block is not
counted: it re-warms the caches the other function evicted, as the
sequential timings' warm-up does.
"""

from __future__ import annotations

import gc
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Plan:
    warmup: int = 3
    min_runs: int = 10
    max_runs: int = 200
    min_time: float = 0.3      # seconds of timed runs wanted
    max_time: float = 3.0      # seconds of timed runs allowed

    def scaled(self, factor: float) -> Plan:
        """Same plan with run counts and times scaled (quick mode)."""
        return Plan(
            warmup=max(1, round(self.warmup * factor)), min_runs=max(3, round(self.min_runs * factor)),
            max_runs=max(3, round(self.max_runs * factor)), min_time=self.min_time * factor,
            max_time=self.max_time * factor,
        )


@dataclass(frozen=True)
class Stats:
    median_ms: float
    p90_ms: float
    min_ms: float
    runs: int
    cpu_median_ms: float
    cpu_p90_ms: float

    def as_dict(self) -> dict[str, float | int]:
        return {"median_ms": self.median_ms, "p90_ms": self.p90_ms, "min_ms": self.min_ms, "runs": self.runs,
                "cpu_median_ms": self.cpu_median_ms, "cpu_p90_ms": self.cpu_p90_ms}


@dataclass
class Samples:
    wall: list[int] = field(default_factory=list)
    cpu: list[int] = field(default_factory=list)

    def run(self, fn: Callable[[int], object], i: int, keep: bool = True) -> int:
        c0, t0 = time.thread_time_ns(), time.perf_counter_ns()
        fn(i)
        dt, dc = time.perf_counter_ns() - t0, time.thread_time_ns() - c0
        if keep:
            self.wall.append(dt)
            self.cpu.append(dc)
        return dt

    def stats(self) -> Stats:
        return summarise(self.wall, self.cpu)


def summarise(wall_ns: list[int], cpu_ns: list[int] | None = None) -> Stats:
    a = np.asarray(wall_ns, dtype=np.float64) / 1e6
    c = a if cpu_ns is None else np.asarray(cpu_ns, dtype=np.float64) / 1e6
    return Stats(float(np.median(a)), float(np.percentile(a, 90)), float(a.min()), int(a.size),
                 float(np.median(c)), float(np.percentile(c, 90)))


def _done(plan: Plan, s: Samples, spent: int) -> bool:
    n, limit = len(s.wall), plan.max_time * 1e9
    return n >= plan.max_runs or spent >= limit or (n >= plan.min_runs and spent >= plan.min_time * 1e9)


def time_interleaved(fns: Mapping[str, Callable[[int], object]], plans: Mapping[str, Plan], block: int = 4,
                     ) -> dict[str, Stats]:
    """Blocks of ``block`` calls of each ``fns[name](i)`` in turn, each until ``plans[name]`` is met."""
    for name, fn in fns.items():
        for i in range(plans[name].warmup):
            fn(i)
    samples = {k: Samples() for k in fns}
    spent = dict.fromkeys(fns, 0)
    counter = {k: plans[k].warmup for k in fns}
    enabled = gc.isenabled()
    gc.disable()
    try:
        while not all(_done(plans[k], samples[k], spent[k]) for k in fns):
            for name, fn in fns.items():
                if _done(plans[name], samples[name], spent[name]):
                    continue
                n_block = block + 1 if len(fns) > 1 else 1
                for j in range(n_block):
                    keep = j > 0 or n_block == 1
                    dt = samples[name].run(fn, counter[name], keep)
                    counter[name] += 1
                    spent[name] += dt if keep else 0
    finally:
        if enabled:
            gc.enable()
    return {k: v.stats() for k, v in samples.items()}


def time_steps(fn: Callable[[int], object], plan: Plan) -> Stats:
    """Time ``fn(i)`` for i = 0, 1, ...; the first ``plan.warmup`` calls are not counted."""
    return time_interleaved({"fn": fn}, {"fn": plan})["fn"]


def time_calls(fn: Callable[[], object], plan: Plan) -> Stats:
    """Time ``fn()`` repeatedly (same input each run)."""
    return time_steps(lambda _i: fn(), plan)
