"""docs/RESULTS.md's "Against the targets": the paper's Table II targets, checked from the JSON.

    md = targets_markdown("docs/results/table2.json", "docs/results/odometry_noise/table2.json")

Generated like the other tables (``python -m deeplocnet.experiments.extra
splice`` fills the ``targets`` block), so it cannot drift from them: every
number is a cell's ``rmse_m.mean`` or the paper's ``paper_rmse_m`` in the
``table2.json`` files ``deeplocnet experiments`` writes.
"""

from __future__ import annotations

import json
import os
from typing import Any

from deeplocnet.output import md_table

__all__ = ["TARGET_CELLS", "targets_markdown"]

# the cells with a paper target (RMSE at most the paper's) and the SC-vs-NC factor the paper claims
TARGET_CELLS = ("2D PF-SC", "2D FS-SC", "3D PF-SC", "3D FS-SC")
FACTOR = 2.0  # "SC at least twice as good as NC" (2D)


def _cells(path: str | os.PathLike[str]) -> dict[str, Any]:
    with open(path, encoding="utf-8") as fh:
        cells: dict[str, Any] = json.load(fh)["cells"]
    return cells


def _rmse(cells: dict[str, Any], name: str) -> float:
    return float(cells[name]["rmse_m"]["mean"])


def _against(cells: dict[str, Any], name: str, bold: bool) -> str:
    ours, paper = _rmse(cells, name), float(cells[name]["paper_rmse_m"])
    text = f"**{ours:.2f}**" if bold else f"{ours:.2f}"
    if ours <= paper:
        return f"{text} yes"
    return f"{text} no (+{100 * (ours / paper - 1):.0f} %)"


def _factor(cells: dict[str, Any]) -> str:
    parts = []
    for algo in ("PF", "FS"):
        f = _rmse(cells, f"2D {algo}-NC") / _rmse(cells, f"2D {algo}-SC")
        parts.append(f"{algo} {f:.1f}x {'yes' if f >= FACTOR else 'no'}")
    return ", ".join(parts)


def targets_markdown(paper: str | os.PathLike[str], noisy: str | os.PathLike[str]) -> str:
    """The targets table: ours under the paper's protocol and with odometry noise, from two table2.json."""
    a, b = _cells(paper), _cells(noisy)
    first = a[TARGET_CELLS[0]]
    rows = [[f"{name} <= {float(a[name]['paper_rmse_m']):.2f} m", _against(a, name, True),
             _against(b, name, False)] for name in TARGET_CELLS[:2]]
    rows.append([f"2D SC >= {FACTOR:g}x better than NC", _factor(a), _factor(b)])
    rows += [[f"{name} <= {float(a[name]['paper_rmse_m']):.2f} m", _against(a, name, True),
              _against(b, name, False)] for name in TARGET_CELLS[2:]]
    n = len(first["rmse_m"]["per_trial"])
    table = md_table(["target", "paper's protocol", "with odometry noise"], rows)
    return (f"{table}\n\nMeans over {n} trials, from `table2.json` and `odometry_noise/table2.json` "
            "(generated: `python -m deeplocnet.experiments.extra splice`).")
