"""A synthetic, separable LOS/NLOS data set for tests and smoke runs.

    pairs = separable_pairs(n=4000, seed=0)      # LabelledPairs, units "m"

LOS pairs range with a small multiplicative error (``dr = de * e^N(0, 0.08)``);
NLOS pairs are pushed long by a wall loss (``dr = de * e^U(0.4, 1.4)``), so
the rule ``log(dr / de) < 0.2`` separates them but for a few LOS tails. The
LOS share is ``los_share`` and pairs are spread over ``n_layouts`` made-up
layout names (``synthetic-0``, ...).
"""

from __future__ import annotations

import numpy as np

from deeplocnet.sim.dataset import LabelledPairs


def separable_pairs(*, n: int = 4000, seed: int = 0, los_share: float = 0.4,
                    n_layouts: int = 2) -> LabelledPairs:
    if n < 2:
        raise ValueError(f"n == {n}, must be >= 2")
    if not 0 < los_share < 1:
        raise ValueError(f"los_share == {los_share}, must be in (0, 1)")
    if n_layouts < 1:
        raise ValueError(f"n_layouts == {n_layouts}, must be >= 1")
    rng = np.random.default_rng(seed)
    los = rng.random(n) < los_share
    de = rng.uniform(0.5, 30.0, n)
    log_ratio = np.where(los, rng.normal(0.0, 0.08, n), rng.uniform(0.4, 1.4, n))
    dr = de * np.exp(log_ratio)
    rssi = -40.0 - 20.0 * np.log10(dr)
    nan3 = np.full((n, 3), np.nan)
    layout = np.array([f"synthetic-{i}" for i in rng.integers(0, n_layouts, n)])
    return LabelledPairs(de=de, dr=dr, los=los, rssi_dbm=rssi, layout=layout, rx=nan3,
                         ap=nan3.copy(), ap_index=np.full(n, -1, dtype=np.int64), units="m",
                         source=f"synthetic(seed={seed})")
