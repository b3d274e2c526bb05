"""The shipped classifier's training recipe, defined once (build-default-model and crossval use it)."""

from __future__ import annotations

from typing import Any

# The shipped recipe: network D, Table I, trained on every shared layout.
DEFAULT_RECIPE: dict[str, Any] = {
    "arch": "D", "epochs": 6, "batch_size": 2048, "learning_rate": 1e-3, "val_fraction": 0.05,
    "patience": 2, "class_weight": "distance", "calibrate": "auto",
}
DEFAULT_SAMPLES = 2_000_000
DEFAULT_SIMULATE_ARGS = ""
