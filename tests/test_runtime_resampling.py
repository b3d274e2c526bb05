"""Log-domain normalisation and systematic resampling: against searchsorted, unbiasedness."""

from __future__ import annotations

import numpy as np
import pytest

from deeplocnet.runtime.weights import ResampleWorkspace, normalise, systematic_indices


def reference_systematic(w: np.ndarray, offset: float) -> np.ndarray:
    """The textbook form: pointers (j + U) / N located in the CDF by binary search."""
    n = w.size
    cdf = np.cumsum(w)
    cdf[-1] = 1.0
    return np.minimum(np.searchsorted(cdf, (np.arange(n) + offset) / n, side="right"), n - 1)


@pytest.mark.parametrize("n", [1, 2, 7, 100, 3000])
def test_matches_searchsorted_reference(n: int) -> None:
    rng = np.random.default_rng(n)
    ws = ResampleWorkspace(n)
    idx = np.empty(n, dtype=np.intp)
    for trial in range(50):
        w = rng.random(n) ** (1 + 5 * rng.random())   # from flat to very peaked
        if trial % 5 == 0 and n > 3:
            w[rng.random(n) < 0.5] = 0.0               # dead particles
            w[0] = max(w[0], 1e-3)
        w /= w.sum()
        offset = rng.random()
        systematic_indices(w, offset, ws, idx)
        np.testing.assert_array_equal(idx, reference_systematic(w, offset))
        assert np.all(np.diff(idx) >= 0) and 0 <= idx.min() and idx.max() < n
        assert np.all(w[idx] > 0)                       # never picks a zero-weight particle


def test_copy_counts_are_floor_or_ceil_and_unbiased() -> None:
    n, draws = 50, 20000
    rng = np.random.default_rng(7)
    w = rng.random(n) ** 3
    w /= w.sum()
    ws = ResampleWorkspace(n)
    idx = np.empty(n, dtype=np.intp)
    total = np.zeros(n)
    for _ in range(draws):
        systematic_indices(w, rng.random(), ws, idx)
        counts = np.bincount(idx, minlength=n)
        assert np.all(counts >= np.floor(n * w)) and np.all(counts <= np.ceil(n * w))
        total += counts
    mean = total / draws
    # each count is floor or ceil of N w_i, so its variance is at most 1/4: the mean over
    # `draws` draws has std <= 0.5 / sqrt(draws); allow 5 of them
    bound = 5 * 0.5 / np.sqrt(draws)
    assert np.max(np.abs(mean - n * w)) < bound


def test_normalise_log_domain() -> None:
    logw = np.array([-1000.0, -1001.0, np.nan, -np.inf, -1000.5])
    w = np.empty(5)
    ess = normalise(logw, w)
    e = np.exp([0.0, -1.0, -0.5])
    expect = np.array([e[0], e[1], 0.0, 0.0, e[2]]) / e.sum()
    np.testing.assert_allclose(w, expect, rtol=1e-12)
    assert ess == pytest.approx(1.0 / np.sum(expect**2))
    assert logw.max() == 0.0 and np.isneginf(logw[2])   # NaN became -inf


def test_normalise_all_dead_returns_zero_and_leaves_weights() -> None:
    logw = np.array([-np.inf, np.nan, -np.inf])
    w = np.array([0.2, 0.3, 0.5])
    assert normalise(logw, w) == 0.0
    np.testing.assert_array_equal(w, [0.2, 0.3, 0.5])
