"""Synthetic scans for timing the filters: a walk through a building, every AP heard.

    sc = make_scenario(n_aps=20, dim=2, n_steps=60, seed=0)
    sc.aps (M, dim) m; sc.start (dim,); sc.deltas (T, dim) m; sc.rssi (T, M) dBm

Every AP is heard in every scan (no NaN), the worst case for a step's cost:
the filters only touch the APs heard. The floor is 60 m x 40 m (3D: three
floors, 12 m), steps are about 1 m, RSSI is free-space loss at 2.4 GHz plus
4 dB noise and, for a third of the pairs, 10 dB of walls. Accuracy is not the
point here; the data only has to look like a scan so resampling happens at a
realistic rate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FLOOR_M = (60.0, 40.0, 12.0)


@dataclass(frozen=True)
class Scenario:
    aps: NDArray[np.float64]
    start: NDArray[np.float64]
    deltas: NDArray[np.float64]
    rssi: NDArray[np.float64]

    @property
    def dim(self) -> int:
        return int(self.aps.shape[1])

    def step(self, i: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Motion and scan of step ``i`` (cycles when ``i`` runs past the end)."""
        j = i % self.deltas.shape[0]
        return self.deltas[j], self.rssi[j]


def make_scenario(n_aps: int, dim: int, n_steps: int = 60, seed: int = 0) -> Scenario:
    from deeplocnet.runtime import RangingModel

    rng = np.random.default_rng(seed)
    size = np.asarray(FLOOR_M[:dim])
    aps = rng.random((n_aps, dim)) * size
    heading = np.cumsum(rng.normal(0.0, 0.4, n_steps))
    deltas = np.zeros((n_steps, dim))
    deltas[:, 0], deltas[:, 1] = np.cos(heading), np.sin(heading)
    pos = np.empty((n_steps, dim))
    p = size / 2
    for t in range(n_steps):            # bounce off the walls
        nxt = p + deltas[t]
        out = (nxt < 0) | (nxt > size)
        deltas[t, out] *= -1.0
        p = p + deltas[t]
        pos[t] = p
    start = size / 2
    dist = np.linalg.norm(pos[:, None, :] - aps[None], axis=2)
    walls = 10.0 * (rng.random(dist.shape) < 1 / 3)
    rssi = RangingModel().rssi(dist) - walls + rng.normal(0.0, 4.0, dist.shape)
    return Scenario(aps, start, deltas, np.minimum(rssi, -1.0))
