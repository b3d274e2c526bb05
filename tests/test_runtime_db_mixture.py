"""The dB likelihood's LOS/NLOS mixture per pair against float64 arithmetic: both forms (two logs
for the Student-t dofs of ROOT_POWER_DOFS, four logs otherwise), shapes, extremes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from deeplocnet.runtime import db_likelihood as dbl

F32 = np.float32
NLOS_LOSS = 10.0


def _model(dof: float | None, std: np.ndarray, nlos_std: float) -> dbl.DbModel:
    k = std.size
    return dbl.DbModel.build(ref_dbm=np.full(k, -40.0), path_loss_exponent=np.full(k, 2.0), db_std=std,
                             db_dof=dof, nlos_loss_db=NLOS_LOSS, nlos_db_std=nlos_std,
                             device_offset="none", offset_std_db=1.0, min_distance_m=0.5)


def _log_density(z: np.ndarray, var: np.ndarray, dof: float | None) -> np.ndarray:
    """float64 log-density without the 2 pi / gamma constants, as the runtime's (they cancel)."""
    if dof is None:
        return -0.5 * z**2 / var - 0.5 * np.log(var)
    return -(dof + 1) / 2 * np.log1p(z**2 / (dof * var)) - 0.5 * np.log(var)


def _truth(z: np.ndarray, p: np.ndarray, var: np.ndarray, varn: np.ndarray, dof: float | None) -> np.ndarray:
    a = _log_density(z, var, dof)
    b = _log_density(z + NLOS_LOSS, varn, dof)
    return np.logaddexp(np.log(p) + a, np.log1p(-p) + b)


def _run(dof: float | None, z: np.ndarray, p: np.ndarray, std: np.ndarray, nlos_std: float,
         per_pair: bool) -> tuple[np.ndarray, np.ndarray]:
    model = _model(dof, std, nlos_std)
    k, n = z.shape
    inv_var = (F32(1.0) / model.var)[:, None]
    inv_varn = np.full((k, 1), 1.0 / model.nlos_var, dtype=F32)
    if per_pair:                       # FastSLAM's (k, N) innovation variances
        scale = np.linspace(1.0, 3.0, n, dtype=F32)[None, :]
        inv_var = np.ascontiguousarray(inv_var / scale)
        inv_varn = np.ascontiguousarray(inv_varn / scale)
    z32, p32 = z.astype(F32), np.clip(p, dbl.P_FLOOR, 1 - dbl.P_FLOOR).astype(F32)
    out, t, u = (np.empty((k, n), dtype=F32) for _ in range(3))
    dbl._mixture(model, z32, p32, inv_var, inv_varn, out, t, u)
    var = 1.0 / np.broadcast_to(inv_var, z.shape).astype(np.float64)
    varn = 1.0 / np.broadcast_to(inv_varn, z.shape).astype(np.float64)
    return out, _truth(z32.astype(np.float64), p32.astype(np.float64), var, varn, dof)


@pytest.mark.parametrize("per_pair", [False, True])
@pytest.mark.parametrize("dof", [*dbl.ROOT_POWER_DOFS, 4.5, 30.0, None])
def test_mixture_matches_float64(dof: float | None, per_pair: bool) -> None:
    rng = np.random.default_rng(int(10 * (dof or 0)) + per_pair)
    k, n = 6, 400
    edges = np.tile([-200.0, -60, -10, -0.5, 0, 3, 40, 150], (k, 1))
    z = np.concatenate([rng.normal(-3.0, 12.0, (k, n - 8)), edges], axis=1)
    p = np.concatenate([rng.random((k, n - 3)), np.tile([0.0, 0.5, 1.0], (k, 1))], axis=1)
    std = np.array([0.05, 1.0, 3.0, 7.0, 12.0, 40.0])
    got, want = _run(dof, z, p, std, 8.0, per_pair)
    assert np.all(np.isfinite(got))
    # float32 work: a few ulps of the log-densities' size (|ll| reaches ~1e3 for std 0.05)
    close = dict(rtol=2e-6, atol=2e-5)
    if dof in dbl.ROOT_POWER_DOFS:
        np.testing.assert_allclose(got, want, **close)
    else:
        # the four-log form carries the larger branch's weight q as 1 - (1 - x) terms: at the
        # p floor (q ~ 1e-6) with a much smaller other branch it is off by up to ~q's ulp share
        mid = (p > 1e-3) & (p < 1 - 1e-3)
        np.testing.assert_allclose(got[mid], want[mid], **close)
        np.testing.assert_allclose(got, want, rtol=0, atol=0.1)


@pytest.mark.parametrize("dof", [*dbl.ROOT_POWER_DOFS, None])
def test_mixture_finite_at_extremes(dof: float | None) -> None:
    z = np.array([[-1e6, -1e4, 1e4, 1e6, 0.0]] * 3)
    p = np.array([[1e-9, 0.5, 1.0, 0.0, 0.5]] * 3)
    for std, nlos_std in ((np.array([0.01, 1.0, 1e4]), 0.05), (np.array([1e4, 1e-3, 5.0]), 1e4)):
        got, want = _run(dof, z, p, std, nlos_std, per_pair=False)
        assert np.all(np.isfinite(got)), (dof, got)
        big = np.abs(want) < 1e3           # where float64 is moderate, float32 follows it
        np.testing.assert_allclose(got[big], want[big], rtol=1e-5, atol=1e-3)


def test_two_log_form_is_used_only_for_its_dofs() -> None:
    assert all(float(d).is_integer() and 1 <= d <= 5 for d in dbl.ROOT_POWER_DOFS)
    for e in range(2, 13):                 # the power helper itself: t ** (e / 2)
        t = np.array([0.0, 1e-3, 0.7, 1.0, 2.5, 40.0], dtype=F32)
        u = np.empty_like(t)
        want = t.astype(np.float64) ** (e / 2)
        dbl._root_power(t, e, u)
        np.testing.assert_allclose(t, want, rtol=4e-6 * e)
        assert math.isfinite(float(t[-1]))


@pytest.mark.parametrize("dof", dbl.ROOT_POWER_DOFS)
def test_one_log_and_two_log_branches_agree(dof: float) -> None:
    """The Student-t mixture takes log(t / A^h) when every A of the call is at most
    MAX_ONE_LOG_A, else -h log A + log t: the same pairs through both branches (one huge
    residual in the call sends all of it to the second) agree to float32 rounding."""
    rng = np.random.default_rng(int(dof))
    k, n = 5, 300
    z = rng.normal(-3.0, 15.0, (k, n))
    p = rng.random((k, n))
    std = np.array([0.5, 2.0, 6.0, 7.0, 20.0])
    huge = np.concatenate([z, np.full((k, 1), 1e9)], axis=1)
    one, want = _run(dof, z, p, std, 8.0, per_pair=False)
    two, _ = _run(dof, huge, np.concatenate([p, np.full((k, 1), 0.5)], axis=1), std, 8.0, per_pair=False)
    a = 1 + z**2 / (dof * std[:, None] ** 2)
    assert a.max() <= dbl.MAX_ONE_LOG_A < 1 + 1e18 / (dof * std.max() ** 2)
    np.testing.assert_allclose(one, two[:, :n], rtol=2e-6, atol=2e-6)
    np.testing.assert_allclose(one, want, rtol=2e-6, atol=2e-5)
