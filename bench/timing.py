"""Repeated timing after warm-up: medians and p90, never a single run.

    plan = Plan(warmup=3, min_runs=10, max_runs=200, min_time=0.3, max_time=2.0)
    stats = time_calls(fn, plan)          # Stats(median_ms=..., p90_ms=..., runs=...)
    stats = time_steps(step, n_steps, plan)   # fn(i) for a stream of distinct inputs

Each run is timed on its own with ``perf_counter_ns`` (no averaging over a
loop, so p90 shows the slow steps: resampling, a scheduler hiccup). Runs
stop once both ``min_runs`` and ``min_time`` are reached, or at
``max_runs`` / ``max_time``, whichever comes first. The garbage collector is
disabled while timing, as a phone app's hot loop would be unaffected by it.
"""

from __future__ import annotations

import gc
import time
from collections.abc import Callable
from dataclasses import dataclass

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

    def as_dict(self) -> dict[str, float | int]:
        return {"median_ms": self.median_ms, "p90_ms": self.p90_ms, "min_ms": self.min_ms, "runs": self.runs}


def summarise(samples_ns: list[int]) -> Stats:
    a = np.asarray(samples_ns, dtype=np.float64) / 1e6
    return Stats(float(np.median(a)), float(np.percentile(a, 90)), float(a.min()), int(a.size))


def time_steps(fn: Callable[[int], object], plan: Plan) -> Stats:
    """Time ``fn(i)`` for i = 0, 1, ...; the first ``plan.warmup`` calls are not counted."""
    for i in range(plan.warmup):
        fn(i)
    samples: list[int] = []
    spent = 0
    enabled = gc.isenabled()
    gc.disable()
    try:
        i = plan.warmup
        while len(samples) < plan.max_runs and spent < plan.max_time * 1e9:
            t0 = time.perf_counter_ns()
            fn(i)
            dt = time.perf_counter_ns() - t0
            samples.append(dt)
            spent += dt
            i += 1
            if len(samples) >= plan.min_runs and spent >= plan.min_time * 1e9:
                break
    finally:
        if enabled:
            gc.enable()
    return summarise(samples)


def time_calls(fn: Callable[[], object], plan: Plan) -> Stats:
    """Time ``fn()`` repeatedly (same input each run)."""
    return time_steps(lambda _i: fn(), plan)
