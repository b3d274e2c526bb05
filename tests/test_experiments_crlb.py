"""CRLB of RSS localisation against hand-computed cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from deeplocnet.experiments.crlb import fisher_information, posterior_crlb, rss_crlb, shadowing_b


def test_three_ap_hand_computed() -> None:
    # APs at (10, 0), (0, 10), (-10, 0) around the origin, sigma 4 dB, n = 2:
    # u u^T = diag(1, 0), diag(0, 1), diag(1, 0); d^2 = 100 for each, so
    # F = b / 100 * diag(2, 1) and trace(F^-1) = (100 / b) * (1/2 + 1).
    # b = (10 * 2 / (4 ln 10))^2 = (20 / 9.21034)^2 = 4.71529
    b = (20.0 / (4.0 * math.log(10.0))) ** 2
    assert shadowing_b(4.0, 2.0) == pytest.approx(b)
    assert b == pytest.approx(4.71529, rel=1e-5)
    aps = np.array([[10.0, 0.0], [0.0, 10.0], [-10.0, 0.0]])
    f = fisher_information([[0.0, 0.0]], aps, sigma_db=4.0, path_loss_exponent=2.0)[0]
    np.testing.assert_allclose(f, b / 100.0 * np.diag([2.0, 1.0]), rtol=1e-12)
    bound = rss_crlb([[0.0, 0.0]], aps, sigma_db=4.0, path_loss_exponent=2.0)[0]
    assert bound == pytest.approx(math.sqrt(150.0 / b), rel=1e-12)
    assert bound == pytest.approx(5.6402, abs=1e-3)   # metres


def test_units_scale_with_distance() -> None:
    # F ~ 1/d^2 (1/m^2): the bound in metres grows linearly with the geometry's size
    rng = np.random.default_rng(3)
    aps = rng.uniform(-10, 10, (5, 2))
    x = np.array([[1.0, 2.0]])
    one = rss_crlb(x, aps, sigma_db=6.0, path_loss_exponent=3.0)[0]
    three = rss_crlb(3 * x, 3 * aps, sigma_db=6.0, path_loss_exponent=3.0)[0]
    assert three == pytest.approx(3 * one, rel=1e-10)


def test_singular_and_masks() -> None:
    aps = np.array([[5.0, 0.0], [0.0, 5.0], [30.0, 30.0]])
    pts = np.array([[0.0, 0.0], [0.0, 0.0]])
    heard = np.array([[True, False, False], [True, True, False]])
    out = rss_crlb(pts, aps, sigma_db=4.0, heard=heard)
    assert math.isinf(out[0])            # one AP: a circle of positions, no bound
    assert math.isfinite(out[1])
    gated = rss_crlb(pts[:1], aps, sigma_db=4.0, sensing_range=10.0)
    assert gated[0] == pytest.approx(out[1])   # the far AP is out of range
    with pytest.raises(ValueError, match="sigma_db"):
        rss_crlb(pts, aps, sigma_db=0.0)


def test_three_dimensional_matches_loop() -> None:
    rng = np.random.default_rng(5)
    aps = rng.uniform(0, 20, (6, 3))
    x = rng.uniform(0, 20, (4, 3))
    got = fisher_information(x, aps, sigma_db=5.0, path_loss_exponent=2.5)
    b = shadowing_b(5.0, 2.5)
    for t in range(4):
        ref = np.zeros((3, 3))
        for m in aps:
            u = (x[t] - m) / np.linalg.norm(x[t] - m)
            ref += b * np.outer(u, u) / np.sum((x[t] - m) ** 2)
        np.testing.assert_allclose(got[t], ref, rtol=1e-10)


def test_posterior_bound_limits() -> None:
    aps = np.array([[10.0, 0.0], [0.0, 10.0], [-10.0, 0.0]])
    pts = np.zeros((6, 2))
    # no motion information at all (huge noise): the static bound at every step
    loose = posterior_crlb(pts, aps, sigma_db=4.0, motion_std=1e5, initial_std=1e5)
    np.testing.assert_allclose(loose, rss_crlb(pts, aps, sigma_db=4.0), rtol=1e-6)
    # known start: 0 at first, growing, always below the static bound
    tight = posterior_crlb(pts, aps, sigma_db=4.0, motion_std=0.5)
    assert tight[0] == 0.0 and np.all(np.diff(tight) > 0) and np.all(tight < loose)
    # without scans it is the random walk's own spread: sqrt(t * dim) * std
    walk = posterior_crlb(pts, aps, sigma_db=4.0, motion_std=0.5, scan=np.zeros(6, dtype=bool))
    np.testing.assert_allclose(walk, 0.5 * np.sqrt(2.0 * np.arange(6)), rtol=1e-12)
