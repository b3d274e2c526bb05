"""A smooth stand-in classifier for the runtime's tests: LOS when dr ~ de, NLOS when dr >> de."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from deeplocnet.runtime import Classifier


def p_los_ref(de: float, dr: float) -> float:
    """The classifier's p_LOS for one pair, in float64 (the per-pair references use it)."""
    return 1.0 / (1.0 + math.exp(3.0 * (math.log1p(dr) - math.log1p(de)) - 0.5))


class AnalyticClassifier(Classifier):
    """``p_los_ref`` vectorised in float32, as a runtime classifier; ``hard`` rounds it to 0 / 1."""

    meta: dict[str, Any] = {"kind": "analytic"}

    def __init__(self, hard: bool = False) -> None:
        self.hard = hard

    def p_los(self, de: NDArray[Any], dr: NDArray[Any], out: NDArray[np.float32] | None = None,
              ) -> NDArray[np.float32]:
        z = 3.0 * (np.log1p(np.asarray(dr, np.float64)) - np.log1p(np.asarray(de, np.float64))) - 0.5
        p = (1.0 / (1.0 + np.exp(z))).astype(np.float32)
        if self.hard:
            p = (p >= 0.5).astype(np.float32)
        if out is None:
            return p
        out[...] = p
        return out
