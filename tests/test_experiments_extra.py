"""Supplementary-table helpers: paired comparisons and splicing tables into RESULTS.md."""

from __future__ import annotations

import pytest

from deeplocnet.sim.experiments_extra import paired, paired_markdown, splice


def _cell(mode: str, values: list[float]) -> dict[str, object]:
    return {"mode": mode, "rmse_m": {"per_trial": values}}


def test_paired_difference_and_interval() -> None:
    cells = {"2D PF-MIX": _cell("mix", [1.0, 2.0, 3.0, 4.0]),
             "2D PF-SC": _cell("sc", [2.0, 3.0, 4.0, 5.0]),
             "2D FS-SC": _cell("sc", [1.0, 1.0, 1.0, 1.0])}        # no FS-MIX: no FS row
    rows = paired(cells, "mix", "sc")
    assert len(rows) == 1
    r = rows[0]
    assert r["cell"] == "2D PF" and r["mean_diff"] == pytest.approx(-1.0)
    assert r["ci95"] == pytest.approx([-1.0, -1.0])               # every trial differs by exactly 1
    assert r["a_better_share"] == 1.0 and r["n"] == 4
    assert "| 2D PF | 2.50 | 3.50 | -1.00" in paired_markdown(rows)


def test_splice_replaces_only_marked_blocks() -> None:
    doc = "a\n<!-- BEGIN t -->\nold\n<!-- END t -->\nb\n"
    out = splice(doc, {"t": "new table"})
    assert out == "a\n<!-- BEGIN t -->\nnew table\n<!-- END t -->\nb\n"
    assert splice(out, {"t": "new table"}) == out                  # idempotent
    with pytest.raises(ValueError, match="BEGIN x"):
        splice(doc, {"x": "y"})
