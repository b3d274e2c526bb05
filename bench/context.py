"""What every suite gets: the options, the timing plan, the classifiers, a log.

    ctx = Context(quick=True, threads=1, only=(), scope="all", workdir=tmp)
    ctx.wanted("pf.sc.2d.n3000.m20")       # honours --only and --check memory
    ctx.record(id, group=..., label=..., **fields)   # appends one result row

A result row is a dict with ``id``, ``group`` and ``label``; timings add
``median_ms``, ``p90_ms``, ``min_ms`` (wall), ``cpu_median_ms``,
``cpu_p90_ms`` (the calling thread's CPU time) and ``runs``; other
measurements add ``value`` and ``unit``. Rows that could not run carry
``skipped`` (the reason). Ids: ``classifier.<backend>.b<batch>``,
``<pf|fs>.<mode>.<2|3>d.n<N>.m<M>`` and ``ref.`` + the same,
``memory.<filter id>.<metric>``, ``import.<runtime|numpy>``, ``bridge.*``.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

from deeplocnet.bench.models import ClassifierFiles, classifier_files
from deeplocnet.bench.timing import Plan

# in `--check memory` runs, these timing rows are still measured (a small sample)
SAMPLE_IDS = ("pf.sc.2d.n3000.m20", "fs.sc.2d.n3000.m20", "ref.pf.sc.2d.n3000.m20",
              "ref.fs.sc.2d.n3000.m20", "classifier.lut.b60000", "import.runtime",
              "real.pf.sc.2d.n3000.m20")


@dataclass
class Context:
    quick: bool
    threads: int
    workdir: str
    only: tuple[str, ...] = ()
    scope: str = "all"                       # "all", "timing" or "memory" (what --check gates)
    rss: bool = True                         # measure resident-set growth (1000 steps, slow-ish)
    rows: list[dict[str, Any]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    _t0: float = field(default_factory=time.perf_counter)

    @property
    def plan(self) -> Plan:
        base = Plan(warmup=5, min_runs=30, max_runs=400, min_time=0.5, max_time=3.0)
        return base.scaled(0.3) if self.quick else base

    def wanted(self, bench_id: str, kind: str = "timing") -> bool:
        """Is ``bench_id`` to be measured? (``kind`` "memory" rows always are under --check memory)."""
        if self.only and not any(bench_id.startswith(p) for p in self.only):
            return False
        if self.scope == "memory" and kind == "timing":
            return bench_id in SAMPLE_IDS
        return True

    def record(self, bench_id: str, *, group: str, label: str, **fields: Any) -> dict[str, Any]:
        row = {"id": bench_id, "group": group, "label": label, **fields}
        self.rows.append(row)
        return row

    def row(self, bench_id: str) -> dict[str, Any] | None:
        return next((r for r in self.rows if r["id"] == bench_id), None)

    def log(self, msg: str) -> None:
        print(f"[bench {time.perf_counter() - self._t0:6.1f} s] {msg}", file=sys.stderr, flush=True)

    @cached_property
    def files(self) -> ClassifierFiles:
        self.log("preparing classifier files")
        return classifier_files(self.workdir)

    @cached_property
    def lut(self) -> Any:
        from deeplocnet.runtime import Classifier

        return Classifier.load(self.files.lut)

    @cached_property
    def mlp(self) -> Any:
        from deeplocnet.runtime import Classifier

        return Classifier.load(self.files.model)
