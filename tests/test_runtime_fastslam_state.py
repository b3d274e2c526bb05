"""FastSLAM's per-particle AP maps through resampling, recovery and the box the means stay in.

Issue 18's mutation audit: resampling that copied the AP means but not their
covariances, recovery that left re-scattered particles with their old maps, and
AP means no longer kept inside the documented box all passed every test. Each
test here checks the whole state (``particle_maps``) against an independent
hand computation: a textbook systematic resample (searchsorted), the prior map,
the box written out from the docstring.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from deeplocnet.runtime import Classifier, FastSLAM, RangingModel

APS = np.array([[0.0, 0.0], [20.0, 0.0], [0.0, 20.0], [20.0, 20.0]])
AP_STD = 2.0


class Switchable(Classifier):
    """p_LOS 0.8 everywhere, or NaN everywhere once ``broken`` is set (a failing user classifier)."""

    meta: dict[str, Any] = {}
    broken = False

    def p_los(self, de: Any, dr: Any, out: NDArray[np.float32] | None = None) -> NDArray[np.float32]:
        if out is None:
            out = np.empty(np.broadcast_shapes(np.shape(de), np.shape(dr)), dtype=np.float32)
        out.fill(np.nan if self.broken else 0.8)
        return out


def scans(n: int, seed: int) -> NDArray[np.float64]:
    """``n`` noisy scans heard along a short walk from (5, 5)."""
    rng = np.random.default_rng(seed)
    rm = RangingModel()
    truth = np.array([5.0, 5.0]) + np.arange(n)[:, None] * [0.5, 0.2]
    return rm.rssi(np.linalg.norm(APS[None] - truth[:, None], axis=2)) + rng.normal(0, 3.0, (n, len(APS)))


def diverged(mode: str = "nc", classifier: Classifier | None = None, **kw: Any) -> FastSLAM:
    """A filter whose particles hold different maps (means and covariances), never resampled yet."""
    f = FastSLAM(APS, ap_std=AP_STD, n_particles=300, mode=mode, classifier=classifier, seed=11,
                 initial_position=[5.0, 5.0], initial_std=2.0, measurement_std=2.0,
                 resample_threshold=1e-9, **kw)
    for z in scans(4, 1):
        f.predict([0.5, 0.2])
        f.update(z)
    means, covs = f.particle_maps()
    assert f.n_resamples == 0
    # the maps really differ between particles, covariances included (else a copy of the means
    # alone could not be told from a copy of both)
    assert np.ptp(covs[:, :, 0, 0], axis=0).min() > 1e-2 and np.ptp(means[:, :, 0], axis=0).min() > 1e-2
    return f


def textbook_systematic(w: NDArray[np.float64], offset: float) -> NDArray[np.intp]:
    n = w.size
    cdf = np.cumsum(w)
    cdf[-1] = 1.0
    return np.minimum(np.searchsorted(cdf, (np.arange(n) + offset) / n, side="right"), n - 1)


@pytest.mark.parametrize("dim", [2, 3])
def test_resampling_copies_each_particles_whole_map(dim: int) -> None:
    aps = APS if dim == 2 else np.c_[APS, [0.0, 3.0, 1.0, 2.5]]
    f = FastSLAM(aps, ap_std=AP_STD, n_particles=250, seed=12, initial_position=[5.0] * dim,
                 initial_std=2.0, measurement_std=2.0, resample_threshold=1e-9)
    rm = RangingModel()
    rng = np.random.default_rng(2)
    for step in range(3):
        truth = np.array([5.0 + 0.5 * step] + [5.0] * (dim - 1))
        f.predict(np.r_[0.5, np.zeros(dim - 1)])
        f.update(rm.rssi(np.linalg.norm(aps - truth, axis=1)) + rng.normal(0, 3.0, len(aps)))
    assert f.n_resamples == 0
    seen: dict[str, Any] = {}
    original = f._resample

    def spy() -> None:  # the state the resample starts from, and the offset it will draw
        seen["pos"], seen["w"] = f.particles.copy(), f.w.copy()
        seen["means"], seen["covs"] = f.particle_maps()
        seen["offset"] = copy.deepcopy(f.rng).random()
        original()

    f._resample = spy  # type: ignore[method-assign]
    f.resample_threshold = 1.0                     # the next update resamples (ESS < N)
    f.update(rm.rssi(np.linalg.norm(aps - np.r_[6.5, np.full(dim - 1, 5.0)], axis=1)) - 4.0)
    assert f.n_resamples == 1 and "offset" in seen
    idx = textbook_systematic(seen["w"], seen["offset"])
    assert np.unique(idx).size < 0.9 * idx.size   # a real resample: copies and deaths
    means, covs = f.particle_maps()
    np.testing.assert_array_equal(f.particles, seen["pos"][idx])
    np.testing.assert_array_equal(means, seen["means"][idx])
    np.testing.assert_array_equal(covs, seen["covs"][idx])
    np.testing.assert_allclose(f.w, 1.0 / f.n_particles)


def test_resampling_twice_keeps_maps_with_their_particles() -> None:
    """Buffers are swapped on each resample: the second one must read the first one's result."""
    f = diverged()
    rm = RangingModel()
    f.resample_threshold = 1.0
    for target in ([6.0, 5.0], [6.5, 5.2]):
        before = f.particle_maps(), f.w.copy(), copy.deepcopy(f.rng)
        f._resample()                              # straight from the current weights
        idx = textbook_systematic(before[1], before[2].random())
        np.testing.assert_array_equal(f.particle_maps()[0], before[0][0][idx])
        np.testing.assert_array_equal(f.particle_maps()[1], before[0][1][idx])
        f.update(rm.rssi(np.linalg.norm(APS - target, axis=1)))
    assert f.n_resamples >= 3


def test_recovery_rescatters_particles_and_resets_their_maps_to_the_prior() -> None:
    clf = Switchable()
    f = diverged(mode="mix", classifier=clf, recovery_fraction=0.3)
    pos0 = f.particles.copy()
    means0, covs0 = f.particle_maps()
    clf.broken = True                               # every weight is lost on the next scan
    f.update(scans(1, 2)[0])
    assert f.n_recoveries == 1
    means, covs = f.particle_maps()
    moved = np.any(f.particles != pos0, axis=1)
    assert moved.sum() == round(0.3 * f.n_particles)
    lo, hi = f.bounds
    assert np.all(f.particles[moved] >= lo) and np.all(f.particles[moved] <= hi)
    # the re-scattered particles start from the prior map, means and covariances
    np.testing.assert_array_equal(means[moved], np.broadcast_to(APS, means[moved].shape))
    np.testing.assert_array_equal(covs[moved], np.broadcast_to(AP_STD**2 * np.eye(2), covs[moved].shape))
    # the others keep the maps they had (the NaN scan moved none of them)
    np.testing.assert_array_equal(means[~moved], means0[~moved])
    np.testing.assert_array_equal(covs[~moved], covs0[~moved])
    assert not np.allclose(means0[moved], APS)     # so the reset is visible
    np.testing.assert_allclose(f.w, 1.0 / f.n_particles)


def test_recovery_from_lost_weights_resets_maps_in_nc() -> None:
    """The same through the other way weights are lost (every log-weight -inf)."""
    f = diverged()
    pos0 = f.particles.copy()
    f.logw.fill(-np.inf)
    f.update(scans(1, 3)[0])
    assert f.n_recoveries == 1
    moved = np.any(f.particles != pos0, axis=1)
    assert moved.sum() == round(0.1 * f.n_particles)
    means, covs = f.particle_maps()
    np.testing.assert_array_equal(means[moved], np.broadcast_to(APS, means[moved].shape))
    np.testing.assert_array_equal(covs[moved], np.broadcast_to(AP_STD**2 * np.eye(2), covs[moved].shape))


def documented_box(aps: NDArray[np.float64], ap_std: NDArray[np.float64] | float,
                   bounds: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The module docstring's box: the walking bounds widened to the prior map's 5-sigma box."""
    pad = 5.0 * float(np.max(ap_std))
    return np.minimum(bounds[0], aps.min(axis=0) - pad), np.maximum(bounds[1], aps.max(axis=0) + pad)


@pytest.mark.parametrize("ap_std", [0.5, 2.0, [0.5, 3.0, 1.0, 8.0]])
@pytest.mark.parametrize("dim", [2, 3])
def test_ap_means_stay_inside_the_documented_box(dim: int, ap_std: Any) -> None:
    aps = APS if dim == 2 else np.c_[APS, [0.0, 3.0, 1.0, 2.5]]
    bounds = np.array([[-2.0] * dim, [22.0] * dim])
    f = FastSLAM(aps, ap_std=ap_std, n_particles=200, seed=13, bounds=bounds,
                 initial_position=[10.0] * dim, initial_std=3.0, measurement_std=0.01)
    lo, hi = documented_box(aps, np.asarray(ap_std, dtype=np.float64), bounds)
    # the weakest reading a chip reports ranges to 100 km: the EKF throws every mean far out
    for rssi in ([-149.9] * 4, [-1e-6] * 4, [-149.9, -1e-6, -149.9, -1e-6]):
        f.update(rssi)
        means, covs = f.particle_maps()
        assert np.isfinite(means).all() and np.isfinite(covs).all()
        assert np.all(means >= lo.astype(np.float32) - 1e-3) and np.all(means <= hi.astype(np.float32) + 1e-3)
    # the box was reached (without it the means would be some 1e5 m out)
    f.update([-149.9] * 4)
    assert np.isclose(f.particle_maps()[0], hi, atol=1e-3).any()
