"""A user classifier that returns NaN (or inf, or numbers outside [0, 1]) must not reach the state.

Issue 18: in FastSLAM ``mix`` a NaN p_LOS went into the EKF gain, so after one update
800 of 1000 particles held NaN AP maps and ``ap_estimates()`` returned NaN. These tests
look at the maps themselves (``particle_maps``), not only at the position estimate.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from deeplocnet.runtime import Classifier, FastSLAM, ParticleFilter

APS = np.array([[0.0, 0.0], [20.0, 0.0], [0.0, 20.0]])
SCAN = [-50.0, -55.0, -60.0]
AP_STD = 2.0

pytestmark = pytest.mark.filterwarnings("ignore:invalid value encountered")  # NaN in, by design


class BadClassifier(Classifier):
    """p_LOS = ``good`` everywhere except the first ``n_bad`` particles (the last axis), which get ``bad``."""

    meta: dict[str, Any] = {}

    def __init__(self, bad: float, n_bad: int | None = None, good: float = 0.7) -> None:
        self.bad, self.n_bad, self.good = bad, n_bad, good

    def p_los(self, de: Any, dr: Any, out: NDArray[np.float32] | None = None) -> NDArray[np.float32]:
        shape = np.broadcast_shapes(np.shape(de), np.shape(dr))
        if out is None:
            out = np.empty(shape, dtype=np.float32)
        out.fill(self.good)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            out[..., : (shape[-1] if self.n_bad is None else self.n_bad)] = self.bad
        return out


def prior_maps(n: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    means = np.broadcast_to(APS, (n, *APS.shape))
    covs = np.broadcast_to(np.eye(2) * AP_STD**2, (n, len(APS), 2, 2))
    return means, covs


def assert_maps_sane(f: FastSLAM) -> None:
    means, covs = f.particle_maps()
    assert np.isfinite(means).all() and np.isfinite(covs).all()
    np.testing.assert_allclose(covs, covs.transpose(0, 1, 3, 2))
    assert np.linalg.eigvalsh(covs).min() >= 0.0
    m, c = f.ap_estimates()
    assert np.isfinite(m).all() and np.isfinite(c).all()


@pytest.mark.parametrize("mode", ["hc", "sc", "mix"])
def test_all_nan_classifier_leaves_every_map_at_the_prior(mode: str) -> None:
    n = 1000
    f = FastSLAM(APS, ap_std=AP_STD, n_particles=n, mode=mode, classifier=BadClassifier(np.nan),
                 seed=3, initial_position=[5.0, 5.0], initial_std=1.0, recovery_fraction=0.2)
    f.update(SCAN)
    assert_maps_sane(f)
    means, covs = f.particle_maps()
    # every pair was unusable: no map moved (sc and mix lost every weight and recovered a
    # share of particles, whose maps are reset to the prior too; hc dropped every pair)
    np.testing.assert_allclose(means, prior_maps(n)[0], atol=1e-5)
    np.testing.assert_allclose(covs, prior_maps(n)[1], atol=1e-5)
    assert f.n_recoveries == (0 if mode == "hc" else 1)
    np.testing.assert_allclose(f.ap_estimates()[0], APS, atol=1e-5)


@pytest.mark.parametrize("mode", ["sc", "mix"])
def test_partly_nan_classifier_drops_only_those_pairs_from_the_maps(mode: str) -> None:
    n, n_bad = 900, 300
    f = FastSLAM(APS, ap_std=AP_STD, n_particles=n, mode=mode, classifier=BadClassifier(np.nan, n_bad),
                 seed=4, initial_position=[5.0, 5.0], initial_std=1.0, resample_threshold=1e-6)
    for _ in range(3):
        f.predict([0.1, 0.0])
        f.update(SCAN)
    assert f.n_recoveries == 0 and f.n_resamples == 0    # the particle order is still the start's
    assert_maps_sane(f)
    assert np.all(f.w[:n_bad] == 0.0) and np.all(f.w[n_bad:] > 0.0)
    means, covs = f.particle_maps()
    prior_m, prior_c = prior_maps(n_bad)
    np.testing.assert_allclose(means[:n_bad], prior_m, atol=1e-5)   # NaN pairs: map untouched
    np.testing.assert_allclose(covs[:n_bad], prior_c, atol=1e-5)
    # the others learned from the scans: every AP's variance shrank along its line of sight
    assert np.all(np.trace(covs[n_bad:], axis1=2, axis2=3) < 2 * AP_STD**2 - 0.1)
    np.testing.assert_allclose(f.ap_estimates()[0], np.einsum("n,nmd->md", f.w, means), atol=1e-4)


@pytest.mark.parametrize("bad", [np.inf, -np.inf, 1e30, -3.0, 1.5])
@pytest.mark.parametrize("mode", ["hc", "sc", "mix"])
def test_out_of_range_p_los_keeps_maps_finite_and_psd(mode: str, bad: float) -> None:
    f = FastSLAM(APS, ap_std=AP_STD, n_particles=400, mode=mode, classifier=BadClassifier(bad, 150),
                 seed=5, initial_position=[5.0, 5.0], initial_std=1.0, measurement_std=0.5)
    for step in range(5):
        f.predict([0.2, 0.1])
        f.update(np.array(SCAN) - step)
        assert_maps_sane(f)
        mean, cov = f.estimate()
        assert np.isfinite(mean).all() and np.isfinite(cov).all()
        assert np.isfinite(f.w).all() and f.w.sum() == pytest.approx(1.0)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, 1.5])
@pytest.mark.parametrize("mode", ["hc", "sc", "mix"])
def test_particle_filter_state_stays_finite_under_bad_p_los(mode: str, bad: float) -> None:
    """The PF's only state a classifier reaches is the weights: NaN/inf log-weights become -inf."""
    n, n_bad = 600, 200
    f = ParticleFilter(APS, n_particles=n, mode=mode, classifier=BadClassifier(bad, n_bad), seed=6,
                       initial_position=[5.0, 5.0], initial_std=1.0, resample_threshold=1e-6)
    f.update(SCAN)
    assert np.isfinite(f.w).all() and f.w.sum() == pytest.approx(1.0)
    assert not np.isnan(f.logw).any()
    mean, cov = f.estimate()
    assert np.isfinite(mean).all() and np.isfinite(cov).all()
    if np.isnan(bad) and mode != "hc":          # those particles' likelihood could not be computed
        assert np.all(f.w[:n_bad] == 0.0) and np.all(f.w[n_bad:] > 0.0)


class ReturnsNewArray(Classifier):
    """A user classifier that ignores ``out`` and returns a fresh array (numpy style)."""

    meta: dict[str, Any] = {}

    def p_los(self, de: Any, dr: Any, out: NDArray[np.float32] | None = None) -> NDArray[np.float32]:
        de, dr = np.asarray(de, dtype=np.float64), np.asarray(dr, dtype=np.float64)
        return (1.0 / (1.0 + np.exp(4.0 * (dr / np.maximum(de, 0.1) - 1.5)))).astype(np.float32)


class WritesOut(ReturnsNewArray):
    def p_los(self, de: Any, dr: Any, out: NDArray[np.float32] | None = None) -> NDArray[np.float32]:
        res = super().p_los(de, dr)
        if out is None:
            return res
        out[...] = res
        return out


@pytest.mark.parametrize("cls", [ParticleFilter, FastSLAM])
@pytest.mark.parametrize("mode", ["hc", "sc", "mix"])
def test_classifier_returning_a_new_array_is_used(cls: type[ParticleFilter], mode: str) -> None:
    """What ``p_los`` returns is what the filter uses, whether or not it wrote into ``out``
    (before, the returned array was dropped and the stale buffer read as p_LOS)."""
    runs = []
    for clf in (ReturnsNewArray(), WritesOut()):
        f = cls(APS, n_particles=300, mode=mode, classifier=clf, seed=7, initial_position=[5.0, 5.0],
                initial_std=2.0)
        for step in range(4):
            f.predict([0.3, 0.0])
            f.update(np.array(SCAN) - 2 * step)
        runs.append((f.particles.copy(), f.w.copy()))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])


@pytest.mark.parametrize("bad,n_bad", [(np.nan, None), (np.nan, 300), (np.inf, 300), (-3.0, 300)])
@pytest.mark.parametrize("mode", ["hc", "sc", "mix"])
@pytest.mark.parametrize("cls", [ParticleFilter, FastSLAM])
def test_db_likelihood_keeps_state_finite_under_bad_p_los(cls: type[ParticleFilter], mode: str,
                                                          bad: float, n_bad: int | None) -> None:
    """The same faults through ``likelihood="db"`` (its own EKF in dB for FastSLAM)."""
    f = cls(APS, n_particles=900, mode=mode, classifier=BadClassifier(bad, n_bad), likelihood="db",
            seed=8, initial_position=[5.0, 5.0], initial_std=1.0, resample_threshold=1e-6)
    for step in range(3):
        f.predict([0.1, 0.0])
        f.update(np.array(SCAN) - step)
        if isinstance(f, FastSLAM):
            assert_maps_sane(f)
        assert np.isfinite(f.w).all() and f.w.sum() == pytest.approx(1.0)
        mean, cov = f.estimate()
        assert np.isfinite(mean).all() and np.isfinite(cov).all()


@pytest.mark.parametrize("likelihood", ["range", "db"])
@pytest.mark.parametrize("cls", [ParticleFilter, FastSLAM])
def test_tempered_global_start_with_pose_stays_finite_under_nan_p_los(cls: type[ParticleFilter],
                                                                     likelihood: str) -> None:
    """The tempering bisection (a global start) and the pose state see the NaN weights too."""
    f = cls(APS, n_particles=900, mode="mix", classifier=BadClassifier(np.nan, 300), likelihood=likelihood,
            seed=9, temper_scans=5, pose=True)
    for step in range(4):
        f.predict([0.3, 0.1])
        f.update(np.array(SCAN) - step)
        f.predict_step(0.5, 0.3)
        mean, cov = f.estimate()
        assert np.isfinite(mean).all() and np.isfinite(cov).all() and np.isfinite(f.w).all()
        # the NaN particles count as lost, not as making every beta fail: the scans are tempered
        # (beta 0.09-1 measured), not all but ignored (beta 2^-24 if one NaN spoiled the ESS)
        assert 0.05 < f.temper_beta <= 1.0
        if isinstance(f, FastSLAM):
            assert_maps_sane(f)
