"""Property-based layer over the runtime's public API (issue 18), bounded: each test
draws a few dozen examples (``max_examples`` below, no deadline) so the file runs in
seconds; ``DEEPLOCNET_HYPOTHESIS_EXAMPLES=2000`` runs it longer on demand.

Every input either raises a ``ValueError`` naming the parameter, or is one of the
documented skips, and after every call the estimate is finite with a symmetric
positive semi-definite covariance. The documented skips (runtime/_base.py):

* readings: NaN is "not heard"; inf, >= 0 dBm and <= -150 dBm are skipped and counted
  in ``rejected_readings``; a scan with nothing usable leaves the weights alone;
* motions: a finite step of any size is applied and the particles clipped to ``bounds``;
* ``initial_position`` outside ``bounds``: clipped into them.
"""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from deeplocnet.runtime import FastSLAM, ParticleFilter, RangingModel

EXAMPLES = int(os.environ.get("DEEPLOCNET_HYPOTHESIS_EXAMPLES", "25"))
SETTINGS = settings(max_examples=EXAMPLES, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

ODD = [math.nan, math.inf, -math.inf, 0.0, 5.0, -1e-300, -60.0, -80.0, -149.9, -150.0,
       -1e308, 1e308, -30.0, -95.0]


@st.composite
def ap_layouts(draw: Any) -> np.ndarray:
    dim = draw(st.sampled_from([2, 3]))
    m = draw(st.integers(1, 64))
    base = draw(st.lists(st.tuples(*[st.floats(-200, 200) for _ in range(dim)]), min_size=1, max_size=8))
    rows = [draw(st.sampled_from(base)) if draw(st.booleans())       # duplicates
            else tuple(draw(st.floats(-200, 200)) for _ in range(dim)) for _ in range(m)]
    return np.array(rows, dtype=float)


def check_estimate(f: ParticleFilter) -> None:
    mean, cov = f.estimate()
    assert mean.shape == (f.dim,) and cov.shape == (f.dim, f.dim)
    assert np.all(np.isfinite(mean)) and np.all(np.isfinite(cov))
    np.testing.assert_array_equal(cov, cov.T)
    scale = max(1.0, float(np.abs(cov).max()))
    assert float(np.linalg.eigvalsh(cov).min()) >= -1e-9 * scale
    if isinstance(f, FastSLAM):
        am, ac = f.ap_estimates()
        assert np.all(np.isfinite(am)) and np.all(np.isfinite(ac))


def expect_named(name: str, call: Any, *args: Any, **kw: Any) -> None:
    with pytest.raises(ValueError, match=name):
        call(*args, **kw)


# -- constructor arguments --------------------------------------------------------------
N_PARTICLES = [0, 1, 2, 7, 40, -3, 2.5, True, 10**7 + 1]
STDS = [3.0, 1e-9, 1e4, -1.0, 0.0, math.nan, math.inf, 2e4]


def bounds_for(kind: str, aps: np.ndarray) -> Any:
    lo, hi = aps.min(axis=0) - 5.0, aps.max(axis=0) + 5.0
    return {"none": None, "ok": [lo.tolist(), hi.tolist()], "inverted": [hi.tolist(), lo.tolist()],
            "degenerate": [lo.tolist(), lo.tolist()], "huge": [(lo - 1e7).tolist(), hi.tolist()],
            "nan": [[math.nan] * aps.shape[1], hi.tolist()]}[kind]


@SETTINGS
@given(aps=ap_layouts(), n=st.sampled_from(N_PARTICLES), mstd=st.sampled_from(STDS),
       motion=st.sampled_from(STDS), bkind=st.sampled_from(["none", "ok", "inverted", "degenerate",
                                                            "huge", "nan"]),
       start=st.sampled_from(["none", "inside", "outside", "nan", "far"]),
       fastslam=st.booleans(), seed=st.sampled_from([0, 1, -1, None]))
def test_constructor_named_error_or_valid(aps: np.ndarray, n: Any, mstd: float, motion: float,
                                          bkind: str, start: str, fastslam: bool, seed: Any) -> None:
    dim = aps.shape[1]
    bounds = bounds_for(bkind, aps)
    centre = aps.mean(axis=0)
    initial = {"none": None, "inside": centre, "outside": aps.max(axis=0) + 500.0,
               "nan": np.full(dim, math.nan), "far": np.full(dim, 2e6)}[start]
    bad = []
    if isinstance(n, bool) or not isinstance(n, int) or n <= 0 or n > 10**7:
        bad.append("n_particles")
    if not (math.isfinite(mstd) and 0 < mstd <= 1e4):
        bad.append("measurement_std")
    if not (math.isfinite(motion) and 0 < motion <= 1e4):
        bad.append("motion_std")
    if seed == -1:
        bad.append("seed")
    if bkind in ("inverted", "degenerate", "huge", "nan"):
        bad.append("bounds")
    if start in ("nan", "far"):
        bad.append("initial_position")
    cls = FastSLAM if fastslam else ParticleFilter
    kw: dict[str, Any] = dict(n_particles=n, measurement_std=mstd, motion_std=motion, bounds=bounds,
                              initial_position=initial, seed=seed)
    if bad:
        with pytest.raises(ValueError) as err:
            cls(aps, **kw)
        assert any(name in str(err.value) for name in bad), (bad, str(err.value))
        return
    f = cls(aps, **kw)
    check_estimate(f)
    if start == "outside":    # documented: clipped into the bounds
        lo, hi = f.bounds
        assert np.all(f.particles >= lo) and np.all(f.particles <= hi)


# -- readings and motions ---------------------------------------------------------------
def reading(draw: Any, m: int) -> tuple[Any, bool]:
    """A scan and whether it is well-formed (else: ValueError naming rssi_dbm)."""
    kind = draw(st.sampled_from(["odd", "normal", "list", "short", "long", "column", "text", "int"]))
    if kind == "odd":
        return np.array(draw(st.lists(st.sampled_from(ODD), min_size=m, max_size=m))), True
    if kind == "normal":
        return np.array(draw(st.lists(st.floats(-100, -20), min_size=m, max_size=m))), True
    if kind == "list":
        return draw(st.lists(st.sampled_from(ODD), min_size=m, max_size=m)), True
    if kind == "int":
        return np.array(draw(st.lists(st.integers(-120, 3), min_size=m, max_size=m))), True
    if kind == "short":
        return np.full(m - 1, -60.0), False
    if kind == "long":
        return np.full(m + 1, -60.0), False
    if kind == "column":
        return np.full((m, 1), -60.0), False
    return ["x"] * m, False


@st.composite
def operations(draw: Any, m: int, dim: int) -> list[tuple[str, Any, bool]]:
    ops = []
    for _ in range(draw(st.integers(1, 14))):     # up to 14: past the kidnap test's 10-scan warm-up
        op = draw(st.sampled_from(["update", "update", "predict", "step", "odometry", "reset"]))
        if op == "update":
            r, ok = reading(draw, m)
            ops.append(("update", r, ok))
        elif op == "predict":
            v = draw(st.sampled_from([0.0, 1.0, -3.0, 1e6, 1e300, 1e308, math.nan, math.inf]))
            wrong = draw(st.booleans()) and draw(st.booleans())
            delta = np.full(dim + 1 if wrong else dim, v)
            ops.append(("predict", delta, not wrong and math.isfinite(v)))
        elif op == "step":
            length = draw(st.sampled_from([0.0, 0.7, 1e300, -1.0, math.nan, math.inf]))
            heading = draw(st.sampled_from([0.0, 2.0, 1e300, math.nan]))
            ok = math.isfinite(length) and length >= 0 and math.isfinite(heading)
            ops.append(("step", (length, heading), ok))
        elif op == "odometry":
            v = draw(st.sampled_from([0.0, 0.5, -2.0, 1e300, math.nan, -math.inf]))
            ops.append(("odometry", (v, 0.1, 0.05), math.isfinite(v)))
        else:
            where = draw(st.sampled_from(["none", "centre", "nan", "far"]))
            ops.append(("reset", where, where in ("none", "centre")))
    return ops


NAMES = {"update": "rssi_dbm", "predict": "delta", "step": "length|heading", "odometry": "forward",
         "reset": "initial_position"}


def apply(f: ParticleFilter, op: str, arg: Any, aps: np.ndarray) -> Any:
    """The call ``op`` stands for, not yet made."""
    if op == "update":
        return lambda: f.update(arg)
    if op == "predict":
        return lambda: f.predict(arg)
    if op == "step":
        return lambda: f.predict_step(*arg)
    if op == "odometry":
        return lambda: f.predict_odometry(*arg)
    dim = aps.shape[1]
    start = {"none": None, "centre": aps.mean(axis=0), "nan": np.full(dim, math.nan),
             "far": np.full(dim, 5e6)}[arg]
    return lambda: f.reset(initial_position=start)


@pytest.mark.parametrize("fastslam", [False, True])
@pytest.mark.parametrize("db", [False, True])
@pytest.mark.parametrize("kidnap", [False, True])
@pytest.mark.parametrize("per_ap", [False, True], ids=["shared_ranging", "per_ap_ranging"])
@settings(SETTINGS, max_examples=max(1, EXAMPLES // 3))
@given(data=st.data(), aps=ap_layouts(), n=st.sampled_from([1, 2, 30]))
def test_inputs_named_error_or_documented_skip(data: Any, aps: np.ndarray, n: int, fastslam: bool,
                                               db: bool, kidnap: bool, per_ap: bool) -> None:
    """The filter's flags by parametrize (every combination runs: hypothesis' draws from a
    few dozen examples left per-AP ranging with kidnap detection untried, where a broadcast
    bug was), the inputs by hypothesis."""
    m, dim = aps.shape
    cls = FastSLAM if fastslam else ParticleFilter
    ranging = RangingModel(tx_power_dbm=np.linspace(-3.0, 3.0, m)) if per_ap else None
    f = cls(aps, n_particles=n, seed=0, likelihood="db" if db else "range", ranging=ranging,
            kidnap_detection=kidnap)
    check_estimate(f)
    for op, arg, ok in data.draw(operations(m, dim)):
        call = apply(f, op, arg, aps)
        if ok:
            rejected = f.rejected_readings
            out = call()
            if op == "update":
                r = np.asarray(arg, dtype=float)
                heard = ~np.isnan(r)
                usable = heard & np.isfinite(r) & (r < 0) & (r > -150)
                assert out == int(usable.sum())
                assert f.rejected_readings - rejected == int((heard & ~usable).sum())
        else:
            expect_named(NAMES[op], call)
        check_estimate(f)
        assert f.w.sum() == pytest.approx(1.0)
        lo, hi = f.bounds
        assert np.all(f.particles >= lo) and np.all(f.particles <= hi)
