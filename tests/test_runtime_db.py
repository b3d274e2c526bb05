"""likelihood="db" against per-particle float64 loops (PF weights; FastSLAM weights and EKF maps).

The loops are written from the model in runtime/db_likelihood.py's docstring, one
particle and one AP at a time in Python floats; the runtime's float32 arithmetic on
(k, N) arrays must agree with them. The device offset's Laplace form is checked against
a quadrature of the offset: exact for the Gaussian LOS model, and its error measured for
the mixture.
"""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from deeplocnet.runtime import FastSLAM, ParticleFilter
from tests.analytic import AnalyticClassifier, p_los_ref

LN10 = math.log(10.0)
L_NLOS, STD_NLOS = 7.0, 9.0


def scenario(dim: int, m: int, seed: int) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    aps = rng.uniform(0, 30, (m, dim))
    truth = rng.uniform(5, 25, dim)
    ref = rng.uniform(-45.0, -35.0, m)
    expo = rng.uniform(1.8, 3.0, m)
    d = np.maximum(np.linalg.norm(aps - truth, axis=1), 1.0)
    rssi = ref - 10 * expo * np.log10(d) + rng.normal(0, 3, m) - 9.0 * (rng.random(m) < 0.4) - 5.0
    rssi[0] = np.nan                  # not heard
    rssi[1] = 2.0                     # invalid
    return {"aps": aps, "ref": ref, "expo": expo, "std": rng.uniform(3.0, 7.0, m), "rssi": rssi}


def kern(z: float, var: float, dof: float | None) -> float:
    if dof is None:
        return -z * z / (2 * var)
    return -(dof + 1) / 2 * math.log(1 + z * z / (dof * var))


def offset_and_terms(e: list[float], prec: list[float], shift: list[float], tau2: float | None,
                     ) -> tuple[float, float]:
    """(b, -b^2/(2 tau^2) - log(1 + tau^2 sum prec)/2) for residuals e_j, precisions and the
    per-pair shift (the NLOS pair's e + L weighted by its NLOS precision)."""
    if tau2 is None:
        return 0.0, 0.0
    den = 1.0 / tau2 + sum(prec)
    b = (sum(w * x for w, x in zip(prec, e, strict=True)) + sum(shift)) / den
    return b, -b * b / (2 * tau2) - 0.5 * math.log(tau2 * den)


def pf_loop(particles: NDArray[Any], w_prev: NDArray[Any], sc: dict[str, Any], mode: str,
            dof: float | None, tau2: float | None) -> NDArray[np.float64]:
    aps, r = sc["aps"], sc["rssi"]
    heard = [j for j in range(len(aps)) if math.isfinite(r[j]) and -150 < r[j] < 0]
    var = [float(sc["std"][j] ** 2) for j in range(len(aps))]
    varn = STD_NLOS**2
    de = [[math.dist(x, aps[j]) for j in heard] for x in particles]
    e = [[r[j] - (sc["ref"][j] - 10 * sc["expo"][j] * math.log10(max(de[i][jj], 1.0)))
          for jj, j in enumerate(heard)] for i in range(len(particles))]
    b_scan = 0.0
    if tau2 is not None:
        for i in range(len(particles)):
            b_scan += w_prev[i] * offset_and_terms(e[i], [1 / var[j] for j in heard], [], tau2)[0]
    dr = [max(10 ** ((sc["ref"][j] - (r[j] - b_scan)) / (10 * sc["expo"][j])), 0.05) for j in heard]
    logw = np.log(w_prev)
    for i in range(len(particles)):
        p = [p_los_ref(de[i][jj], dr[jj]) for jj in range(len(heard))]
        ei = e[i]
        if mode == "nc":
            keep = list(range(len(heard)))
            b, extra = offset_and_terms(ei, [1 / var[j] for j in heard], [], tau2)
        elif mode == "hc":
            keep = [jj for jj in range(len(heard)) if p[jj] >= 0.5]
            b, extra = offset_and_terms([ei[jj] for jj in keep], [1 / var[heard[jj]] for jj in keep],
                                        [], tau2)
        else:
            keep = []
            pc = [min(max(q, 1e-6), 1 - 1e-6) for q in p]
            prec = [pc[jj] / var[j] + (1 - pc[jj]) / varn for jj, j in enumerate(heard)]
            shift = [(1 - pc[jj]) * L_NLOS / varn for jj in range(len(heard))]
            b, extra = offset_and_terms(ei, prec, shift, tau2)
            ll = 0.0
            for jj, j in enumerate(heard):
                z = ei[jj] - b
                los = pc[jj] * math.exp(kern(z, var[j], dof)) / math.sqrt(var[j])
                nlos = (1 - pc[jj]) * math.exp(kern(z + L_NLOS, varn, dof)) / math.sqrt(varn)
                ll += math.log(los + nlos)
            logw[i] += ll + extra
            continue
        logw[i] += sum(kern(ei[jj] - b, var[heard[jj]], dof) for jj in keep) + extra
    w = np.exp(logw - logw.max())
    return np.asarray(w / w.sum())


def make(cls: type[ParticleFilter], sc: dict[str, Any], n: int, mode: str, dof: float | None,
         offset: str, **kw: Any) -> ParticleFilter:
    return cls(sc["aps"], n_particles=n, mode=mode, likelihood="db",
               classifier=AnalyticClassifier() if mode != "nc" else None,
               ref_dbm=sc["ref"], path_loss_exponent=sc["expo"], db_std=sc["std"], db_dof=dof,
               nlos_loss_db=L_NLOS, nlos_db_std=STD_NLOS, device_offset=offset, offset_std_db=5.0,
               resample_threshold=1e-9, seed=4, **kw)


CASES = [(mode, dof, off) for mode in ("nc", "hc", "sc", "mix") for dof in (None, 4.0)
         for off in ("marginal", "none")]


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("mode, dof, offset", CASES)
def test_pf_db_matches_per_particle_loop(dim: int, mode: str, dof: float | None, offset: str) -> None:
    n, m = 50, 8
    sc = scenario(dim, m, seed=dim + 3 * len(mode))
    pf = make(ParticleFilter, sc, n, mode, dof, offset)
    pf.update(sc["rssi"] + 1.5)                     # non-uniform weights first
    w_prev, particles = pf.w.copy(), pf.particles.copy()
    assert pf.update(sc["rssi"]) == m - 2
    ref = pf_loop(particles, w_prev, sc, mode, dof, 25.0 if offset == "marginal" else None)
    np.testing.assert_allclose(pf.w, ref, rtol=3e-4, atol=1e-7 * ref.max())
    assert np.max(np.abs(ref - w_prev)) > 1e-3 * ref.max()


def fs_loop(particles: NDArray[Any], w_prev: NDArray[Any], means: NDArray[Any], covs: NDArray[Any],
            sc: dict[str, Any], mode: str, dof: float | None, tau2: float | None,
            ) -> tuple[NDArray[Any], NDArray[Any], NDArray[Any]]:
    """FastSLAM 1.0 in dB, one particle and one AP at a time, float64."""
    means, covs = means.copy(), covs.copy()
    r = sc["rssi"]
    heard = [j for j in range(means.shape[1]) if math.isfinite(r[j]) and -150 < r[j] < 0]
    varn = STD_NLOS**2
    geo: dict[tuple[int, int], tuple[float, NDArray[Any], float, float, float]] = {}
    for i, x in enumerate(particles):
        for j in heard:
            mu, P = means[i, j], covs[i, j]
            d = float(np.linalg.norm(mu - x))
            dc = max(d, 1.0)
            h = sc["ref"][j] - 10 * sc["expo"][j] * math.log10(dc)
            H = (-10 * sc["expo"][j] / LN10 * (mu - x) / dc**2) if d >= 1.0 else np.zeros_like(x)
            hph = float(H @ P @ H)
            geo[i, j] = (d, H, hph, float(r[j] - h), float(sc["std"][j] ** 2))
    b_scan = 0.0
    if tau2 is not None:
        for i in range(len(particles)):
            e = [geo[i, j][3] for j in heard]
            prec = [1 / (geo[i, j][2] + geo[i, j][4]) for j in heard]
            b_scan += w_prev[i] * offset_and_terms(e, prec, [], tau2)[0]
    dr = {j: max(10 ** ((sc["ref"][j] - (r[j] - b_scan)) / (10 * sc["expo"][j])), 0.05) for j in heard}
    logw = np.log(w_prev)
    for i, _x in enumerate(particles):
        p = {j: p_los_ref(geo[i, j][0], dr[j]) for j in heard}
        S = {j: geo[i, j][2] + geo[i, j][4] for j in heard}
        Sn = {j: geo[i, j][2] + varn for j in heard}
        e = {j: geo[i, j][3] for j in heard}
        pc = {j: min(max(p[j], 1e-6), 1 - 1e-6) for j in heard}
        if mode in ("nc", "hc"):
            keep = [j for j in heard if mode == "nc" or p[j] >= 0.5]
            b, extra = offset_and_terms([e[j] for j in keep], [1 / S[j] for j in keep], [], tau2)
            ll = sum(kern(e[j] - b, S[j], dof) - 0.5 * math.log(S[j] / geo[i, j][4]) for j in keep)
        else:
            keep = heard
            prec = [pc[j] / S[j] + (1 - pc[j]) / Sn[j] for j in heard]
            shift = [(1 - pc[j]) * L_NLOS / Sn[j] for j in heard]
            b, extra = offset_and_terms([e[j] for j in heard], prec, shift, tau2)
            ll = 0.0
            for j in heard:
                z = e[j] - b
                ll += math.log(pc[j] * math.exp(kern(z, S[j], dof)) / math.sqrt(S[j])
                               + (1 - pc[j]) * math.exp(kern(z + L_NLOS, Sn[j], dof)) / math.sqrt(Sn[j]))
        logw[i] += ll + extra
        for j in keep:                                       # the EKF
            _, H, hph, _, var = geo[i, j]
            nu = e[j] - b
            if mode in ("sc", "mix"):
                nu += (1 - pc[j]) * L_NLOS
                g = min(max(pc[j], 0.05), 1.0)
            else:
                g = 1.0
            S_r = hph + var / g
            P = covs[i, j]
            K = P @ H / S_r
            means[i, j] = means[i, j] + K * nu
            covs[i, j] = P - np.outer(K, K) * S_r
    w = np.exp(logw - logw.max())
    return w / w.sum(), means, covs


@pytest.mark.parametrize("dim, mode, dof, offset", [
    *[(2, mode, None, "marginal") for mode in ("nc", "hc", "sc", "mix")],
    (2, "mix", 4.0, "marginal"), (2, "hc", 4.0, "none"), (2, "mix", None, "none"),
    (3, "nc", None, "marginal"), (3, "mix", None, "marginal"), (3, "hc", 5.0, "marginal"),
])
def test_fastslam_db_matches_per_particle_ekf_loop(dim: int, mode: str, dof: float | None,
                                                   offset: str) -> None:
    n, m = 30, 7
    sc = scenario(dim, m, seed=40 + dim)
    fs = make(FastSLAM, sc, n, mode, dof, offset, ap_std=np.linspace(1.0, 3.0, m))
    fs.update(sc["rssi"] + 2.0)
    w_prev, particles = fs.w.copy(), fs.particles.copy()
    means, covs = fs.particle_maps()
    means[:5, 3] = particles[:5] + 0.3          # five particles sit inside the 1 m clamp of AP 3
    fs._mu[:, 3, :5] = means[:5, 3].T.astype(np.float32)
    means = fs.particle_maps()[0]
    fs.update(sc["rssi"])
    w_ref, mu_ref, cov_ref = fs_loop(particles, w_prev, means, covs, sc, mode, dof,
                                     25.0 if offset == "marginal" else None)
    got_mu, got_cov = fs.particle_maps()
    np.testing.assert_allclose(fs.w, w_ref, rtol=5e-4, atol=1e-6 * w_ref.max())
    np.testing.assert_allclose(got_mu, mu_ref, atol=3e-4)
    np.testing.assert_allclose(got_cov, cov_ref, atol=3e-4)
    assert np.max(np.abs(mu_ref - means)) > 1e-2
    np.testing.assert_allclose(got_mu[:5, 3], means[:5, 3], atol=1e-6)   # flat inside the clamp


def quadrature_marginal(e: NDArray[Any], var: NDArray[Any], tau2: float, mode: str,
                        p: NDArray[Any]) -> float:
    """log of the integral over b of prod_j f_j(e_j - b) N(b; 0, tau2), bare kernels (nc) or
    normalised mixture densities (mix), on a fine grid."""
    b = np.linspace(-12 * math.sqrt(tau2), 12 * math.sqrt(tau2), 4001)
    z = e[:, None] - b[None, :]
    if mode == "nc":
        lf = (-z**2 / (2 * var[:, None])).sum(axis=0)
    else:
        los = p[:, None] * np.exp(-z**2 / (2 * var[:, None])) / np.sqrt(var[:, None])
        nl = (1 - p[:, None]) * np.exp(-(z + L_NLOS) ** 2 / (2 * STD_NLOS**2)) / STD_NLOS
        lf = np.log(los + nl).sum(axis=0)
    prior = -b**2 / (2 * tau2) - 0.5 * math.log(2 * math.pi * tau2)
    g = lf + prior
    top = g.max()
    return float(top + math.log(np.trapezoid(np.exp(g - top), b)))


def laplace(e: NDArray[Any], var: NDArray[Any], tau2: float, mode: str, p: NDArray[Any]) -> float:
    if mode == "nc":
        prec = 1 / var
        b, extra = offset_and_terms(list(e), list(prec), [], tau2)
        return float((-(e - b) ** 2 / (2 * var)).sum() + extra)
    prec = p / var + (1 - p) / STD_NLOS**2
    shift = (1 - p) * L_NLOS / STD_NLOS**2
    b, extra = offset_and_terms(list(e), list(prec), list(shift), tau2)
    z = e - b
    los = p * np.exp(-z**2 / (2 * var)) / np.sqrt(var)
    nl = (1 - p) * np.exp(-(z + L_NLOS) ** 2 / (2 * STD_NLOS**2)) / STD_NLOS
    return float(np.log(los + nl).sum() + extra)


def test_offset_laplace_exact_for_gaussian_los_and_close_for_mixture() -> None:
    rng = np.random.default_rng(7)
    tau2 = 25.0
    for _ in range(50):   # Gaussian LOS: the Laplace form is the marginal
        k = int(rng.integers(3, 12))
        var = rng.uniform(9, 49, k)
        e = rng.normal(-4, 5, k) - 8 * (rng.random(k) < 0.3)
        p = rng.uniform(0.05, 0.95, k)
        assert laplace(e, var, tau2, "nc", p) == pytest.approx(quadrature_marginal(e, var, tau2, "nc", p),
                                                               abs=1e-6)
    # mixture: what matters is the weights over a cloud, one scan at a time
    tvs = []
    for _ in range(5):
        aps = rng.uniform(0, 40, (12, 2))
        truth = rng.uniform(5, 35, 2)
        d = np.maximum(np.linalg.norm(aps - truth, axis=1), 1)
        r = -45 - 20 * np.log10(d) + rng.normal(0, 6, 12) - 8 * (rng.random(12) < 0.4)
        lq, ll = [], []
        for x in truth + rng.normal(0, 5, (150, 2)):
            de = np.maximum(np.linalg.norm(aps - x, axis=1), 1)
            e = r - (-40 - 20 * np.log10(de))
            p = np.array([p_los_ref(a, b) for a, b in zip(de, 10 ** ((-40 - r) / 20), strict=True)])
            var = np.full(12, 36.0)
            lq.append(quadrature_marginal(e, var, tau2, "mix", p))
            ll.append(laplace(e, var, tau2, "mix", p))
        wq, wl = np.exp(np.array(lq) - max(lq)), np.exp(np.array(ll) - max(ll))
        tvs.append(0.5 * np.abs(wq / wq.sum() - wl / wl.sum()).sum())
    print(f"mixture: total variation between Laplace and quadrature weights, max {max(tvs):.4f}")
    assert max(tvs) < 0.02      # measured 0.003 median, 0.006 max over 20 scans of 300 particles


def test_device_offset_absorbs_a_phone_reading_low() -> None:
    """A phone reading 12 dB low: with the offset marginalised the estimate stays put."""
    rng = np.random.default_rng(3)
    aps = rng.uniform(0, 40, (15, 2))
    truth = np.array([22.0, 17.0])
    d = np.maximum(np.linalg.norm(aps - truth, axis=1), 1.0)
    clean = -40.0 - 20 * np.log10(d)
    err = {}
    for offset in ("marginal", "none"):
        pf = ParticleFilter(aps, n_particles=3000, mode="nc", likelihood="db", ref_dbm=-40.0,
                            path_loss_exponent=2.0, db_std=3.0, device_offset=offset,
                            offset_std_db=10.0, seed=0)
        for _ in range(5):
            pf.predict([0.0, 0.0], motion_std=0.3)
            pf.update(clean - 12.0 + rng.normal(0, 3, 15))
        err[offset] = float(np.linalg.norm(pf.estimate()[0] - truth))
    print(err)
    assert err["marginal"] < 1.5 < err["none"]


def test_db_survives_extreme_readings_without_nan() -> None:
    sc = scenario(2, 8, seed=1)
    for mode in ("nc", "hc", "mix"):
        pf = make(ParticleFilter, sc, 100, mode, None, "marginal")
        r = sc["rssi"].copy()
        r[2:] = [-149.9, -0.01, -149.0, -1.0, -120.0, -0.5]
        pf.update(r)
        assert np.all(np.isfinite(pf.w)) and pf.n_recoveries == 0


def test_db_bad_arguments_name_parameter_and_value() -> None:
    aps = np.zeros((3, 2))
    for kw, frag in [({"likelihood": "dbm"}, "likelihood == 'dbm'"),
                     ({"db_std": -1.0}, "db_std == -1.0"),
                     ({"db_dof": 0.0}, "db_dof == 0.0"),
                     ({"ref_dbm": [1.0, np.nan, 2.0]}, "ref_dbm =="),
                     ({"path_loss_exponent": [2.0, 2.0]}, "path_loss_exponent =="),
                     ({"device_offset": "max"}, "device_offset == 'max'"),
                     ({"offset_std_db": 0}, "offset_std_db == 0"),
                     ({"nlos_loss_db": -3.0}, "nlos_loss_db == -3.0"),
                     ({"likelihood": "db", "range_gate": True}, "range_gate")]:
        with pytest.raises(ValueError, match=frag.replace("(", r"\(").replace("[", r"\[")):
            ParticleFilter(aps, n_particles=10, **kw)


def test_db_defaults_follow_the_ranging_model() -> None:
    """ref_dbm/path_loss_exponent None: the ranging model's level at 1 m and exponent."""
    from deeplocnet.runtime import RangingModel
    rm = RangingModel(tx_power_dbm=-20.0, path_loss_exponent=2.5)
    pf = ParticleFilter(np.zeros((2, 2)), n_particles=4, likelihood="db", ranging=rm)
    assert pf.db is not None
    np.testing.assert_allclose(pf.db.ref_dbm, rm.rssi(1.0), rtol=1e-6)
    np.testing.assert_allclose(pf.db.c10n, 25.0)
    assert copy.copy(pf.db) == pf.db


class NaNClassifier(AnalyticClassifier):
    """NaN p_LOS on every third pair, out of range on others (a broken user classifier)."""

    def p_los(self, de: NDArray[Any], dr: NDArray[Any], out: NDArray[np.float32] | None = None,
              ) -> NDArray[np.float32]:
        p = super().p_los(de, dr)
        flat = p.reshape(-1)
        flat[::3] = np.nan
        flat[1::7] = 1.5
        flat[2::11] = -3.0
        if out is None:
            return p
        out[...] = p
        return out


@pytest.mark.parametrize("mode", ["hc", "sc", "mix"])
@pytest.mark.parametrize("offset", ["marginal", "none"])
def test_nan_p_los_never_reaches_state(mode: str, offset: str) -> None:
    sc = scenario(2, 8, seed=9)
    for cls in (ParticleFilter, FastSLAM):
        f = cls(sc["aps"], n_particles=60, mode=mode, likelihood="db", classifier=NaNClassifier(),
                ref_dbm=sc["ref"], path_loss_exponent=sc["expo"], device_offset=offset, seed=1,
                pose=True)
        for _ in range(3):
            f.predict([0.5, 0.0])
            f.update(sc["rssi"])
        assert np.all(np.isfinite(f.w)) and np.all(np.isfinite(f.particles))
        if isinstance(f, FastSLAM):
            means, covs = f.particle_maps()
            assert np.isfinite(means).all() and np.isfinite(covs).all()
