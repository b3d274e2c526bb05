"""RangingModel: FSPL against the closed form (NOTES erratum 2), the inverse, per-AP parameters."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from deeplocnet.runtime import RangingModel, free_space_loss_db


def fspl_closed_form(d_m: float, f_mhz: float) -> float:
    # PL_dB = 20 log10(d_km) + 20 log10(f_MHz) + 32.44, written out by hand
    return 20.0 * math.log10(d_m / 1000.0) + 20.0 * math.log10(f_mhz) + 32.44


@pytest.mark.parametrize("f_mhz", [2412.0, 2437.0, 5180.0])
@pytest.mark.parametrize("d_m", [1.0, 10.0])
def test_fspl_at_1m_and_10m_matches_closed_form(d_m: float, f_mhz: float) -> None:
    rm = RangingModel(tx_power_dbm=0.0, path_loss_exponent=2.0, frequency_mhz=f_mhz)
    expected_rssi = 0.0 - fspl_closed_form(d_m, f_mhz)
    assert float(rm.rssi(d_m)) == pytest.approx(expected_rssi, abs=1e-9)
    assert float(rm.distance(expected_rssi)) == pytest.approx(d_m, rel=1e-12)
    assert float(free_space_loss_db(d_m, f_mhz)) == pytest.approx(fspl_closed_form(d_m, f_mhz), abs=1e-9)


def test_fspl_numbers_by_hand() -> None:
    # 2437 MHz: FSPL(1 m) = -60 + 67.7368 + 32.44 = 40.1768 dB; 10 m adds 20 dB
    rm = RangingModel()
    assert float(rm.rssi(1.0)) == pytest.approx(-40.1768, abs=1e-3)
    assert float(rm.rssi(10.0)) == pytest.approx(-60.1768, abs=1e-3)
    assert float(rm.distance(-60.0)) == pytest.approx(9.798, abs=1e-3)


def test_paper_printed_formula_is_not_what_we_compute() -> None:
    # the paper's garbled d = 1/20 * 10^(|RSSI| - K - 20 log10 f) is absurd at -60 dBm (4e-42 m);
    # what we compute is FSPL solved for d: d_km = 10^((|RSSI| - K - 20 log10 f) / 20), 9.798 m
    rm = RangingModel()
    garbled = 1 / 20 * 10 ** (60 - 32.44 - 20 * math.log10(2437))
    fixed_km = 10 ** ((60 - 32.44 - 20 * math.log10(2437)) / 20)
    assert garbled < 1e-40 and fixed_km * 1000.0 == pytest.approx(9.798, abs=1e-3)
    assert float(rm.distance(-60.0)) == pytest.approx(fixed_km * 1000.0, rel=1e-12)
    for level in (-35.0, -80.0, -95.0):       # the erratum holds across the range, not at one point
        want_km = 10 ** ((-level - 32.44 - 20 * math.log10(2437)) / 20)
        assert float(rm.distance(level)) == pytest.approx(want_km * 1000.0, rel=1e-12)


def test_log_distance_form_for_other_exponents() -> None:
    rm = RangingModel(tx_power_dbm=20.0, path_loss_exponent=3.0, reference_loss_db=40.0)
    # RSSI = P - PL0 - 10 n log10(d / d0)
    assert float(rm.rssi(1.0)) == pytest.approx(-20.0)
    assert float(rm.rssi(10.0)) == pytest.approx(-50.0)
    assert float(rm.distance(-80.0)) == pytest.approx(100.0)


def test_vectorised_per_ap_parameters() -> None:
    f = np.array([2412.0, 2437.0, 5180.0, 5745.0])
    tx = np.array([0.0, 3.0, -2.0, 10.0])
    rm = RangingModel(tx_power_dbm=tx, frequency_mhz=f)
    r = np.array([-55.0, -60.0, -70.0, -65.0])
    d = rm.distance(r)
    assert d.shape == (4,)
    for j in range(4):
        expected_km = 10 ** ((tx[j] - r[j] - 32.44 - 20 * math.log10(f[j])) / 20)
        assert d[j] == pytest.approx(expected_km * 1000.0, rel=1e-12)
    # a batch of scans (T, M) broadcasts against per-AP parameters
    assert rm.distance(np.tile(r, (3, 1))).shape == (3, 4)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(x=st.floats(min_value=-120.0, max_value=-20.0),
       n=st.floats(min_value=1.5, max_value=4.5),
       f=st.floats(min_value=2400.0, max_value=6000.0),
       tx=st.floats(min_value=-10.0, max_value=30.0))
def test_rssi_of_distance_is_identity(x: float, n: float, f: float, tx: float) -> None:
    rm = RangingModel(tx_power_dbm=tx, path_loss_exponent=n, frequency_mhz=f)
    d = float(rm.distance(x))
    if d > rm.min_distance_m:  # above the clamp the inverse is exact
        assert float(rm.rssi(d)) == pytest.approx(x, abs=1e-9)
    else:
        assert d == rm.min_distance_m


@settings(max_examples=200, deadline=None, derandomize=True)
@given(d=st.floats(min_value=0.0, max_value=5000.0),
       n=st.floats(min_value=1.5, max_value=4.5),
       f=st.floats(min_value=2400.0, max_value=6000.0))
def test_distance_of_rssi_is_identity_within_clamp(d: float, n: float, f: float) -> None:
    rm = RangingModel(path_loss_exponent=n, frequency_mhz=f)
    back = float(rm.distance(rm.rssi(d)))
    assert back == pytest.approx(max(d, rm.min_distance_m), rel=1e-9)


@pytest.mark.parametrize("kw, name", [
    ({"path_loss_exponent": 0.0}, "path_loss_exponent"),
    ({"frequency_mhz": -1.0}, "frequency_mhz"),
    ({"tx_power_dbm": float("nan")}, "tx_power_dbm"),
    ({"min_distance_m": 0.0}, "min_distance_m"),
    ({"reference_distance_m": -1.0}, "reference_distance_m"),
    ({"reference_loss_db": float("inf")}, "reference_loss_db"),
])
def test_bad_parameters(kw: dict[str, float], name: str) -> None:
    with pytest.raises(ValueError, match=name):
        RangingModel(**kw)  # type: ignore[arg-type]
