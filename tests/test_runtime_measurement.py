"""The measurement model against a slow per-particle loop of Algorithm 1 (errata fixed).

The loops below are written from the paper's Algorithm 1 and NOTES errata 3-5,
in float64 Python scalars, one particle and one AP at a time; the runtime's
vectorised float32 arithmetic must agree with them. FastSLAM's weights and
EKF updates get the same treatment.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from deeplocnet.runtime import FastSLAM, ParticleFilter, RangingModel
from deeplocnet.runtime import fastslam as fastslam_module
from tests.analytic import AnalyticClassifier, p_los_ref

R = 15.0          # sensing range
SIGMA_N = 3.0     # the paper's dn ~ N(R, 3^2)


def valid(r: float) -> bool:
    return math.isfinite(r) and -150.0 < r < 0.0


def scenario(dim: int, n: int, m: int, seed: int) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    aps = rng.uniform(0, 30, (m, dim))
    truth = rng.uniform(5, 25, dim)
    rm = RangingModel(frequency_mhz=rng.choice([2412.0, 2437.0, 5180.0], m))  # per-AP frequencies
    dist = np.linalg.norm(aps - truth, axis=1)
    rssi = rm.rssi(dist) + rng.normal(0, 2, m) - 8.0 * (rng.random(m) < 0.4)   # some NLOS loss
    rssi[0] = np.nan                 # not heard
    rssi[1] = 3.0                    # invalid: positive dBm
    std = rng.uniform(2.0, 6.0, m)
    return {"aps": aps, "rm": rm, "rssi": rssi, "std": std}


def algorithm1(particles: NDArray[Any], w_prev: NDArray[Any], aps: NDArray[Any], rssi: NDArray[Any],
               std: NDArray[Any], rm: RangingModel, mode: str, dn: NDArray[Any] | None = None,
               gate: bool = False) -> NDArray[np.float64]:
    """Algorithm 1 with the errata fixed: log-likelihoods summed over every AP heard."""
    heard = [j for j in range(len(aps)) if valid(float(rssi[j]))]
    dr_all = rm.distance(np.where(np.isfinite(rssi), rssi, -60.0))
    logw = np.log(w_prev).astype(np.float64)
    for i, x in enumerate(particles):
        ll = 0.0
        for jj, j in enumerate(heard):
            de = math.dist(x, aps[j])
            dr = float(dr_all[j])
            sz = std[j] ** 2
            if gate and de > R:
                continue
            if mode == "nc":
                dz = abs(dr - de)
            elif mode == "hc":
                if p_los_ref(de, dr) < 0.5:
                    continue                            # NLOS: dropped (erratum 4)
                dz = abs(dr - de)
            elif mode == "sc":
                assert dn is not None
                p = p_los_ref(de, dr)
                dz = p * abs(dr - de) + (1 - p) * abs(dr - dn[jj, i])
            else:  # mix: log(p N(dr; de, sz) + (1 - p) LogNormal(dr; log de + 0.7, 0.6^2))
                p = min(max(p_los_ref(de, dr), 1e-6), 1 - 1e-6)
                g = math.exp(-((dr - de) ** 2) / (2 * sz)) / math.sqrt(sz)
                z = (math.log(dr / max(de, 0.05)) - 0.7) / 0.6
                q = math.exp(-0.5 * z * z) / (0.6 * dr)
                ll += math.log(p * g + (1 - p) * q)
                continue
            ll += -dz * dz / (2 * sz)                   # log N(dz; 0, sz) without its constant
        logw[i] += ll
    w = np.exp(logw - logw.max())
    return np.asarray(w / w.sum())


def replay_dn(rng: np.random.Generator, k: int, n: int, draw: str) -> NDArray[np.float64]:
    """The (k, n) dn the runtime will draw next: one block per pair, or one value per AP."""
    z = copy.deepcopy(rng).standard_normal((k, n) if draw == "per_pair" else (k, 1), dtype=np.float32)
    return np.broadcast_to(R + SIGMA_N * z.astype(np.float64), (k, n))


def make_pf(sc: dict[str, Any], dim: int, n: int, mode: str, **kw: Any) -> ParticleFilter:
    clf = AnalyticClassifier() if mode != "nc" else None
    return ParticleFilter(sc["aps"], n_particles=n, mode=mode, classifier=clf, ranging=sc["rm"],
                          measurement_std=sc["std"], sensing_range=R, resample_threshold=1e-9,
                          seed=11, **kw)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("mode, draw", [("nc", "per_ap"), ("hc", "per_ap"), ("sc", "per_ap"),
                                        ("sc", "per_pair"), ("mix", "per_ap")])
def test_pf_update_matches_algorithm1_loop(dim: int, mode: str, draw: str) -> None:
    n, m = 60, 7
    sc = scenario(dim, n, m, seed=dim * 10 + len(mode))
    pf = make_pf(sc, dim, n, mode, nlos_draw=draw)
    # start from non-uniform weights: one update first, then check the second
    pf.update(sc["rssi"] + 1.0)
    w_prev, particles = pf.w.copy(), pf.particles.copy()
    heard = [j for j in range(m) if valid(float(sc["rssi"][j]))]
    dn = None
    if mode == "sc":
        dn = replay_dn(pf.rng, len(heard), n, draw)
    rejected = pf.rejected_readings
    used = pf.update(sc["rssi"])
    assert used == len(heard) == m - 2
    assert pf.rejected_readings == rejected + 1
    ref = algorithm1(particles, w_prev, sc["aps"], sc["rssi"], sc["std"], sc["rm"], mode, dn)
    np.testing.assert_allclose(pf.w, ref, rtol=2e-4, atol=1e-7 * ref.max())
    assert np.max(np.abs(ref - w_prev)) > 1e-3 * ref.max()   # the update did something


def test_sc_with_zero_sensing_noise_is_deterministic() -> None:
    n, m = 50, 6
    sc = scenario(2, n, m, seed=5)
    pf = make_pf(sc, 2, n, "sc")
    pf.measurement = dataclasses.replace(pf.measurement, nlos_range_std=0.0)   # dn == R exactly
    w_prev, particles = pf.w.copy(), pf.particles.copy()
    pf.update(sc["rssi"])
    dn = np.full((m, n), R)
    ref = algorithm1(particles, w_prev, sc["aps"], sc["rssi"], sc["std"], sc["rm"], "sc", dn)
    np.testing.assert_allclose(pf.w, ref, rtol=2e-4, atol=1e-7 * ref.max())


@pytest.mark.parametrize("mode", ["nc", "hc"])
def test_range_gate_matches_algorithm1_literal_gate(mode: str) -> None:
    n, m = 60, 7
    sc = scenario(2, n, m, seed=8)
    pf = make_pf(sc, 2, n, mode, range_gate=True)
    w_prev, particles = pf.w.copy(), pf.particles.copy()
    pf.update(sc["rssi"])
    ref = algorithm1(particles, w_prev, sc["aps"], sc["rssi"], sc["std"], sc["rm"], mode, gate=True)
    np.testing.assert_allclose(pf.w, ref, rtol=2e-4, atol=1e-7 * ref.max())


def test_hc_all_nlos_leaves_weights_alone() -> None:
    sc = scenario(2, 40, 5, seed=2)
    pf = make_pf(sc, 2, 40, "hc")
    pf.update(sc["rssi"] + 1.0)
    w_prev = pf.w.copy()
    far = np.full(5, -140.0)   # dr ~ 100 km: every pair is NLOS to the classifier
    assert pf.update(far) == 5
    np.testing.assert_allclose(pf.w, w_prev, rtol=1e-12)


# -- FastSLAM ---------------------------------------------------------------------

def fastslam_loop(particles: NDArray[Any], w_prev: NDArray[Any], means: NDArray[Any], covs: NDArray[Any],
                  rssi: NDArray[Any], std: NDArray[Any], rm: RangingModel, mode: str,
                  dn: NDArray[Any] | None, gate: bool = False,
                  ) -> tuple[NDArray[Any], NDArray[Any], NDArray[Any]]:
    """FastSLAM 1.0, one particle and one AP at a time, float64: weights and EKF updates."""
    means, covs = means.copy(), covs.copy()
    heard = [j for j in range(means.shape[1]) if valid(float(rssi[j]))]
    dr_all = rm.distance(np.where(np.isfinite(rssi), rssi, -60.0))
    logw = np.log(w_prev)
    for i, x in enumerate(particles):
        for jj, j in enumerate(heard):
            mu, P = means[i, j], covs[i, j]
            dr, var = float(dr_all[j]), std[j] ** 2
            h = max(float(np.linalg.norm(mu - x)), 0.1)
            H = (mu - x) / h
            S = float(H @ P @ H) + var
            p = p_los_ref(h, dr)
            if (mode == "hc" and p < 0.5) or (gate and h > R):
                continue                                    # dropped: no weight, no map update
            if mode == "mix":                               # normalised densities, S as the LOS variance
                pc = min(max(p, 1e-6), 1 - 1e-6)
                g = math.exp(-((dr - h) ** 2) / (2 * S)) / math.sqrt(S)
                z = (math.log(dr / max(h, 0.05)) - 0.7) / 0.6
                logw[i] += math.log(pc * g + (1 - pc) * math.exp(-0.5 * z * z) / (0.6 * dr))
            else:
                if mode == "sc":
                    assert dn is not None
                    dz = p * abs(dr - h) + (1 - p) * abs(dr - dn[jj, i])
                else:
                    dz = abs(dr - h)
                logw[i] += -dz * dz / (2 * S) - 0.5 * math.log(S / var)
            r = var / max(p, 0.05) if mode in ("sc", "mix") else var
            S_r = float(H @ P @ H) + r
            K = P @ H / S_r
            means[i, j] = mu + K * (dr - h)
            covs[i, j] = P - np.outer(K, K) * S_r
    w = np.exp(logw - logw.max())
    return w / w.sum(), means, covs


@pytest.mark.parametrize("dim, mode, gate, draw", [
    *[(d, mode, False, "per_ap") for d in (2, 3) for mode in ("nc", "hc", "sc", "mix")],
    (2, "sc", False, "per_pair"), (3, "sc", False, "per_pair"),
    (2, "nc", True, "per_ap"), (2, "hc", True, "per_ap"), (3, "nc", True, "per_ap"),
])
def test_fastslam_update_matches_per_particle_ekf_loop(dim: int, mode: str, gate: bool, draw: str) -> None:
    n, m = 30, 6
    sc = scenario(dim, n, m, seed=20 + dim)
    clf = AnalyticClassifier() if mode != "nc" else None
    fs = FastSLAM(sc["aps"] + 1.5, ap_std=np.linspace(1.0, 3.0, m), n_particles=n, mode=mode,
                  classifier=clf, ranging=sc["rm"], measurement_std=sc["std"], sensing_range=R,
                  resample_threshold=1e-9, seed=3, range_gate=gate, nlos_draw=draw)
    fs.update(sc["rssi"] + 2.0)        # maps and weights differ between particles from here
    w_prev, particles = fs.w.copy(), fs.particles.copy()
    means, covs = fs.particle_maps()
    heard = [j for j in range(m) if valid(float(sc["rssi"][j]))]
    dn = None
    if mode == "sc":
        dn = replay_dn(fs.rng, len(heard), n, draw)
    fs.update(sc["rssi"])
    w_ref, mu_ref, cov_ref = fastslam_loop(particles, w_prev, means, covs, sc["rssi"], sc["std"],
                                           sc["rm"], mode, dn, gate)
    got_mu, got_cov = fs.particle_maps()
    np.testing.assert_allclose(fs.w, w_ref, rtol=5e-4, atol=1e-6 * w_ref.max())
    np.testing.assert_allclose(got_mu, mu_ref, atol=2e-4)
    np.testing.assert_allclose(got_cov, cov_ref, atol=2e-4)
    assert np.max(np.abs(mu_ref - means)) > 1e-2      # the maps moved
    if mode == "hc" or gate:                           # some pairs were dropped and left alone
        assert np.any(np.all(np.isclose(mu_ref, means), axis=2)[:, heard])


@pytest.mark.parametrize("dim, mode, draw", [
    (2, "sc", "per_pair"), (3, "sc", "per_pair"), (3, "sc", "per_ap"), (3, "hc", "per_ap"),
    (2, "mix", "per_ap"), (3, "nc", "per_ap"),
])
def test_fastslam_update_in_chunks_of_ap_rows_matches_the_float64_loop(
        monkeypatch: pytest.MonkeyPatch, dim: int, mode: str, draw: str) -> None:
    """The float32 EKF state updated chunk by chunk (2 AP rows a chunk, 6 APs: 3 chunks; the
    chunks' sc draws in one-piece order) against the float64 per-particle loop, as above."""
    monkeypatch.setattr(fastslam_module, "CHUNK_PAIRS", 2 * 30)
    probe = FastSLAM(np.zeros((6, dim)), n_particles=30, mode="nc")
    assert probe._mu_w.shape[1] == 2 and len(probe._pair[0]) == 2     # the chunking is on
    test_fastslam_update_matches_per_particle_ekf_loop(dim, mode, False, draw)
