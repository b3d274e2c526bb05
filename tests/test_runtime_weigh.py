"""FilterBase.weigh: external per-particle evidence (a fingerprint match, a position fix)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from deeplocnet.runtime import FastSLAM, ParticleFilter

APS = np.array([[0.0, 0.0], [20.0, 0.0], [0.0, 20.0]])


@pytest.mark.parametrize("cls", [ParticleFilter, FastSLAM])
def test_weigh_moves_the_estimate_to_the_evidence_and_resamples(cls: type[ParticleFilter]) -> None:
    f = cls(APS, n_particles=2000, bounds=[[0, 0], [20, 20]], seed=1)   # uniform start
    fix = np.array([15.0, 5.0])
    ll = -0.5 * ((f.particles - fix) ** 2).sum(axis=1) / 1.0**2
    before = f.log_evidence
    f.weigh(ll)
    mean, cov = f.estimate()
    assert np.hypot(*(mean - fix)) < 0.5
    assert np.sqrt(np.trace(cov)) < 2.0
    assert f.n_resamples == 1                     # the ESS fell far below half
    assert f.log_evidence < before                # the fix was improbable under the uniform cloud


def test_weigh_minus_inf_kills_and_all_dead_recovers() -> None:
    f = ParticleFilter(APS, n_particles=500, bounds=[[0, 0], [20, 20]], seed=2)
    left = f.particles[:, 0] < 5.0                # a quarter: the ESS falls below half
    f.weigh(np.where(left, 0.0, -math.inf))
    assert np.all(f.particles[:, 0] < 5.0)        # resampled from the live ones only
    f.weigh(np.full(500, -math.inf))
    assert f.n_recoveries == 1 and math.isclose(float(f.w.sum()), 1.0)


def test_weigh_flat_evidence_changes_nothing() -> None:
    f = ParticleFilter(APS, n_particles=300, bounds=[[0, 0], [20, 20]], seed=3)
    p = f.particles.copy()
    f.weigh(np.full(300, -7.0))
    assert np.array_equal(f.particles, p) and f.n_resamples == 0
    assert math.isclose(f.log_evidence, -7.0)


@pytest.mark.parametrize("bad", [np.zeros(299), np.full(300, np.nan), np.full(300, np.inf)])
def test_weigh_rejects_bad_input(bad: np.ndarray) -> None:
    f = ParticleFilter(APS, n_particles=300, bounds=[[0, 0], [20, 20]], seed=4)
    with pytest.raises(ValueError, match="log_likelihood"):
        f.weigh(bad)
