"""`deeplocnet bench --quick --json`: the report's schema, on a small subset of ids."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from deeplocnet import cli
from deeplocnet.bench.report import table
from deeplocnet.bench.runner import HEADLINE, SCHEMA, catalogue

SUBSET = ",".join(["memory.pf.sc.2d.n3000.m20.peak", "classifier.lut.b64", "paper.pair_call",
                   "pf.sc.2d.n1000", "ref.pf.sc.2d.n1000", "import.numpy"])


@pytest.fixture(scope="module")
def report() -> dict[str, Any]:
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        status = cli.main(["bench", "--quick", "--json", "--only", SUBSET])
    assert status == 0
    return json.loads(out.getvalue())


def test_report_schema(report: dict[str, Any]) -> None:
    assert report["schema"] == SCHEMA
    assert report["quick"] is True and report["threads"] == 1
    for key, kind in (("machine", dict), ("classifier", dict), ("results", list), ("headline", dict),
                      ("notes", list), ("skipped", list), ("budgets", list), ("check", dict)):
        assert isinstance(report[key], kind), key
    assert report["machine"]["env"]["OPENBLAS_NUM_THREADS"] == "1"
    assert report["classifier"]["layers"][0] == 2 and report["classifier"]["parameters"] > 0
    assert set(report["headline"]) >= set(HEADLINE)


def test_rows(report: dict[str, Any]) -> None:
    known = set(catalogue())
    rows = report["results"]
    assert rows
    for r in rows:
        assert r["id"] in known and r["group"] and r["label"]
        assert any(r["id"].startswith(p) for p in SUBSET.split(","))
        if "skipped" in r:
            continue
        if "value" in r:
            assert r["unit"] == "MiB" and r["bytes"] >= 0
        else:
            assert 0 < r["median_ms"] <= r["p90_ms"] and r["runs"] >= 1
            assert 0 < r["cpu_median_ms"] <= r["cpu_p90_ms"]
    by_id = {r["id"]: r for r in rows}
    pf = by_id["pf.sc.2d.n1000.m9"]
    assert pf["x_ref"] > 0 and pf["x_paper"] > 0


def test_budget_verdicts(report: dict[str, Any]) -> None:
    for v in report["budgets"]:
        assert set(v) >= {"id", "metric", "max", "margin", "kind", "limit", "measured", "status", "gating"}
        assert not v["gating"]          # no --check: nothing gates
        if v["measured"] is None:
            assert v["status"] == "missing"
    assert report["check"]["passed"] is None


def test_table_renders(report: dict[str, Any]) -> None:
    text = table(report)
    assert "pf.sc.2d.n1000.m9" in text and "x paper" in text
    assert "not measured" in text       # budgets outside the subset still show


def test_check_fails_on_missing_memory_rows(capsys: pytest.CaptureFixture[str]) -> None:
    status = cli.main(["bench", "--quick", "--check", "memory", "--only", "import.numpy"])
    assert status == 1
    assert "not measured" in capsys.readouterr().err


def test_check_fails_beyond_the_margin(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    budget = tmp_path / "budgets.toml"
    budget.write_text('schema = 1\n[[budget]]\nid = "import.numpy"\nmetric = "median_ms"\nmax = 0.001\n'
                      'margin = 0.5\nkind = "timing"\nwhy = "test"\n', encoding="utf-8")
    args = ["bench", "--quick", "--only", "import.numpy", "--budgets", str(budget), "--json"]
    assert cli.main([*args, "--check", "memory"]) == 0       # a timing budget does not gate --check memory
    capsys.readouterr()
    assert cli.main([*args, "--check", "timing"]) == 1
    out = capsys.readouterr()
    report = json.loads(out.out)
    assert report["check"] == {"scope": "timing", "passed": False, "failed": ["import.numpy"]}
    assert "budget import.numpy median_ms" in out.err


def test_unknown_only_prefix_is_a_user_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["bench", "--only", "nosuch"]) == 2
    assert "matches no benchmark id" in capsys.readouterr().err
