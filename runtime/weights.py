"""Log-domain importance weights and systematic resampling, allocation-light.

    ess = normalise(logw, w)        # w <- normalised weights, returns the ESS
    systematic_indices(w, rng, cdf, u, idx)   # idx <- ancestor of each slot
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def normalise(logw: NDArray[np.float64], w: NDArray[np.float64]) -> float:
    """Shift ``logw`` so its max is 0, write normalised weights into ``w``.

    NaN log-weights become -inf. Returns the effective sample size, or 0.0
    when every weight is -inf (the caller must recover).
    """
    np.nan_to_num(logw, copy=False, nan=-np.inf, posinf=0.0, neginf=-np.inf)
    top = float(logw.max())
    if top == -np.inf:
        return 0.0
    logw -= top  # the best particle has log-weight 0: exp cannot overflow
    np.exp(logw, out=w)
    w /= w.sum()
    return float(1.0 / np.dot(w, w))


def systematic_indices(
    w: NDArray[np.float64], rng: np.random.Generator, cdf: NDArray[np.float64],
    base: NDArray[np.float64], idx: NDArray[np.intp],
) -> None:
    """Systematic resampling: one uniform offset, N evenly spaced pointers.

    ``base`` holds ``arange(N) / N``; ``cdf`` and ``idx`` are work buffers.
    Unbiased (each particle's expected copy count is N w_i) with lower
    variance than multinomial resampling.
    """
    n = w.shape[0]
    np.cumsum(w, out=cdf)
    cdf[-1] = 1.0  # guard against round-off leaving the last pointer past the end
    u = base + rng.random() / n
    idx[...] = np.searchsorted(cdf, u, side="right")
    np.minimum(idx, n - 1, out=idx)
