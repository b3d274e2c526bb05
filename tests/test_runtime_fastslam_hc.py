"""``hc_nlos="branch"`` (dB likelihood): a pair hc calls NLOS weighed by the NLOS branch instead
of dropped, against a per-particle float64 loop, in FastSLAM (the map still refined from the LOS
calls only) and in the ParticleFilter (the same loop on an exact map: P = 0); ``"drop"`` (the
default) is the paper's hc."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from deeplocnet.runtime import FastSLAM, ParticleFilter
from tests.analytic import AnalyticClassifier, p_los_ref

LN10 = math.log(10.0)
L_NLOS, STD_NLOS = 4.0, 7.0


def scenario(m: int = 7, seed: int = 11) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    aps = rng.uniform(0, 30, (m, 2))
    truth = rng.uniform(5, 25, 2)
    ref = rng.uniform(-45.0, -35.0, m)
    expo = rng.uniform(1.8, 3.0, m)
    d = np.maximum(np.linalg.norm(aps - truth, axis=1), 1.0)
    rssi = ref - 10 * expo * np.log10(d) + rng.normal(0, 3, m) - 12.0 * (rng.random(m) < 0.5)
    rssi[0] = np.nan                                      # not heard
    return {"aps": aps, "ref": ref, "expo": expo, "std": rng.uniform(3.0, 6.0, m), "rssi": rssi}


def make(sc: dict[str, Any], mode: str = "hc", hc_nlos: str = "drop", dof: float | None = None,
         offset: str = "none", hard: bool = False, **kw: Any) -> FastSLAM:
    return FastSLAM(sc["aps"], ap_std=np.linspace(1.0, 3.0, len(sc["aps"])), hc_nlos=hc_nlos,
                    n_particles=40, mode=mode, likelihood="db", classifier=AnalyticClassifier(hard),
                    ref_dbm=sc["ref"], path_loss_exponent=sc["expo"], db_std=sc["std"], db_dof=dof,
                    nlos_loss_db=L_NLOS, nlos_db_std=STD_NLOS, device_offset=offset,
                    offset_std_db=5.0, resample_threshold=1e-9, seed=2, **kw)


def kern(z: float, var: float, dof: float | None) -> float:
    if dof is None:
        return -z * z / (2 * var)
    return -(dof + 1) / 2 * math.log(1 + z * z / (dof * var))


def loop(particles: NDArray[Any], w_prev: NDArray[Any], means: NDArray[Any], covs: NDArray[Any],
         sc: dict[str, Any], dof: float | None, tau2: float | None,
         ) -> tuple[NDArray[Any], NDArray[Any], NDArray[Any]]:
    """hc with the NLOS branch, one particle and one AP at a time (float64): each heard pair
    weighs ``log N(z; 0, S)`` if the classifier calls it LOS, ``log N(z + L; 0, S_n)`` if
    NLOS (normalised densities; the offset, if any, precision-weighted over both kinds);
    the EKF updates the LOS calls' APs with ``r = var``."""
    means, covs = means.copy(), covs.copy()
    r = sc["rssi"]
    heard = [j for j in range(len(r)) if math.isfinite(r[j])]
    geo = {}
    for i, x in enumerate(particles):
        for j in heard:
            mu, P = means[i, j], covs[i, j]
            d = float(np.linalg.norm(mu - x))
            dc = max(d, 1.0)
            H = (-10 * sc["expo"][j] / LN10 * (mu - x) / dc**2) if d >= 1.0 else np.zeros(2)
            e = float(r[j] - (sc["ref"][j] - 10 * sc["expo"][j] * math.log10(dc)))
            geo[i, j] = (d, H, float(H @ P @ H), e, float(sc["std"][j] ** 2))
    b_scan = 0.0
    if tau2 is not None:                                  # the classifier's dr: LOS-only offsets
        for i in range(len(particles)):
            prec = [1 / (geo[i, j][2] + geo[i, j][4]) for j in heard]
            den = 1 / tau2 + sum(prec)
            b_scan += w_prev[i] * sum(w * geo[i, j][3] for w, j in zip(prec, heard, strict=True)) / den
    dr = {j: max(10 ** ((sc["ref"][j] - (r[j] - b_scan)) / (10 * sc["expo"][j])), 0.05) for j in heard}
    logw = np.log(w_prev)
    for i in range(len(particles)):
        los = {j: p_los_ref(geo[i, j][0], dr[j]) >= 0.5 for j in heard}
        S = {j: geo[i, j][2] + (geo[i, j][4] if los[j] else STD_NLOS**2) for j in heard}
        shift = {j: 0.0 if los[j] else L_NLOS for j in heard}
        b, extra = 0.0, 0.0
        if tau2 is not None:
            den = 1 / tau2 + sum(1 / S[j] for j in heard)
            b = sum((geo[i, j][3] + shift[j]) / S[j] for j in heard) / den
            extra = -b * b / (2 * tau2) - 0.5 * math.log(tau2 * den)
        logw[i] += extra + sum(kern(geo[i, j][3] - b + shift[j], S[j], dof) - 0.5 * math.log(S[j])
                               for j in heard)
        for j in heard:
            if not los[j]:
                continue
            _, H, hph, e, var = geo[i, j]
            P = covs[i, j]
            K = P @ H / (hph + var)
            means[i, j] = means[i, j] + K * (e - b)
            covs[i, j] = P - np.outer(K, K) * (hph + var)
    w = np.exp(logw - logw.max())
    return w / w.sum(), means, covs


@pytest.mark.parametrize("dof, offset", [(None, "none"), (None, "marginal"), (4.0, "none"),
                                         (3.0, "marginal")])
def test_branch_matches_per_particle_loop(dof: float | None, offset: str) -> None:
    sc = scenario()
    fs = make(sc, hc_nlos="branch", dof=dof, offset=offset, initial_position=[15.0, 15.0],
              initial_std=8.0)
    fs.update(sc["rssi"] + 2.0)                           # non-uniform weights and maps first
    w_prev, particles = fs.w.copy(), fs.particles.copy()
    means, covs = fs.particle_maps()
    fs.update(sc["rssi"])
    w_ref, mu_ref, cov_ref = loop(particles, w_prev, means, covs, sc, dof,
                                  25.0 if offset == "marginal" else None)
    got_mu, got_cov = fs.particle_maps()
    np.testing.assert_allclose(fs.w, w_ref, rtol=5e-4, atol=1e-6 * w_ref.max())
    np.testing.assert_allclose(got_mu, mu_ref, atol=3e-4)
    np.testing.assert_allclose(got_cov, cov_ref, atol=3e-4)
    assert np.max(np.abs(w_ref - w_prev)) > 1e-3 * w_ref.max()
    assert np.max(np.abs(mu_ref - means)) > 1e-2


def test_branch_weighs_as_sc_with_the_hard_call_and_refines_as_drop() -> None:
    sc = scenario(seed=5)
    kw: dict[str, Any] = {"initial_position": [12.0, 14.0], "initial_std": 8.0}
    branch, drop = make(sc, hc_nlos="branch", **kw), make(sc, **kw)
    mix_hard = make(sc, mode="mix", hard=True, **kw)      # the mixture with p in {0, 1}
    for f in (branch, drop, mix_hard):                    # one scan: weights from the prior maps
        f.update(sc["rssi"])
    np.testing.assert_allclose(branch.w, mix_hard.w, rtol=1e-5, atol=1e-9)
    assert np.abs(branch.w - drop.w).max() > 1e-3 * branch.w.max()   # not the paper's hc
    # the maps: no offset, so the LOS calls' EKF steps are drop's exactly
    np.testing.assert_array_equal(branch.particle_maps()[0], drop.particle_maps()[0])
    np.testing.assert_array_equal(branch.particle_maps()[1], drop.particle_maps()[1])
    assert np.abs(branch.particle_maps()[0] - sc["aps"]).max() > 1e-2


def test_branch_only_acts_in_hc() -> None:
    sc = scenario(seed=7)
    for mode in ("nc", "sc", "mix"):
        a = make(sc, mode=mode, hc_nlos="branch", initial_position=[10.0, 10.0], initial_std=5.0)
        b = make(sc, mode=mode, initial_position=[10.0, 10.0], initial_std=5.0)
        a.update(sc["rssi"])
        b.update(sc["rssi"])
        np.testing.assert_array_equal(a.w, b.w)


def test_bad_hc_nlos() -> None:
    sc = scenario()
    with pytest.raises(ValueError, match="hc_nlos == 'soft'"):
        make(sc, hc_nlos="soft")
    with pytest.raises(ValueError, match="hc_nlos == 'branch' needs likelihood='db'"):
        FastSLAM(sc["aps"], hc_nlos="branch", mode="hc", classifier=AnalyticClassifier())


def make_pf(sc: dict[str, Any], mode: str = "hc", dof: float | None = None, offset: str = "none",
            hard: bool = False, **kw: Any) -> ParticleFilter:
    return ParticleFilter(sc["aps"], n_particles=40, mode=mode, likelihood="db",
                          classifier=AnalyticClassifier(hard), ref_dbm=sc["ref"],
                          path_loss_exponent=sc["expo"], db_std=sc["std"], db_dof=dof, nlos_loss_db=L_NLOS,
                          nlos_db_std=STD_NLOS, device_offset=offset, offset_std_db=5.0,
                          resample_threshold=1e-9, seed=2, **kw)


@pytest.mark.parametrize("dof, offset, uniform", [(None, "none", False), (None, "marginal", False),
                                                  (4.0, "none", False), (3.0, "marginal", False),
                                                  (None, "marginal", True), (4.0, "none", True)])
def test_pf_branch_matches_per_particle_loop(dof: float | None, offset: str, uniform: bool) -> None:
    sc = scenario()
    if uniform:                                           # one db_std: the PF's scalar path
        sc["std"] = np.full(len(sc["aps"]), 4.0)
    pf = make_pf(sc, dof=dof, offset=offset, hc_nlos="branch", initial_position=[15.0, 15.0],
                 initial_std=8.0)
    pf.update(sc["rssi"] + 2.0)                           # non-uniform weights first
    w_prev, particles = pf.w.copy(), pf.particles.copy()
    n, m = particles.shape[0], len(sc["aps"])
    exact = np.broadcast_to(sc["aps"], (n, m, 2)).copy()  # the PF's map: FastSLAM's with P = 0
    pf.update(sc["rssi"])
    w_ref, _, _ = loop(particles, w_prev, exact, np.zeros((n, m, 2, 2)), sc, dof,
                       25.0 if offset == "marginal" else None)
    np.testing.assert_allclose(pf.w, w_ref, rtol=5e-4, atol=1e-6 * w_ref.max())
    assert np.max(np.abs(w_ref - w_prev)) > 1e-3 * w_ref.max()


def test_pf_branch_is_mix_with_the_hard_call_and_drop_is_the_default() -> None:
    sc = scenario(seed=5)
    kw: dict[str, Any] = {"initial_position": [12.0, 14.0], "initial_std": 8.0}
    branch, drop, default = (make_pf(sc, hc_nlos="branch", **kw), make_pf(sc, hc_nlos="drop", **kw),
                             make_pf(sc, **kw))
    mix_hard = make_pf(sc, mode="mix", hard=True, **kw)
    for f in (branch, drop, default, mix_hard):
        f.update(sc["rssi"])
    np.testing.assert_allclose(branch.w, mix_hard.w, rtol=1e-5, atol=1e-9)
    np.testing.assert_array_equal(drop.w, default.w)
    assert default.hc_nlos == "drop"
    assert np.abs(branch.w - drop.w).max() > 1e-3 * branch.w.max()
    for mode in ("nc", "sc", "mix"):                      # only hc has a branch to take
        a, b = make_pf(sc, mode=mode, hc_nlos="branch", **kw), make_pf(sc, mode=mode, **kw)
        a.update(sc["rssi"])
        b.update(sc["rssi"])
        np.testing.assert_array_equal(a.w, b.w)


def test_pf_bad_hc_nlos() -> None:
    sc = scenario()
    with pytest.raises(ValueError, match="hc_nlos == 'soft'"):
        make_pf(sc, hc_nlos="soft")
    with pytest.raises(ValueError, match="hc_nlos == 'branch' needs likelihood='db'"):
        ParticleFilter(sc["aps"], hc_nlos="branch", mode="hc", classifier=AnalyticClassifier())
    with pytest.raises(ValueError, match="hc_nlos == 1"):
        make_pf(sc, hc_nlos=1)
