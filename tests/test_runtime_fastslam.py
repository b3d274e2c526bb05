"""FastSLAM's EKF range update against hand-computed single updates (one AP, one particle)."""

from __future__ import annotations

import numpy as np
import pytest

from deeplocnet.runtime import FastSLAM, RangingModel


def single(ap: list[float], start: list[float], ap_std: float, sigma: float, dr: float,
           **kw: object) -> FastSLAM:
    rm = RangingModel()
    fs = FastSLAM(np.array([ap]), ap_std=ap_std, n_particles=1, measurement_std=sigma,
                  initial_position=start, ranging=rm, seed=0, **kw)  # type: ignore[arg-type]
    assert fs.update([float(rm.rssi(dr))]) == 1
    return fs


def test_ekf_closed_form_2d() -> None:
    # x = (0, 0), m = (3, 4), P = 4 I, sigma = 1, dr = 6:
    # h = 5, H = (0.6, 0.8), S = H P H^T + 1 = 5, innovation 1,
    # K = P H^T / S = (0.48, 0.64), m' = (3.48, 4.64),
    # P' = P - K S K^T = [[4 - 1.152, -1.536], [-1.536, 4 - 2.048]]
    fs = single([3.0, 4.0], [0.0, 0.0], ap_std=2.0, sigma=1.0, dr=6.0)
    mean, cov = fs.ap_estimates()
    np.testing.assert_allclose(mean[0], [3.48, 4.64], atol=1e-5)
    np.testing.assert_allclose(cov[0], [[2.848, -1.536], [-1.536, 1.952]], atol=1e-5)
    assert fs.w[0] == 1.0


def test_ekf_closed_form_3d() -> None:
    # x = (1, 1, 1), m = (3, 4, 7): m - x = (2, 3, 6), h = 7, H = (2, 3, 6) / 7;
    # P = 4 I, sigma = 2: S = 4 + 4 = 8; dr = 9: innovation 2;
    # K = P H^T / S = H / 2, m' = m + 2 K = m + H; P' = 4 I - S K K^T = 4 I - 2 H H^T
    fs = single([3.0, 4.0, 7.0], [1.0, 1.0, 1.0], ap_std=2.0, sigma=2.0, dr=9.0)
    mean, cov = fs.ap_estimates()
    H = np.array([2.0, 3.0, 6.0]) / 7.0
    np.testing.assert_allclose(mean[0], [3 + 2 / 7, 4 + 3 / 7, 7 + 6 / 7], atol=1e-5)
    hh = np.array([[4, 6, 12], [6, 9, 18], [12, 18, 36]]) / 49.0
    np.testing.assert_allclose(cov[0], 4 * np.eye(3) - 2 * hh, atol=1e-5)
    np.testing.assert_allclose(cov[0], 4 * np.eye(3) - 2 * np.outer(H, H), atol=1e-5)


def test_ekf_two_sequential_updates_2d() -> None:
    # a second reading of the same AP uses the posterior of the first (hand-worked in float64 here)
    rm = RangingModel()
    fs = FastSLAM(np.array([[3.0, 4.0]]), ap_std=2.0, n_particles=1, measurement_std=1.0,
                  initial_position=[0.0, 0.0], ranging=rm, seed=0, motion_std=1e-9)
    fs.update([float(rm.rssi(6.0))])
    fs.predict([1.0, 0.0])
    fs.update([float(rm.rssi(4.0))])
    m = np.array([3.48, 4.64])
    P = np.array([[2.848, -1.536], [-1.536, 1.952]])
    x = np.array([1.0, 0.0])
    h = np.linalg.norm(m - x)
    H = (m - x) / h
    S = H @ P @ H + 1.0
    K = P @ H / S
    mean, cov = fs.ap_estimates()
    np.testing.assert_allclose(mean[0], m + K * (4.0 - h), atol=2e-5)
    np.testing.assert_allclose(cov[0], P - S * np.outer(K, K), atol=2e-5)


def test_reset_restores_the_prior_map() -> None:
    fs = single([3.0, 4.0], [0.0, 0.0], ap_std=2.0, sigma=1.0, dr=6.0)
    fs.reset(initial_position=[1.0, 2.0])
    mean, cov = fs.ap_estimates()
    np.testing.assert_allclose(mean[0], [3.0, 4.0], atol=1e-6)
    np.testing.assert_allclose(cov[0], 4 * np.eye(2), atol=1e-6)
    np.testing.assert_allclose(fs.estimate()[0], [1.0, 2.0])


def test_particle_maps_shapes() -> None:
    fs = FastSLAM(np.zeros((4, 3)) + np.arange(4)[:, None], n_particles=5, ap_std=[1, 2, 3, 4], seed=0)
    means, covs = fs.particle_maps()
    assert means.shape == (5, 4, 3) and covs.shape == (5, 4, 3, 3)
    np.testing.assert_allclose(covs[2, 3], 16 * np.eye(3))
    with pytest.raises(ValueError, match="ap_std"):
        FastSLAM(np.zeros((4, 2)), ap_std=[1.0, 2.0], n_particles=5)
