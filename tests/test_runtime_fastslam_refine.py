"""FastSLAM's ``refine_map``: off, a ParticleFilter's weights on the particles' (prior) maps and no
map change; on again, the EKF refines from where the maps were."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from deeplocnet.runtime import FastSLAM, ParticleFilter, RangingModel

APS = np.array([[0.0, 0.0], [20.0, 0.0], [0.0, 20.0], [20.0, 20.0], [10.0, 25.0]])
DB = {"likelihood": "db", "ref_dbm": np.full(5, -40.0), "path_loss_exponent": np.full(5, 2.5),
      "db_std": np.full(5, 6.0), "db_dof": 4.0}


def scans(n: int) -> NDArray[np.float64]:
    rng = np.random.default_rng(3)
    truth = np.array([5.0, 5.0]) + np.arange(n)[:, None] * [0.5, 0.2]
    z = RangingModel().rssi(np.linalg.norm(APS[None] - truth[:, None], axis=2)) + rng.normal(0, 3.0, (n, 5))
    z[1, 2] = np.nan
    return np.asarray(z, dtype=np.float64)


def run(f: Any, n: int = 5) -> Any:
    for z in scans(n):
        f.predict([0.5, 0.2])
        f.update(z)
    return f


def options(db: bool) -> dict[str, Any]:
    kw: dict[str, Any] = {"n_particles": 400, "seed": 5, "initial_position": [5.0, 5.0], "initial_std": 3.0,
                         "resample_threshold": 1e-9}   # never resampled: the weights differ
    return {**kw, **DB} if db else {**kw, "measurement_std": 2.0}


@pytest.mark.parametrize("db", [False, True])
def test_refine_off_weighs_as_a_particle_filter_and_keeps_the_maps(db: bool) -> None:
    fs = FastSLAM(APS, ap_std=3.0, **options(db))
    fs.refine_map = False
    run(fs)
    pf = run(ParticleFilter(APS, **options(db)))
    assert pf.w.max() > 100 * pf.w.min()
    np.testing.assert_allclose(fs.w, pf.w, rtol=1e-4, atol=1e-9)
    np.testing.assert_allclose(fs.particles, pf.particles, atol=1e-9)
    means, covs = fs.particle_maps()
    np.testing.assert_array_equal(means, np.broadcast_to(APS.astype(np.float32), means.shape))
    np.testing.assert_array_equal(covs, np.broadcast_to(np.float32(9.0) * np.eye(2), covs.shape))


@pytest.mark.parametrize("db", [False, True])
def test_refine_on_is_the_default_and_moves_the_maps(db: bool) -> None:
    fs = run(FastSLAM(APS, ap_std=3.0, **options(db)))
    assert fs.refine_map is True
    means, covs = fs.particle_maps()
    assert np.abs(means - APS).max() > 0.1 and covs[:, :, 0, 0].max() < 9.0
    # unlike a PF's: the map's uncertainty enters S
    pf = run(ParticleFilter(APS, **options(db)))
    assert np.abs(fs.w - pf.w).max() > 1e-4


@pytest.mark.parametrize("db", [False, True])
def test_refine_switched_on_later_moves_the_maps(db: bool) -> None:
    fs = FastSLAM(APS, ap_std=3.0, **options(db))
    fs.refine_map = False
    run(fs, 2)
    assert np.array_equal(fs.particle_maps()[0][0], APS)
    fs.refine_map = True
    fs.update(scans(3)[2])
    assert np.abs(fs.particle_maps()[0] - APS).max() > 0.01
