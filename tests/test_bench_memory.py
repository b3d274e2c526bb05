"""Memory budgets, asserted: tracemalloc figures are deterministic, so tests may gate them."""

from __future__ import annotations

from pathlib import Path

import pytest

from deeplocnet.bench import budgets
from deeplocnet.bench.context import Context


@pytest.fixture(scope="module")
def memory_rows(tmp_path_factory: pytest.TempPathFactory) -> list[dict]:
    from deeplocnet.bench import suite_memory

    ctx = Context(quick=True, threads=1, workdir=str(tmp_path_factory.mktemp("bench")), scope="memory",
                  rss=False)
    suite_memory.run(ctx)
    return ctx.rows


def test_memory_budgets_hold(memory_rows: list[dict]) -> None:
    mem = [b for b in budgets.load() if b.kind == "memory"]
    verdicts = budgets.check(memory_rows, mem, "memory")
    bad = [(v.budget.id, v.measured, v.budget.limit) for v in budgets.failures(verdicts)]
    assert not bad, f"memory budgets exceeded or not measured: {bad}"


def test_nbytes_covers_what_construction_allocates(memory_rows: list[dict]) -> None:
    rows = {r["id"]: r for r in memory_rows}
    for cid in ("pf.sc.2d.n3000.m20", "fs.sc.2d.n3000.m20", "fs.sc.3d.n3000.m45"):
        nbytes, peak = rows[f"memory.{cid}.nbytes"]["bytes"], rows[f"memory.{cid}.construct_peak"]["bytes"]
        # the filter's own count hides nothing the constructor allocates (it may count more:
        # the runtime includes the classifier's table, loaded before construction)
        assert peak <= 1.1 * nbytes + 65536, (cid, nbytes, peak)


def test_runtime_needs_less_than_the_reference(memory_rows: list[dict]) -> None:
    rows = {r["id"]: r for r in memory_rows}
    cid = "fs.sc.3d.n3000.m45"
    assert rows[f"memory.{cid}.peak"]["bytes"] < rows[f"memory.ref.{cid}.peak"]["bytes"]


def test_rss_reader() -> None:
    from deeplocnet.bench.suite_memory import rss_bytes

    r = rss_bytes()
    if not Path("/proc/self/statm").exists():
        assert r is None
    else:
        assert r is not None and r > 1 << 20
