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
