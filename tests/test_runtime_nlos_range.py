"""mix with the learned NLOS range model (runtime/nlos_range.py): density, reference, extremes, memory.

The reference below is written from the formula, in float64 Python scalars, one pair at a time:

    log( p N(dr; de, var) + (1 - p) LogNormal(dr; log de + mu(de), sigma(de)^2) ),
    mu, log sigma polynomials in log(clamp(de, de_min, de_max))
"""

from __future__ import annotations

import json
import math
import tracemalloc
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from deeplocnet.runtime import Classifier, FastSLAM, ParticleFilter, RangingModel
from deeplocnet.runtime.measurement import MeasurementConfig, pair_loglik
from deeplocnet.runtime.nlos_range import NLOSRange

F32 = np.float32
Q = NLOSRange(mu=(1.33, 0.2, -0.086), log_sigma=(0.19, 0.18, -0.12), de_min=0.3, de_max=15.0)
KIB = 1024


class ConstantClassifier(Classifier):
    """p_LOS = ``p`` everywhere, carrying ``Q``."""

    meta: dict[str, Any] = {"kind": "constant"}

    def __init__(self, p: float, nlos_range: NLOSRange | None = Q) -> None:
        self.p = p
        self.nlos_range = nlos_range

    def p_los(self, de: NDArray[Any], dr: NDArray[Any], out: NDArray[np.float32] | None = None,
              ) -> NDArray[np.float32]:
        shape = np.broadcast_shapes(np.shape(de), np.shape(dr))
        if out is None:
            return np.full(shape, self.p, dtype=F32)
        out.fill(self.p)
        return out


class RatioClassifier(ConstantClassifier):
    """A smooth p_LOS falling with dr / de (float32, as a runtime classifier)."""

    def p_los(self, de: NDArray[Any], dr: NDArray[Any], out: NDArray[np.float32] | None = None,
              ) -> NDArray[np.float32]:
        z = 3.0 * (np.log1p(np.asarray(dr, np.float64)) - np.log1p(np.asarray(de, np.float64))) - 0.5
        p = np.broadcast_to((1.0 / (1.0 + np.exp(z))).astype(F32), np.broadcast_shapes(np.shape(de),
                                                                                      np.shape(dr)))
        if out is None:
            return p.copy()
        out[...] = p
        return out


def ref_pair(q: NLOSRange, p: float, de: float, dr: float, var: float) -> float:
    """The mixture log-density of one pair, float64, plus log sqrt(2 pi) (the kernel omits it)."""
    x = math.log(min(max(max(de, 0.05), q.de_min), q.de_max))
    mu = sum(c * x**k for k, c in enumerate(q.mu))
    sigma = math.exp(sum(c * x**k for k, c in enumerate(q.log_sigma)))
    pc = min(max(p, 1e-6), 1 - 1e-6)
    drq = max(dr, 1e-3)
    z = (math.log(drq / max(de, 0.05)) - mu) / sigma
    los = math.log(pc) - (dr - de) ** 2 / (2 * var) - 0.5 * math.log(var)
    nlos = math.log(1 - pc) - 0.5 * z * z - math.log(sigma) - math.log(drq)
    return max(los, nlos) + math.log1p(math.exp(-abs(los - nlos)))


def run_kernel(clf: Classifier, de: NDArray[Any], dr: NDArray[Any], var: NDArray[Any]) -> NDArray[np.float32]:
    cfg = MeasurementConfig(mode="mix", classifier=clf, sensing_range=15.0, nlos_model="learned",
                            nlos_range=clf.nlos_range)
    de32 = np.ascontiguousarray(de, dtype=F32)
    out = np.empty_like(de32)
    work = [np.empty_like(de32) for _ in range(3)]
    return pair_loglik(cfg, de32, np.asarray(dr, dtype=F32), np.asarray(var, dtype=F32), out, work,
                       np.random.default_rng(0)).copy()


@pytest.mark.parametrize("p", [0.0, 0.3, 1.0])
def test_learned_mixture_integrates_to_one_over_dr(p: float) -> None:
    # de inside, below and above the fitted range (clamped there); LOS std 5 % of de
    de = np.array([0.1, 0.3, 1.0, 4.0, 15.0, 40.0])[:, None]
    var = (0.05 * de) ** 2
    log_dr = np.linspace(math.log(1e-3), math.log(1e5), 200_001)
    dr = np.exp(log_dr)[None, :]
    ll = run_kernel(ConstantClassifier(p), np.broadcast_to(de, (de.size, dr.size)), dr, var)
    dens = np.exp(ll.astype(np.float64)) / math.sqrt(2 * math.pi)     # density in dr
    mass = np.trapezoid(dens * dr, log_dr, axis=1)                   # d dr = dr d(log dr)
    np.testing.assert_allclose(mass, 1.0, atol=2e-3)


def test_learned_kernel_matches_a_slow_reference() -> None:
    rng = np.random.default_rng(4)
    k, n = 7, 300
    de = np.exp(rng.uniform(math.log(0.02), math.log(60.0), (k, n)))
    dr = np.exp(rng.uniform(math.log(0.5), math.log(200.0), (k, 1)))
    var = rng.uniform(1.0, 100.0, (k, 1))
    clf = RatioClassifier(0.0)
    got = run_kernel(clf, de, dr, var)
    p = clf.p_los(de.astype(F32), dr.astype(F32)).astype(np.float64)
    ref = np.array([[ref_pair(Q, p[i, j], de[i, j], dr[i, 0], var[i, 0]) for j in range(n)]
                    for i in range(k)])
    np.testing.assert_allclose(got, ref, rtol=1e-4, atol=2e-4)
    # and a different q gives a different answer (the learned path is the one used)
    other = NLOSRange(mu=(0.7,), log_sigma=(math.log(0.6),), de_min=0.3, de_max=15.0)
    assert np.max(np.abs(run_kernel(RatioClassifier(0.0, other), de, dr, var) - got)) > 0.1


def test_learned_kernel_is_nan_free_on_extreme_inputs() -> None:
    de_v = np.array([0.0, 1e-6, 0.05, 0.3, 15.0, 1e3, 1e5], dtype=F32)
    dr_v = np.array([0.0, 1e-9, 1e-3, 1.0, 1e3, 1e5], dtype=F32)
    de, dr = np.meshgrid(de_v, dr_v, indexing="ij")
    for var in (1e-6, 1.0, 1e6):
        for p in (0.0, 0.5, 1.0):
            with np.errstate(over="raise", invalid="raise", divide="raise"):   # underflow is fine
                ll = run_kernel(ConstantClassifier(p), de, dr, np.full_like(de, var))
            assert np.all(np.isfinite(ll)), (var, p)
    # an extreme but valid model (sigma at the edge of what is accepted) stays finite too
    edge = NLOSRange(mu=(40.0,), log_sigma=(-9.9,), de_min=0.3, de_max=15.0)
    with np.errstate(over="raise", invalid="raise", divide="raise"):
        ll = run_kernel(ConstantClassifier(0.2, edge), de, dr, np.full_like(de, 1e-6))
    assert np.all(np.isfinite(ll))


def write_lut(path: Path, nlos: dict[str, Any] | None) -> Path:
    axis = np.expm1(np.linspace(0, np.log1p(300.0), 40))
    z = 6.0 * (np.log1p(axis[None, :]) - np.log1p(axis[:, None])) - 3.0
    source: dict[str, Any] = {"arch": "test"}
    if nlos is not None:
        source["nlos_range"] = nlos
    np.savez(path, de_axis=axis, dr_axis=axis, p_los=(1 / (1 + np.exp(z))).astype(F32),
             meta=np.str_(json.dumps({"schema": 1, "kind": "lut", "axis_transform": "log1p",
                                      "source": source})))
    return path


def test_classifier_exposes_the_model_or_none(tmp_path: Path) -> None:
    meta = {"kind": "lognormal-poly-logde", "mu": list(Q.mu), "log_sigma": list(Q.log_sigma),
            "de_min": Q.de_min, "de_max": Q.de_max, "n_pairs": 10}
    clf = Classifier.load(write_lut(tmp_path / "with.npz", meta))
    assert clf.nlos_range is not None and clf.nlos_range.mu == Q.mu
    assert dict(clf.nlos_range.info) == {"n_pairs": 10}
    assert Classifier.load(write_lut(tmp_path / "old.npz", None)).nlos_range is None
    with pytest.raises(ValueError, match=r"bad\.npz: meta source\.nlos_range\.log_sigma"):
        Classifier.load(write_lut(tmp_path / "bad.npz", {**meta, "log_sigma": "wide"}))
    shipped = Classifier.load_default()
    assert shipped.nlos_range is not None and shipped.nlos_range.de_max == 15.0


def test_nlos_model_is_validated_at_the_door(tmp_path: Path) -> None:
    aps = [[0.0, 0.0], [10.0, 0.0]]
    old = Classifier.load(write_lut(tmp_path / "old.npz", None))
    with pytest.raises(ValueError, match="nlos_model == 'learned' needs a classifier"):
        ParticleFilter(aps, n_particles=10, mode="mix", classifier=old, nlos_model="learned")
    with pytest.raises(ValueError, match="nlos_model == 'learned' needs a classifier"):
        FastSLAM(aps, n_particles=10, mode="mix", classifier=old, nlos_model="learned")
    with pytest.raises(ValueError, match=r"nlos_model == 'fitted', must be one of fixed, learned"):
        ParticleFilter(aps, n_particles=10, mode="mix", classifier=old, nlos_model="fitted")
    # irrelevant outside mix, and fixed needs nothing
    ParticleFilter(aps, n_particles=10, mode="sc", classifier=old, nlos_model="learned")
    f = ParticleFilter(aps, n_particles=10, mode="mix", classifier=old)
    assert f.measurement.nlos_model == "fixed" and f.measurement.nlos_range is None


@pytest.mark.parametrize("cls", [ParticleFilter, FastSLAM])
def test_learned_mix_update_matches_pairwise_reference(cls: type[ParticleFilter]) -> None:
    rng = np.random.default_rng(9)
    m, n = 6, 40
    aps = rng.uniform(0, 30, (m, 2))
    rm = RangingModel()
    rssi = rm.rssi(np.linalg.norm(aps - 15.0, axis=1)) - 8.0 * (rng.random(m) < 0.5)
    std = rng.uniform(2.0, 6.0, m)
    clf = RatioClassifier(0.0)
    kw: dict[str, Any] = dict(n_particles=n, mode="mix", classifier=clf, measurement_std=std,
                              initial_position=[15.0, 15.0], initial_std=6.0, resample_threshold=1e-9,
                              seed=2, nlos_model="learned")
    f = cls(aps, ap_std=1e-3, **kw) if cls is FastSLAM else cls(aps, **kw)  # FastSLAM: a certain map
    particles, w_prev = f.particles.copy(), f.w.copy()
    f.update(rssi)
    dr = rm.distance(rssi)
    logw = np.log(w_prev)
    for i, x in enumerate(particles):
        for j in range(m):
            de = float(np.linalg.norm(aps[j] - x))
            de_h = max(de, 0.1) if cls is FastSLAM else de      # FastSLAM's floor on h
            var = std[j] ** 2 + (1e-6 if cls is FastSLAM else 0.0)
            p = float(clf.p_los(np.array(de_h, F32), np.array(dr[j], F32)))
            logw[i] += ref_pair(Q, p, de_h, float(dr[j]), var)
    w = np.exp(logw - logw.max())
    np.testing.assert_allclose(f.w, w / w.sum(), rtol=2e-3, atol=1e-7)


def test_learned_mix_steps_allocate_nothing_pair_sized() -> None:
    rng = np.random.default_rng(1)
    m, n = 20, 3000
    aps = rng.uniform(0, 40, (m, 2))
    pos = 20 + np.cumsum(rng.normal(0, 0.7, (220, 2)), axis=0) % 15
    scans = RangingModel().rssi(np.linalg.norm(aps[None] - pos[:, None], axis=2)) + rng.normal(0, 3, (220, m))
    scans[rng.random(scans.shape) < 0.25] = np.nan
    for cls in (ParticleFilter, FastSLAM):
        fixed = cls(aps, n_particles=n, mode="mix", classifier=ConstantClassifier(0.6), seed=0,
                    initial_position=[20.0, 20.0])
        f = cls(aps, n_particles=n, mode="mix", classifier=ConstantClassifier(0.6), seed=0,
                initial_position=[20.0, 20.0], nlos_model="learned")
        assert f.nbytes == fixed.nbytes                          # no new buffers
        for t in range(20):
            f.predict([0.1, 0.0])
            f.update(scans[t])
        tracemalloc.start()
        try:
            start = tracemalloc.get_traced_memory()[0]
            tracemalloc.reset_peak()
            for t in range(20, 220):
                f.predict([0.1, 0.0])
                f.update(scans[t])
                f.estimate()
            end, peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
        assert end - start < 64 * KIB
        assert peak - start < m * n * 4                         # nothing (M, N)-sized per step
        assert np.all(np.isfinite(f.estimate()[0]))
