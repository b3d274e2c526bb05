"""The smoothed path of a filter run: the final particles' histories, traced back.

    hist[i] = filt.particles[:, :2]; parent[i] = filt.ancestry     # after each step i
    path = trace_back(hist, parent, filt.w, weighted_mean)          # (T, 2)

Each step records the particles' positions and, through the runtime's ``ancestry``
(``mark_ancestry`` before the step), which particle each one descends from; going
backwards from the final cloud gives every final particle's position at each step,
weighed by the final weights: an offline estimate that has seen the whole run.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

__all__ = ["trace_back", "weighted_mean"]


def weighted_mean(xy: NDArray[np.float64], w: NDArray[np.float64]) -> NDArray[np.float64]:
    out: NDArray[np.float64] = w @ xy
    return out


def trace_back(hist: NDArray[np.float64], parent: NDArray[np.intp], w: NDArray[np.float64],
               point: Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]]
               ) -> NDArray[np.float64]:
    """``(T, d)``: ``point(positions, w)`` of the final particles' ancestors at each step.

    ``hist`` ``(T, N, d)`` positions after each step, ``parent`` ``(T, N)`` each particle's
    ancestor index before that step, ``w`` ``(N,)`` the final weights."""
    out = np.empty((hist.shape[0], hist.shape[2]))
    idx = np.arange(hist.shape[1])
    for i in range(hist.shape[0] - 1, -1, -1):
        out[i] = point(hist[i][idx], w)
        idx = parent[i][idx]
    return out
