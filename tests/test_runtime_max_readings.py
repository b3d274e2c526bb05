"""``max_readings`` (runtime/_params.py): work arrays of that many rows instead of the map's M.

With at most that many valid readings per scan the filter is the same, bit for bit, at a
fraction of the memory; a scan with more is updated with its strongest. The real-phone filter
(runtime/phone.py) sets it to the 30 readings ``scan_readings`` passes.
"""

from __future__ import annotations

import numpy as np
import pytest

from deeplocnet.runtime import FastSLAM, ParticleFilter

M = 40


def make(cls: type, max_readings: int | None, seed: int = 3) -> ParticleFilter | FastSLAM:
    rng = np.random.default_rng(0)
    aps = rng.uniform(0, 50, (M, 2))
    kw = {"ap_std": 1.0} if cls is FastSLAM else {}
    return cls(aps, n_particles=500, likelihood="db", ref_dbm=-40.0, path_loss_exponent=2.5, db_std=5.0,
               db_dof=4.0, motion_std=0.3, bounds=[[0, 0], [50, 50]], seed=seed, max_readings=max_readings,
               **kw)


def scans(k: int, n: int = 6) -> list[np.ndarray]:
    rng = np.random.default_rng(1)
    out = []
    for _ in range(n):
        z = np.full(M, np.nan)
        z[rng.choice(M, k, replace=False)] = rng.uniform(-90, -45, k).round()
        out.append(z)
    return out


@pytest.mark.parametrize("cls", [ParticleFilter, FastSLAM])
def test_same_filter_when_scans_fit(cls: type) -> None:
    a, b = make(cls, None), make(cls, 8)
    assert b.nbytes < a.nbytes
    for z in scans(8):
        for f in (a, b):
            f.predict([0.5, 0.2])
            f.update(z)
        np.testing.assert_array_equal(a.particles, b.particles)
        np.testing.assert_array_equal(a.w, b.w)
        assert a.n_used == b.n_used == 8


@pytest.mark.parametrize("cls", [ParticleFilter, FastSLAM])
def test_a_larger_scan_uses_its_strongest(cls: type) -> None:
    a, b = make(cls, None), make(cls, 5)
    for z in scans(12):
        strongest = np.full(M, np.nan)
        keep = np.argsort(-np.nan_to_num(z, nan=-np.inf), kind="stable")[:5]
        strongest[keep] = z[keep]
        a.predict([0.5, 0.2])
        b.predict([0.5, 0.2])
        a.update(strongest)
        assert b.update(z) == 5 and b.n_used == 5
        np.testing.assert_array_equal(a.particles, b.particles)
        np.testing.assert_array_equal(a.w, b.w)


def test_bad_values() -> None:
    for bad in (0, -1, 2.5, True, "30"):
        with pytest.raises(ValueError, match="max_readings"):
            make(ParticleFilter, bad)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="max_readings == 5 needs likelihood='db'"):
        ParticleFilter(np.zeros((3, 2)), n_particles=10, max_readings=5)


def test_the_phone_filter_holds_30_rows() -> None:
    from deeplocnet.runtime import phone
    from deeplocnet.runtime.apmap import APMap

    rng = np.random.default_rng(2)
    n = 300
    amap = APMap(bssids=[f"aa:bb:cc:dd:{i // 256:02x}:{i % 256:02x}" for i in range(n)],
                 positions=rng.uniform(0, 80, (n, 2)), ref_dbm=np.full(n, -40.0), exponent=np.full(n, 2.5),
                 residual_std_db=np.full(n, 5.0), count=np.full(n, 50), quality=["ok"] * n)
    kw = phone.filter_kwargs(amap, floor_map=None, bounds=[[0, 0], [80, 80]], start_xy=None,
                             n_particles=1000, seed=0)
    small = ParticleFilter(amap.positions, **kw)
    full = ParticleFilter(amap.positions, **{**kw, "max_readings": None})
    assert small.max_readings == phone.MAX_APS_PER_SCAN
    assert small.nbytes < full.nbytes / 5
