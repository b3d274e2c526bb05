"""What the ``paired.py`` scripts in the folders here share: the held-out tables, the layouts
the realistic defaults were not chosen on, per-walk RMSEs and a paired bootstrap interval.

Each script runs from its own folder (``cd docs/results/heldout_presets/X && python paired.py``)
and imports this file from the folder above.
"""

import json
from pathlib import Path

import numpy as np

ROOT = Path(__file__).parent
UNTOUCHED = ("11Dbibli", "edge", "defdiff", "defsthdiff", "testair0", "defstr")
CELLS = ("2D PF-HC", "2D PF-SC", "2D FS-HC", "2D FS-SC")
SKIPPED = ("TC2_METIS",)        # no AP heard in its walks: dead reckoning under any filter


def table(folder: str = "") -> dict:
    """The ``table`` of ``<folder>/heldout.json`` (``""``: this folder's own)."""
    return json.loads((ROOT / folder / "heldout.json").read_text())["table"]


def per_trial(tab: dict, lay: str, cell: str, key: str = "distance") -> np.ndarray:
    """Per-walk RMSE (m) of ``cell`` in layout ``lay``, classifier ``key``."""
    return np.array(tab[lay][key][cell]["rmse_m"]["per_trial"])


def ci(d: np.ndarray, rng: np.random.Generator) -> str:
    """``mean (lo, hi)`` of ``d`` with a 95 % bootstrap interval over its entries (2000 draws)."""
    boot = [rng.choice(d, d.size).mean() for _ in range(2000)]
    return f"{d.mean():+.2f} ({np.percentile(boot, 2.5):+.2f}, {np.percentile(boot, 97.5):+.2f})"


def pooled(diffs: list[np.ndarray], rng: np.random.Generator) -> tuple[float, float, float]:
    """Mean of the ``(layouts, walks)`` paired differences and its 95 % bootstrap interval, the
    walks resampled within each layout (2000 draws)."""
    d = np.array(diffs)
    boots = [np.take_along_axis(d, rng.integers(0, d.shape[1], d.shape), axis=1).mean() for _ in range(2000)]
    lo, hi = np.percentile(boots, [2.5, 97.5])
    return float(d.mean()), float(lo), float(hi)


def identical(a: dict, b: dict, cells: tuple[str, ...]) -> bool:
    """Whether two runs' tables give the same per-walk RMSEs in ``cells`` of every layout."""
    return all(np.array_equal(per_trial(a, lay, c), per_trial(b, lay, c)) for lay in a for c in cells)


def scored(tab: dict) -> list[str]:
    """The layouts of ``tab`` but ``SKIPPED``, in its order."""
    return [lay for lay in tab if lay not in SKIPPED]


def paired_cell(before: dict, after: dict, cell: str, rng: np.random.Generator
                ) -> tuple[list[str], dict[bool, list[np.ndarray]]]:
    """A Markdown row per scored layout for ``cell``: before and after mean RMSE, the paired
    difference with its bootstrap interval, walks better / worse (``(tuning)`` marks a layout
    the defaults were chosen on); and the per-walk differences, by whether the layout is
    untouched."""
    rows, diffs = [], {True: [], False: []}
    for lay in scored(before):
        a, b = per_trial(before, lay, cell), per_trial(after, lay, cell)
        diffs[lay in UNTOUCHED].append(b - a)
        rows.append(f"| {lay}{'' if lay in UNTOUCHED else ' (tuning)'} | {a.mean():.2f} | {b.mean():.2f} | "
                    f"{ci(b - a, rng)} | {int((b < a).sum())} / {int((b > a).sum())} |")
    return rows, diffs
