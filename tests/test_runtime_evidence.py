"""The filters' log evidence and particle ancestry against direct float64 computations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from deeplocnet.runtime import FloorMap, ParticleFilter, RangingModel

APS = np.array([[0.0, 0.0], [20.0, 0.0], [0.0, 15.0], [20.0, 15.0]])
RANGING = RangingModel()


def _nc_loglik(pos: np.ndarray, rssi: np.ndarray, std: float) -> np.ndarray:
    """The nc kernel of measurement.py in float64: -(dr - de)^2 / (2 sigma^2), summed over APs."""
    heard = ~np.isnan(rssi)                              # an AP not heard adds nothing
    dr = RANGING.distance(rssi[heard])
    de = np.linalg.norm(pos[:, None, :] - APS[None, heard, :], axis=2)
    return -0.5 * np.sum((dr[None, :] - de) ** 2, axis=1) / std**2


def _logmeanexp(x: np.ndarray, w: np.ndarray) -> float:
    top = x.max()
    return float(top + math.log(np.sum(w * np.exp(x - top))))


def test_log_evidence_is_the_log_of_the_weighted_mean_likelihood() -> None:
    pf = ParticleFilter(APS, n_particles=400, mode="nc", measurement_std=4.0, motion_std=0.3,
                        resample_threshold=1e-9, seed=3)      # never resamples: weights carry over
    scans = [np.array([-52.0, -71.0, -64.0, -75.0]), np.array([-55.0, -69.0, -62.0, np.nan])]
    w = np.full(400, 1 / 400)
    expect = 0.0
    for rssi in scans:
        ll = _nc_loglik(pf.particles.copy(), rssi, 4.0)
        expect += _logmeanexp(ll, w)
        pf.update(rssi)
        w = w * np.exp(ll - ll.max())
        w /= w.sum()
        assert pf.log_evidence == pytest.approx(expect, rel=1e-5, abs=1e-4)
        np.testing.assert_allclose(pf.w, w, rtol=1e-4, atol=1e-9)


def test_resampling_leaves_the_evidence_alone_and_ancestry_points_back() -> None:
    pf = ParticleFilter(APS, n_particles=300, mode="nc", measurement_std=2.0, motion_std=0.3, seed=1)
    pf.mark_ancestry()
    before = pf.particles.copy()
    rssi = np.array([-45.0, -75.0, -70.0, -78.0])
    ll = _nc_loglik(before, rssi, 2.0)
    pf.update(rssi)
    assert pf.n_resamples == 1                          # a sharp scan: the ESS falls, it resamples
    assert pf.log_evidence == pytest.approx(_logmeanexp(ll, np.full(300, 1 / 300)), rel=1e-5, abs=1e-4)
    np.testing.assert_array_equal(pf.particles, before[pf.ancestry])
    pf.mark_ancestry()
    np.testing.assert_array_equal(pf.ancestry, np.arange(300))


def test_hard_walls_count_the_share_that_survives() -> None:
    occ = np.zeros((50, 50), dtype=bool)
    occ[:, 25] = True                                   # a wall at x = 5 m (0.2 m cells)
    fm = FloorMap(occ, resolution=0.2)
    pf = ParticleFilter(np.array([[1.0, 1.0], [9.0, 9.0]]), n_particles=2000, mode="nc",
                        motion_std=1e-6, floor_map=fm, wall_penalty=math.inf,
                        initial_position=[4.0, 5.0], initial_std=0.6, seed=0)
    x0 = pf.particles[:, 0].copy()
    pf.predict([1.5, 0.0])
    crossed = (x0 < 5.2) & (x0 + 1.5 >= 5.0)             # the step meets the wall's cells [5, 5.2)
    assert 0.05 < crossed.mean() < 0.95
    assert pf.log_evidence == pytest.approx(math.log(1 - crossed.mean()), abs=0.02)
    left = x0 < 5.0
    assert np.all(pf.particles[:, 0] < 5.0) == bool(left.all())
