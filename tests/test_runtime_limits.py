"""Physical ranges at the filters' door (issue 18): each limit of runtime/_checks.py is a
ValueError naming the parameter, and the value just inside the limit is accepted.

Before, positions above about 1e154, stds above about 2e19, n_particles of 1e9 or 2^62
were accepted and ended in NaN, MemoryError or numpy's unnamed error, and seed=-1 gave
numpy's "expected non-negative integer" without naming the parameter.
"""

from __future__ import annotations

import numpy as np
import pytest

from deeplocnet.runtime import FastSLAM, ParticleFilter, _checks

APS = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
FILTERS = [ParticleFilter, FastSLAM]

BAD = [
    ("seed", dict(seed=-1)),
    ("n_particles", dict(n_particles=10**7 + 1)),
    ("n_particles", dict(n_particles=2**62)),
    ("n_particles x n_aps", dict(n_particles=10**7, aps=np.zeros((11, 2)))),
    ("aps", dict(aps=[[0.0, 0.0], [1.0000001e6, 0.0]])),
    ("aps", dict(aps=[[0.0, 0.0], [1e300, 0.0]])),
    ("bounds", dict(bounds=[[-2e6, 0.0], [0.0, 1.0]])),
    ("initial_position", dict(initial_position=[0.0, -1e154])),
    ("measurement_std", dict(measurement_std=1.01e4)),
    ("measurement_std", dict(measurement_std=[3.0, 3.0, 2e19])),
    ("motion_std", dict(motion_std=1e200)),
    ("sensing_range", dict(sensing_range=1e308)),
    ("initial_std", dict(initial_std=2e6)),
]


@pytest.mark.parametrize("cls", FILTERS)
@pytest.mark.parametrize(("name", "kw"), BAD)
def test_out_of_range_is_a_named_error(cls: type, name: str, kw: dict) -> None:
    kw = dict(kw)
    aps = kw.pop("aps", APS)
    with pytest.raises(ValueError, match=name.replace(" ", r"\s")):
        cls(aps, n_particles=kw.pop("n_particles", 10), **kw)


def test_fastslam_ap_std() -> None:
    with pytest.raises(ValueError, match="ap_std"):
        FastSLAM(APS, n_particles=10, ap_std=1e5)


@pytest.mark.parametrize("cls", FILTERS)
def test_just_inside_is_accepted(cls: type) -> None:
    aps = np.array([[-1e6, 0.0], [1e6, 0.0], [0.0, 1e6]])
    f = cls(aps, n_particles=20, seed=0, measurement_std=1e4, motion_std=1e4, sensing_range=1e4,
            initial_std=1e6, bounds=[[-1e6, -1e6], [1e6, 1e6]], initial_position=[1e6, -1e6])
    f.predict([1.0, 1.0])
    f.update([-60.0, -70.0, np.nan])
    mean, cov = f.estimate()
    assert np.all(np.isfinite(mean)) and np.all(np.isfinite(cov))


@pytest.mark.parametrize("cls", FILTERS)
def test_per_call_and_reset_limits(cls: type) -> None:
    f = cls(APS, n_particles=10, seed=0)
    with pytest.raises(ValueError, match="motion_std"):
        f.predict([1.0, 0.0], motion_std=1e5)
    with pytest.raises(ValueError, match="initial_position"):
        f.reset(initial_position=[5e6, 0.0])
    with pytest.raises(ValueError, match="initial_std"):
        f.reset(initial_std=1e7)


def test_limits_no_wider_than_the_bridge() -> None:
    from deeplocnet.android_stub import protocol
    assert _checks.MAX_COORD_M >= protocol.MAX_COORD_M
    for key in ("sensing_range", "measurement_std", "ap_std"):
        assert protocol.CONFIG_LIMITS[key][1] <= _checks.MAX_STD_M
    assert protocol.MAX_PAIRS <= _checks.MAX_PAIRS
