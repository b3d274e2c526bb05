"""Propagation against closed forms and the statistics it was asked to have."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from deeplocnet.sim.layout import Layout, load_layout
from deeplocnet.sim.propagation import (
    Ar1Shadowing,
    PropagationParams,
    Propagator,
    ShadowingField,
    fading_gain_db,
    simulate_rssi,
)
from deeplocnet.sim.trajectory import random_positions

QUIET = PropagationParams(shadowing_sigma_db=0.0, shadowing_sigma_nlos_db=0.0, fading=False,
                          quantize=False, sensitivity_dbm=-200.0)


def fspl_closed_form(d_m: float, f_mhz: float) -> float:
    return 20 * math.log10(d_m / 1000.0) + 20 * math.log10(f_mhz) + 32.44


@pytest.fixture(scope="module")
def office(shared_data: Path) -> Layout:
    d = shared_data / "layouts"
    return load_layout(d / "TA-Office.lay", d / "TA-Office.ini")


@pytest.fixture(scope="module")
def defstr(shared_data: Path) -> Layout:
    d = shared_data / "layouts"
    return load_layout(d / "defstr.lay", d / "defstr.ini")


def test_fspl_at_1_and_10_m(office: Layout) -> None:
    prop = Propagator(office, QUIET)
    ap = office.ap_pos[1]                                  # AP2, in the corridor: LOS along it
    rx = np.array([ap + [1.0, 0, 0], ap + [10.0, 0, 0], ap + [0, 0, 1.0]])
    links = prop.links(rx)
    assert links.los[:, 1].all()
    f = office.ap_freq_mhz[1]
    expect = [-fspl_closed_form(1.0, f), -fspl_closed_form(10.0, f), -fspl_closed_form(1.0, f)]
    np.testing.assert_allclose(links.mean_rssi_dbm[:, 1], expect, atol=1e-9)
    assert expect[0] == pytest.approx(-40.27, abs=0.01)     # 2462 MHz at 1 m, P_tx = 0 dBm
    rssi, _ = prop.scan(rx, np.random.default_rng(0))
    np.testing.assert_allclose(rssi[:, 1], expect, atol=1e-9)


def test_wall_losses_add_and_quantise(office: Layout) -> None:
    prop = Propagator(office, QUIET)
    rx = random_positions(office, 300, np.random.default_rng(1))
    links = prop.links(rx)
    per_wall = office.wall_loss_db(2462.0)[office.blocks][0]
    d = np.maximum(links.distance_m, 0.1)
    free = -np.vectorize(fspl_closed_form)(d, 2462.0)
    np.testing.assert_allclose(links.mean_rssi_dbm, free - links.n_walls * per_wall, atol=1e-9)
    q = Propagator(office, QUIET.replace(quantize=True, sensitivity_dbm=-80.0))
    r, _ = q.scan(rx, np.random.default_rng(0))
    ok = np.isfinite(r)
    assert np.all(r[ok] == np.round(r[ok])) and np.all(r[ok] >= -80)
    np.testing.assert_array_equal(ok, np.floor(links.mean_rssi_dbm + 0.5) >= -80)


def test_los_excess_centred_on_zero_and_nlos_lower(office: Layout) -> None:
    rng = np.random.default_rng(2)
    rx = random_positions(office, 6000, rng)
    prop = Propagator(office)
    rssi, los = prop.scan(rx, rng)
    d = np.linalg.norm(rx[:, None, :] - office.ap_pos[None], axis=2)
    excess = rssi - (-np.vectorize(fspl_closed_form)(np.maximum(d, 0.1), 2462.0))
    ok = np.isfinite(excess)
    e_los, e_nlos = excess[ok & los], excess[ok & ~los]
    assert e_los.size > 2000 and e_nlos.size > 2000
    assert abs(np.median(e_los)) <= 0.5 and abs(e_los.mean()) <= 0.5
    assert e_nlos.mean() < e_los.mean() - 5.0


def test_shadowing_spread_is_what_was_asked(office: Layout) -> None:
    rng = np.random.default_rng(3)
    params = QUIET.replace(shadowing_sigma_db=3.0, shadowing_sigma_nlos_db=6.0)
    prop = Propagator(office, params)
    rx = random_positions(office, 20000, rng)
    links = prop.links(rx)
    rssi, los = prop.scan(rx, rng)
    resid = rssi - links.mean_rssi_dbm
    assert np.std(resid[los]) == pytest.approx(3.0, rel=0.03)
    assert np.std(resid[~los]) == pytest.approx(6.0, rel=0.03)
    # The field: unit variance over realisations, exponential correlation in space.
    d_corr = 4.0
    pts = np.array([[10.0, 7.0, 1.2], [12.0, 7.0, 1.2], [18.0, 7.0, 1.2]])
    vals = np.stack([ShadowingField(1, rng, decorrelation_distance_m=d_corr)(pts)[:, 0]
                     for _ in range(4000)])
    assert vals.std(axis=0) == pytest.approx([1, 1, 1], rel=0.05)
    c = np.corrcoef(vals.T)
    assert c[0, 1] == pytest.approx(math.exp(-2 / d_corr), abs=0.06)
    assert c[0, 2] == pytest.approx(math.exp(-8 / d_corr), abs=0.06)
    # A field revisited gives the same value.
    f = ShadowingField(3, rng)
    np.testing.assert_array_equal(f(pts), f(pts))


def test_ar1_shadowing_follows_gudmundson() -> None:
    rng = np.random.default_rng(4)
    ar = Ar1Shadowing(2, rng, decorrelation_distance_m=5.0)
    path = np.column_stack([np.arange(20000) * 1.0, np.zeros(20000), np.ones(20000)])
    s = ar(path)
    assert s.std(axis=0) == pytest.approx([1, 1], rel=0.05)
    lag1 = np.corrcoef(s[:-1, 0], s[1:, 0])[0, 1]
    assert lag1 == pytest.approx(math.exp(-1 / 5.0), abs=0.02)


def test_fading_rician_los_rayleigh_nlos() -> None:
    rng = np.random.default_rng(5)
    n = 200_000
    for samples in (1, 4):
        g_los = fading_gain_db(np.ones(n, bool), rng, k_db=6.0, samples=samples)
        g_nlos = fading_gain_db(np.zeros(n, bool), rng, k_db=6.0, samples=samples)
        # Unit mean power; Rayleigh spreads more than Rician; averaging narrows both.
        assert np.mean(10 ** (g_los / 10)) == pytest.approx(1.0, rel=0.01)
        assert np.mean(10 ** (g_nlos / 10)) == pytest.approx(1.0, rel=0.01)
        assert g_nlos.std() > 1.5 * g_los.std()
    # One Rayleigh sample: power is exponential, 10 log10 has sd 5.57 dB.
    one = fading_gain_db(np.zeros(n, bool), rng, k_db=6.0, samples=1)
    assert one.std() == pytest.approx(5.57, rel=0.02)
    four = fading_gain_db(np.zeros(n, bool), rng, k_db=6.0, samples=4)
    assert four.std() < 0.5 * one.std()


def test_scan_is_seeded_and_fast_shape(office: Layout) -> None:
    rx = random_positions(office, 5, np.random.default_rng(0))
    a = simulate_rssi(office, rx, rng=np.random.default_rng(9))
    b = simulate_rssi(office, rx, rng=np.random.default_rng(9))
    np.testing.assert_array_equal(a[0], b[0])
    assert a[0].shape == (5, office.n_aps) and a[1].dtype == bool
    c = simulate_rssi(office, rx, rng=np.random.default_rng(10))
    assert not np.array_equal(np.nan_to_num(a[0]), np.nan_to_num(c[0]))


def test_sensitivity_floor_gives_nan(defstr: Layout) -> None:
    prop = Propagator(defstr, PropagationParams(sensitivity_dbm=-50.0))
    rx = random_positions(defstr, 500, np.random.default_rng(0))
    rssi, _ = prop.scan(rx, np.random.default_rng(1))
    assert np.isnan(rssi).any() and np.nanmin(rssi) >= -50.0


@pytest.mark.parametrize(("field", "value", "msg"), [
    ("shadowing_sigma_db", -1.0, "shadowing_sigma_db == -1.0"),
    ("path_loss_exponent", 0.0, "path_loss_exponent == 0.0"),
    ("scan_samples", 0, "scan_samples == 0"),
    ("decorrelation_distance_m", float("nan"), "decorrelation_distance_m == nan"),
])
def test_params_validated(field: str, value: float, msg: str) -> None:
    with pytest.raises(ValueError, match=msg):
        PropagationParams(**{field: value})
    with pytest.raises(ValueError, match="unknown propagation parameter"):
        PropagationParams().replace(sigma=3)
