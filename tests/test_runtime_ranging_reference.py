"""Ranging with a reference distance other than 1 m, and mix's distance floor near an AP.

Issue 18: every ranging test used d0 = 1 m, so a model that ignored ``d0`` (or computed
the free-space ``PL0`` at 1 m whatever ``d0``) passed; and no reference case put a
particle next to an AP, where mix's NLOS branch floors ``de`` at 0.05 m. The expected
values here are written out by hand (the arithmetic is in the comments), not computed
through the code under test.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from deeplocnet.runtime import Classifier, ParticleFilter, RangingModel
from deeplocnet.runtime.nlos_range import NLOSRange

LOG10_2400 = 3.380211241711606      # log10(2400), so 20 log10(2400) = 67.60422483


def test_explicit_reference_loss_at_4m() -> None:
    # RSSI = P - PL0 - 10 n log10(d / d0) with P = 20, PL0 = 50, n = 3, d0 = 4
    rm = RangingModel(tx_power_dbm=20.0, path_loss_exponent=3.0, reference_loss_db=50.0,
                      reference_distance_m=4.0)
    assert float(rm.rssi(4.0)) == pytest.approx(-30.0, abs=1e-12)    # at d0: P - PL0
    assert float(rm.rssi(40.0)) == pytest.approx(-60.0, abs=1e-12)   # 10x d0: 30 dB more
    assert float(rm.rssi(0.4)) == pytest.approx(0.0, abs=1e-12)      # d0 / 10: 30 dB less
    assert float(rm.distance(-60.0)) == pytest.approx(40.0, rel=1e-12)
    assert float(rm.distance(-90.0)) == pytest.approx(400.0, rel=1e-12)  # 4 * 10^(60/30)
    assert float(rm.distance(-30.0)) == pytest.approx(4.0, rel=1e-12)


def test_free_space_reference_loss_at_10m() -> None:
    # PL0 = FSPL(10 m, 2400 MHz) = 20 log10(0.01) + 20 log10(2400) + 32.44 = -40 + 67.60422 + 32.44
    pl0 = -40.0 + 20.0 * LOG10_2400 + 32.44                      # 60.04422 dB
    rm = RangingModel(tx_power_dbm=0.0, path_loss_exponent=3.0, frequency_mhz=2400.0,
                      reference_distance_m=10.0)
    assert float(rm.reference_loss_db) == pytest.approx(pl0, abs=1e-9)
    # n = 3 beyond d0: 100 m is one decade past 10 m, 30 dB more: -90.04422 dBm
    assert float(rm.rssi(100.0)) == pytest.approx(-pl0 - 30.0, abs=1e-9)
    assert float(rm.distance(-pl0 - 30.0)) == pytest.approx(100.0, rel=1e-12)
    assert float(rm.distance(-pl0 + 15.0)) == pytest.approx(10.0 * 10 ** -0.5, rel=1e-12)  # 3.162 m
    # with d0 = 1 m the same exponent gives another number (-100.04 dBm): d0 matters
    assert float(RangingModel(path_loss_exponent=3.0, frequency_mhz=2400.0).rssi(100.0)) == pytest.approx(
        -(-60.0 + 20.0 * LOG10_2400 + 32.44) - 60.0, abs=1e-9)


@pytest.mark.parametrize("d0", [0.5, 3.0, 10.0])
def test_free_space_exponent_is_fspl_whatever_d0(d0: float) -> None:
    # n = 2 with the free-space PL0 at d0 is exactly FSPL at d: d0 cancels out
    rm = RangingModel(frequency_mhz=2400.0, reference_distance_m=d0)
    for d, fspl in ((1.0, -60.0 + 20 * LOG10_2400 + 32.44), (50.0, 20 * math.log10(0.05) + 20 * LOG10_2400
                                                              + 32.44)):
        assert float(rm.rssi(d)) == pytest.approx(-fspl, abs=1e-9)
        assert float(rm.distance(-fspl)) == pytest.approx(d, rel=1e-12)


def test_per_ap_parameters_with_d0() -> None:
    # PL0 = [40, 45, 50] at d0 = 2 m, n = [2, 3, 4], P = 0: RSSI(20 m) = -PL0 - 10 n
    rm = RangingModel(path_loss_exponent=[2.0, 3.0, 4.0], reference_loss_db=[40.0, 45.0, 50.0],
                      reference_distance_m=2.0)
    np.testing.assert_allclose(rm.rssi(20.0), [-60.0, -75.0, -90.0], atol=1e-12)
    np.testing.assert_allclose(rm.distance([-60.0, -75.0, -90.0]), [20.0, 20.0, 20.0], rtol=1e-12)
    np.testing.assert_allclose(rm.distance([-40.0, -45.0, -50.0]), [2.0, 2.0, 2.0], rtol=1e-12)


def test_filter_ranges_through_d0() -> None:
    """The filter turns dBm into metres with the model's d0: one AP, one reading, nc,
    the log-weights are -(dr - de)^2 / (2 sigma^2) with dr = 40 m written out above."""
    rm = RangingModel(tx_power_dbm=20.0, path_loss_exponent=3.0, reference_loss_db=50.0,
                      reference_distance_m=4.0)
    f = ParticleFilter([[0.0, 0.0]], n_particles=200, ranging=rm, measurement_std=5.0,
                       bounds=[[-60.0, -60.0], [60.0, 60.0]], seed=1, resample_threshold=1e-9)
    pos = f.particles.copy()
    f.update([-60.0])
    ll = -((40.0 - np.linalg.norm(pos, axis=1)) ** 2) / (2 * 25.0)
    np.testing.assert_allclose(f.logw, ll - ll.max(), atol=2e-3)


# -- mix near an AP: the NLOS branch floors de at 0.05 m --------------------------------

P_LOS = 0.2


class Constant(Classifier):
    meta: dict[str, Any] = {}

    def p_los(self, de: Any, dr: Any, out: NDArray[np.float32] | None = None) -> NDArray[np.float32]:
        if out is None:
            out = np.empty(np.broadcast_shapes(np.shape(de), np.shape(dr)), dtype=np.float32)
        out.fill(P_LOS)
        return out


class ConstantLearned(Constant):
    nlos_range = NLOSRange(mu=(0.5, 0.1), log_sigma=(-0.4, 0.05), de_min=0.01, de_max=50.0)


def mix_loglik_by_hand(de: float, dr: float, var: float, learned: NLOSRange | None) -> float:
    """measurement.py's mix density, written from its docstring, one pair in float64."""
    los = math.log(P_LOS) - (dr - de) ** 2 / (2 * var) - 0.5 * math.log(var)
    de_q = max(de, 0.05)                                   # the floor under test
    if learned is None:
        mu, sigma = 0.7, 0.6
    else:
        x = math.log(min(max(de_q, learned.de_min), learned.de_max))
        mu = learned.mu[0] + learned.mu[1] * x
        sigma = math.exp(learned.log_sigma[0] + learned.log_sigma[1] * x)
    z = (math.log(dr / de_q) - mu) / sigma
    nlos = math.log(1 - P_LOS) - z * z / 2 - math.log(sigma) - math.log(dr)
    return float(np.logaddexp(los, nlos))


@pytest.mark.parametrize("model", ["fixed", "learned"])
def test_mix_floors_de_for_particles_right_next_to_an_ap(model: str) -> None:
    rm = RangingModel()
    dr = 1.0                                               # the reading: 1 m from the AP
    clf = ConstantLearned() if model == "learned" else Constant()
    f = ParticleFilter([[0.0, 0.0]], n_particles=600, mode="mix", classifier=clf, nlos_model=model,
                       ranging=rm, measurement_std=0.2, bounds=[[-0.3, -0.3], [0.3, 0.3]], seed=2,
                       resample_threshold=1e-9)
    pos = f.particles.copy()
    de = np.linalg.norm(pos, axis=1)
    assert (de < 0.05).sum() >= 5 and (de < 0.02).sum() >= 1   # some particles inside the floor
    f.update([float(rm.rssi(dr))])
    assert f.n_resamples == 0
    learned = clf.nlos_range if model == "learned" else None
    ll = np.array([mix_loglik_by_hand(float(d), dr, 0.04, learned) for d in de])
    got = f.logw - f.logw.max()
    want = ll - ll.max()
    np.testing.assert_allclose(got, want, atol=5e-3)
