"""Log-domain importance weights and systematic resampling, allocation-free.

    ess = normalise(logw, w)                            # w <- normalised weights
    ws = ResampleWorkspace(n)                           # once, in a constructor
    systematic_indices(w, rng.random(), ws, idx)        # idx <- ancestor of each slot
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray


def normalise(logw: NDArray[np.float64], w: NDArray[np.float64], top: float | None = None) -> float:
    """Shift ``logw`` so its max is 0, write normalised weights into ``w``.

    NaN and +inf log-weights become -inf (a particle whose likelihood could
    not be computed is not evidence). Returns the effective sample size
    ``1 / sum(w^2)``, or 0.0 when every weight is -inf (the caller must
    recover; ``w`` is then left as it was). ``top``: ``float(logw.max())`` if the
    caller has it (saves the pass).
    """
    if top is None:
        top = float(logw.max())   # NaN if any is NaN, +inf if any is +inf: finite: nothing to clean
    if not math.isfinite(top):
        np.nan_to_num(logw, copy=False, nan=-np.inf, posinf=-np.inf, neginf=-np.inf)
        top = float(logw.max())
    if top == -np.inf:
        return 0.0
    logw -= top  # the best particle has log-weight 0: exp cannot overflow
    np.exp(logw, out=w)
    w /= w.sum()  # >= 1: the best particle contributes exactly 1
    return float(1.0 / np.dot(w, w))


class ResampleWorkspace:
    """The buffers :func:`systematic_indices` needs for ``n`` particles."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.cdf = np.empty(n)
        self.cut = np.empty(n, dtype=np.intp)
        self.count = np.empty(n + 1, dtype=np.intp)
        self.rank = np.arange(1, n + 1, dtype=np.intp)

    @property
    def nbytes(self) -> int:
        return int(self.cdf.nbytes + self.cut.nbytes + self.count.nbytes + self.rank.nbytes)


def systematic_indices(
    w: NDArray[np.float64], offset: float, ws: ResampleWorkspace, idx: NDArray[np.intp],
) -> None:
    """Systematic resampling: N pointers ``u_j = (j + offset) / N``, one uniform offset.

    ``idx[j]`` is the particle whose CDF interval holds ``u_j``, i.e.
    ``searchsorted(cumsum(w), u, side="right")``, computed without
    allocating: particle i's CDF ``c_i`` lies above exactly
    ``cut_i = ceil(N c_i - offset)`` pointers, so ``idx[j]`` is the number
    of particles with ``cut_i <= j`` (a scatter-max and a running max, since
    ``cut`` is non-decreasing). Unbiased (particle i's expected copy count
    is N w_i, and the count is floor or ceil of it), with lower variance
    than multinomial resampling.
    """
    n = ws.n
    cdf = ws.cdf
    np.cumsum(w, out=cdf)
    cdf *= n
    cdf -= offset
    np.ceil(cdf, out=cdf)
    np.fmax(cdf, 0.0, out=cdf)     # clip to [0, n] (finite: w is normalised); fmax and fmin
    np.fmin(cdf, n, out=cdf)       # with scalars run ~3x faster than float64 clip here
    cdf[-1] = n  # the total mass is 1: every pointer lies below it, whatever round-off says
    ws.cut[...] = cdf
    ws.count.fill(0)
    np.maximum.at(ws.count, ws.cut, ws.rank)   # count[v] = 1 + last i with cut_i == v
    np.maximum.accumulate(ws.count, out=ws.count)
    idx[...] = ws.count[:n]
