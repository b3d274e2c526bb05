"""bench/budgets.toml: it parses, names real benchmarks, and check() says what it should."""

from __future__ import annotations

from pathlib import Path

import pytest

from deeplocnet.bench import budgets
from deeplocnet.bench.context import SAMPLE_IDS
from deeplocnet.bench.runner import catalogue
from deeplocnet.bench.suite_filters import ids as filter_ids
from deeplocnet.bench.suite_memory import ids as memory_ids


def test_budget_file_parses_and_is_valid() -> None:
    loaded = budgets.load()
    assert loaded, "no budgets"
    assert {b.kind for b in loaded} == {"timing", "memory"}
    assert len({(b.id, b.metric) for b in loaded}) == len(loaded), "duplicate budget"
    for b in loaded:
        assert b.why, f"{b.id}: say why the budget exists"
        assert b.margin == 0.0 if b.kind == "memory" else b.margin > 0


def test_issue_targets_are_budgeted() -> None:
    limits = {b.id: b.max for b in budgets.load()}
    assert limits["pf.sc.2d.n3000.m20"] == 2.0
    assert limits["fs.sc.2d.n3000.m20"] == 10.0
    assert limits["classifier.lut.b60000"] == 1.0
    assert limits["memory.fs.sc.3d.n3000.m45.construct_peak"] <= 24.0    # issue 7's target, tightened since
    assert limits["memory.classifier.lut.held"] == 4.0                    # issue 17
    assert limits["memory.classifier.lut.load_peak"] == 8.0
    assert limits["memory.fs.sc.3d.n3000.m45.footprint"] == 16.0
    assert limits["import.runtime"] == 150.0


def test_every_budget_names_a_benchmark_that_exists() -> None:
    known = set(catalogue())
    for b in budgets.load():
        assert b.id in known, f"budget {b.id} names no benchmark"


def test_ci_run_measures_every_gated_budget() -> None:
    # `bench --quick --check memory` must measure every memory budget, and the
    # timing sample must cover the timing budgets (so --quick --check can gate them)
    quick = set(memory_ids(quick=True)) | set(filter_ids(quick=True))
    for b in budgets.load():
        if b.kind == "memory":
            assert b.id in quick, b.id
        else:
            assert b.id in SAMPLE_IDS, b.id


def _one(kind: str, metric: str) -> list[budgets.Budget]:
    return [budgets.Budget(id="x", metric=metric, max=2.0, margin=0.5, kind=kind, why="t")]


@pytest.mark.parametrize(("value", "status"), [(1.0, "ok"), (2.0, "ok"), (2.9, "over"), (3.1, "fail")])
def test_check_applies_the_margin(value: float, status: str) -> None:
    (v,) = budgets.check([{"id": "x", "median_ms": value}], _one("timing", "median_ms"), "all")
    assert v.status == status and v.gating
    assert bool(budgets.failures([v])) == (status == "fail")


def test_check_scope_and_missing() -> None:
    timing = _one("timing", "median_ms")
    (v,) = budgets.check([{"id": "x", "median_ms": 10.0}], timing, "memory")
    assert v.status == "fail" and not v.gating and not budgets.failures([v])
    (v,) = budgets.check([], timing, "timing")
    assert v.status == "missing" and budgets.failures([v])
    (v,) = budgets.check([{"id": "x", "skipped": "no torch"}], _one("memory", "value"), "memory")
    assert v.status == "missing" and budgets.failures([v])


@pytest.mark.parametrize("entry", [
    'id = "x"\nmetric = "value"\nmax = 1.0\nmargin = 0.0\nkind = "speed"',
    'id = "x"\nmetric = "median_ms"\nmax = 1.0\nmargin = 0.0\nkind = "memory"',
    'id = "x"\nmetric = "value"\nmax = -1.0\nmargin = 0.0\nkind = "memory"',
    'id = "x"\nmetric = "value"\nmax = 1.0\nkind = "memory"',
])
def test_bad_budget_entries_are_refused(tmp_path: Path, entry: str) -> None:
    path = tmp_path / "b.toml"
    path.write_text(f"schema = 1\n[[budget]]\n{entry}\n", encoding="utf-8")
    with pytest.raises(ValueError, match="budget"):
        budgets.load(path)
