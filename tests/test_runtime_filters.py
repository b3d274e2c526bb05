"""ParticleFilter and FastSLAM end to end: convergence, bad inputs, never NaN, recovery, reset."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from deeplocnet.runtime import Classifier, FastSLAM, ParticleFilter, RangingModel

FILTERS = [ParticleFilter, FastSLAM]


@pytest.fixture(scope="module")
def lut(tmp_path_factory: pytest.TempPathFactory) -> Classifier:
    """A LUT of a sharp stand-in classifier: p_LOS ~ 0.95 at dr = de, falling as dr / de grows."""
    de_axis = np.expm1(np.linspace(0, np.log1p(60.0), 40))
    dr_axis = np.expm1(np.linspace(0, np.log1p(300.0), 50))
    z = 6.0 * (np.log1p(dr_axis[None, :]) - np.log1p(de_axis[:, None])) - 3.0
    path = Path(tmp_path_factory.mktemp("lut")) / "lut.npz"
    np.savez(path, de_axis=de_axis, dr_axis=dr_axis, p_los=(1 / (1 + np.exp(z))).astype(np.float32),
             meta=np.str_(json.dumps({"schema": 1, "kind": "lut", "axis_transform": "log1p"})))
    return Classifier.load(path)


def corridor(seed: int, steps: int = 40) -> dict[str, Any]:
    """A 44 m corridor, APs on both walls every 4 m, a straight walk along its axis at 1 m/step."""
    rng = np.random.default_rng(seed)
    xs = np.arange(0, 41, 8.0)
    aps = np.array([[x, 2.5 * (-1) ** i] for i, x in enumerate(xs)]
                   + [[x + 4, -2.5 * (-1) ** i] for i, x in enumerate(xs)])
    truth = np.stack([np.arange(steps + 1) * 1.0, np.zeros(steps + 1)], axis=1)
    odo = np.diff(truth, axis=0) + rng.normal(0, 0.1, (steps, 2))
    rm = RangingModel()
    dist = np.linalg.norm(aps[None] - truth[1:, None], axis=2)
    scans = rm.rssi(dist) + rng.normal(0, 2.0, dist.shape)       # 2 dB shadowing
    scans[dist > 20] = np.nan                                    # out of hearing range
    return {"aps": aps, "truth": truth, "odo": odo, "scans": scans, "rng": rng}


def run(f: ParticleFilter, c: dict[str, Any]) -> NDArray[np.float64]:
    errs = []
    for t in range(len(c["odo"])):
        f.predict(c["odo"][t])
        f.update(c["scans"][t])
        mean, cov = f.estimate()
        assert np.all(np.isfinite(mean)) and np.all(np.isfinite(cov))
        errs.append(float(np.linalg.norm(mean - c["truth"][t + 1])))
    return np.array(errs)


# RMSE over steps 5..40 (metres) measured with these seeds (PF nc 0.753, sc 0.535, hc 1.131;
# FastSLAM nc 1.132, sc 0.969); the bounds are 1.3x those (issue 18: they were 2-3x)
@pytest.mark.parametrize("cls, mode, bound", [
    (ParticleFilter, "nc", 1.3 * 0.753), (ParticleFilter, "sc", 1.3 * 0.535),
    (ParticleFilter, "hc", 1.3 * 1.131), (FastSLAM, "nc", 1.3 * 1.132), (FastSLAM, "sc", 1.3 * 0.969),
])
def test_tracks_a_straight_corridor_walk(cls: type[ParticleFilter], mode: str, bound: float,
                                         lut: Classifier) -> None:
    c = corridor(0)
    kw: dict[str, Any] = {}
    aps = c["aps"]
    if cls is FastSLAM:  # the prior map is off by ~1 m per axis
        aps = aps + c["rng"].normal(0, 1.0, aps.shape)
        kw["ap_std"] = 1.0
    f = cls(aps, n_particles=1000, mode=mode, classifier=lut if mode != "nc" else None,
            measurement_std=3.0, motion_std=0.2, initial_position=c["truth"][0], initial_std=1.0,
            seed=0, **kw)
    errs = run(f, c)
    rmse = float(np.sqrt(np.mean(errs[5:] ** 2)))
    assert rmse < bound, f"{cls.__name__} {mode}: RMSE {rmse:.2f} m"
    assert f.n_resamples > 0


def test_global_localisation_from_uniform_start() -> None:
    """The last 10 errors are at most 0.416 m (measured, seed 1); allowed 1.3x that."""
    c = corridor(1)
    pf = ParticleFilter(c["aps"], n_particles=2000, measurement_std=3.0, motion_std=0.2, seed=1)
    lo, hi = pf.bounds
    np.testing.assert_allclose(lo, c["aps"].min(axis=0) - 15.0)
    np.testing.assert_allclose(hi, c["aps"].max(axis=0) + 15.0)
    assert pf.estimate()[1][0, 0] > 100.0            # starts spread over the padded AP box
    errs = run(pf, c)
    assert np.all(errs[-10:] < 1.3 * 0.416), errs[-10:]


def test_fastslam_improves_the_ap_map() -> None:
    """Mean AP error 1.654 m in the prior, 1.038 m after the walk (measured, seed 2)."""
    c = corridor(2, steps=40)
    prior = c["aps"] + c["rng"].normal(0, 1.5, c["aps"].shape)
    fs = FastSLAM(prior, ap_std=1.5, n_particles=1000, measurement_std=3.0, motion_std=0.2,
                  initial_position=c["truth"][0], initial_std=0.3, seed=2)
    run(fs, c)
    mean, cov = fs.ap_estimates()
    before = np.linalg.norm(prior - c["aps"], axis=1).mean()
    after = np.linalg.norm(mean - c["aps"], axis=1).mean()
    assert after < before and after < 1.3 * 1.038
    assert cov.shape == (len(prior), 2, 2) and np.all(np.linalg.eigvalsh(cov) > 0)


def test_per_ap_frequencies_in_update() -> None:
    # the Android bridge passes one frequency per AP: 2.4 and 5 GHz APs differ by ~6.6 dB at equal range
    rng = np.random.default_rng(3)
    aps = rng.uniform(0, 20, (6, 2))
    f = np.array([2412.0, 5180.0, 2437.0, 5745.0, 2462.0, 5500.0])
    rm = RangingModel(frequency_mhz=f, tx_power_dbm=np.linspace(0, 5, 6))
    truth = np.array([10.0, 10.0])
    rssi = rm.rssi(np.linalg.norm(aps - truth, axis=1))
    for cls in FILTERS:
        flt = cls(aps, n_particles=2000, ranging=rm, measurement_std=0.5, seed=4)
        for _ in range(5):
            flt.predict([0.0, 0.0], motion_std=0.2)
            assert flt.update(rssi) == 6
        np.testing.assert_allclose(flt.estimate()[0], truth, atol=0.5)
    # a single-frequency model on the same readings is biased: the test above is not vacuous
    flt = ParticleFilter(aps, n_particles=2000, ranging=RangingModel(), measurement_std=0.5, seed=4)
    for _ in range(5):
        flt.predict([0.0, 0.0], motion_std=0.2)
        flt.update(rssi)
    assert np.linalg.norm(flt.estimate()[0] - truth) > 0.5


def test_ranging_with_wrong_per_ap_length_is_refused() -> None:
    with pytest.raises(ValueError, match="frequency_mhz"):
        ParticleFilter(np.zeros((4, 2)), ranging=RangingModel(frequency_mhz=[2412.0, 5180.0]))


# -- bad input --------------------------------------------------------------------

APS = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])


@pytest.mark.parametrize("kw, name", [
    ({"n_particles": 0}, "n_particles"), ({"n_particles": -3}, "n_particles"),
    ({"n_particles": 2.5}, "n_particles"), ({"n_particles": True}, "n_particles"),
    ({"mode": "soft"}, "mode"), ({"mode": "sc"}, "mode"), ({"mode": None}, "mode"),
    ({"sensing_range": 0.0}, "sensing_range"), ({"measurement_std": [1.0, 2.0]}, "measurement_std"),
    ({"measurement_std": -1.0}, "measurement_std"), ({"motion_std": [0.1, 0.2, 0.3]}, "motion_std"),
    ({"bounds": [[0, 0], [-1, 5]]}, "bounds"), ({"bounds": [0, 1]}, "bounds"),
    ({"initial_position": [1.0, 2.0, 3.0]}, "initial_position"),
    ({"initial_position": [np.nan, 0.0]}, "initial_position"),
    ({"initial_std": -1.0}, "initial_std"), ({"resample_threshold": 0.0}, "resample_threshold"),
    ({"recovery_fraction": 2.0}, "recovery_fraction"),
    ({"classifier": "lut.npz", "mode": "hc"}, "classifier"),
    ({"seed": "zero"}, "seed"), ({"nlos_draw": "per_step"}, "nlos_draw"),
])
@pytest.mark.parametrize("cls", FILTERS)
def test_bad_constructor_arguments(cls: type[ParticleFilter], kw: dict[str, Any], name: str) -> None:
    with pytest.raises(ValueError, match=name):
        cls(APS, **kw)


@pytest.mark.parametrize("aps", [np.zeros((3,)), np.zeros((3, 4)), np.zeros((0, 2)), [[0, np.inf]], "x"])
def test_bad_aps(aps: Any) -> None:
    with pytest.raises(ValueError, match="aps"):
        ParticleFilter(aps)


@pytest.mark.parametrize("cls", FILTERS)
def test_bad_step_inputs(cls: type[ParticleFilter]) -> None:
    f = cls(APS, n_particles=50, seed=0)
    for bad in ([1.0, 2.0], np.zeros((3, 1)), np.zeros(4), [[-50, -60, -70]], "abc", None):
        with pytest.raises(ValueError, match="rssi_dbm"):
            f.update(bad)  # type: ignore[arg-type]
    for bad_delta in ([1.0], [1.0, 2.0, 3.0], [[1.0, 2.0]], [np.nan, 0.0], [np.inf, 0.0], "ab"):
        with pytest.raises(ValueError, match="delta"):
            f.predict(bad_delta)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="motion_std"):
        f.predict([0.0, 0.0], motion_std=[-1.0, 1.0])
    with pytest.raises(ValueError, match="initial_position"):
        f.reset(initial_position=[1.0])
    assert np.all(np.isfinite(f.estimate()[0]))          # a refused call changed nothing


@pytest.mark.parametrize("cls", FILTERS)
def test_invalid_readings_are_skipped_and_counted(cls: type[ParticleFilter]) -> None:
    f = cls(APS, n_particles=200, seed=0, initial_position=[5.0, 5.0], initial_std=2.0)
    w0 = f.w.copy()
    assert f.update([np.nan, np.nan, np.nan]) == 0               # nothing heard: weights alone
    assert f.rejected_readings == 0
    assert f.update([np.inf, 5.0, -1e300]) == 0                  # all invalid: counted, weights alone
    assert f.update([-np.inf, 0.0, -150.0]) == 0
    assert f.rejected_readings == 6
    np.testing.assert_array_equal(f.w, w0)
    assert f.update([-55.0, 12.0, np.nan]) == 1                  # one valid, one rejected
    assert f.rejected_readings == 7 and f.n_used == 1
    assert not np.array_equal(f.w, w0)
    assert f.update([None, -50.0, None]) == 1                    # None (from JSON null) = not heard
    assert f.rejected_readings == 7


# -- never NaN ----------------------------------------------------------------------

@pytest.mark.parametrize("cls", FILTERS)
@pytest.mark.parametrize("mode", ["nc", "hc", "sc", "mix"])
def test_contradictory_readings_never_nan(cls: type[ParticleFilter], mode: str, lut: Classifier) -> None:
    aps = np.array([[0.0, 0.0], [40.0, 0.0], [0.0, 40.0], [40.0, 40.0]])
    f = cls(aps, n_particles=500, mode=mode, classifier=lut if mode != "nc" else None,
            measurement_std=0.01, seed=1)
    rm = RangingModel()
    # every AP claims to be 0.5 m away, with a tiny std: no position fits, all weights but one ~ 0
    for step in range(10):
        f.predict([0.0, 0.0])
        f.update(np.full(4, float(rm.rssi(0.5))) - (step % 3))
        mean, cov = f.estimate()
        assert np.all(np.isfinite(mean)) and np.all(np.isfinite(cov)) and np.isfinite(f.w).all()
        assert f.w.sum() == pytest.approx(1.0)
    # and then the strongest and the weakest reading a chip reports, alternately
    for step in range(6):
        f.update(np.array([-1e-9, -149.9, -1e-9, -149.9]) if step % 2 else np.array([-149.9] * 4))
        assert np.all(np.isfinite(f.estimate()[0]))


@pytest.mark.parametrize("cls", FILTERS)
def test_huge_motion_steps_stay_finite_and_in_bounds(cls: type[ParticleFilter]) -> None:
    f = cls(APS, n_particles=300, seed=2, initial_position=[1.0, 1.0])
    for delta in ([1e12, -1e12], [1e300, 1e300], [-1.7e308, 1.7e308]):
        f.predict(delta)
        mean, cov = f.estimate()
        assert np.all(np.isfinite(mean)) and np.all(np.isfinite(cov))
        lo, hi = f.bounds
        assert np.all(f.particles >= lo) and np.all(f.particles <= hi)
        f.update([-60.0, -70.0, -65.0])
        assert np.all(np.isfinite(f.estimate()[0]))


class NaNClassifier(Classifier):
    """A broken user classifier: every probability is NaN."""

    meta: dict[str, Any] = {}

    def p_los(self, de: Any, dr: Any, out: NDArray[np.float32] | None = None) -> NDArray[np.float32]:
        shape = np.broadcast_shapes(np.shape(de), np.shape(dr))
        if out is None:
            out = np.empty(shape, dtype=np.float32)
        out.fill(np.nan)
        return out


@pytest.mark.filterwarnings("ignore:invalid value encountered")  # NaN in, by design
@pytest.mark.parametrize("cls", FILTERS)
def test_all_weights_lost_recovers(cls: type[ParticleFilter]) -> None:
    n = 1000
    f = cls(APS, n_particles=n, mode="mix", classifier=NaNClassifier(), seed=3,
            initial_position=[50.0, 50.0], recovery_fraction=0.2)
    before = f.particles.copy()
    assert f.update([-50.0, -55.0, -60.0]) == 3
    assert f.n_recoveries == 1
    np.testing.assert_allclose(f.w, 1.0 / n)
    moved = np.any(f.particles != before, axis=1)
    assert moved.sum() == round(0.2 * n)                         # exactly the recovered share
    lo, hi = f.bounds
    fresh = f.particles[moved]
    assert np.all(fresh >= lo) and np.all(fresh <= hi) and fresh.std(axis=0).min() > 5.0
    mean, cov = f.estimate()
    assert np.all(np.isfinite(mean)) and np.all(np.isfinite(cov))


@pytest.mark.parametrize("cls", FILTERS)
def test_all_weights_minus_inf_recovers(cls: type[ParticleFilter]) -> None:
    f = cls(APS, n_particles=400, seed=4)
    f.logw.fill(-np.inf)                                        # as if every weight had underflowed
    f.update([-50.0, -55.0, -60.0])
    assert f.n_recoveries == 1 and np.isfinite(f.w).all() and f.w.sum() == pytest.approx(1.0)
    f.update([-50.0, -55.0, -60.0])                              # and it carries on normally
    assert f.n_recoveries == 1
    assert np.all(np.isfinite(f.estimate()[0]))


@pytest.mark.parametrize("cls", FILTERS)
def test_reset(cls: type[ParticleFilter]) -> None:
    f = cls(APS, n_particles=300, seed=5, initial_position=[1.0, 1.0])
    for _ in range(3):
        f.predict([1.0, 0.5])
        f.update([-50.0, 7.0, -60.0])
    f.reset(initial_position=[4.0, 3.0])
    np.testing.assert_allclose(f.estimate()[0], [4.0, 3.0])
    np.testing.assert_allclose(f.w, 1 / 300)
    assert f.rejected_readings == 0 and f.n_resamples == 0
    f.reset()                                                    # uniform over the bounds
    lo, hi = f.bounds
    assert np.all(f.particles >= lo) and np.all(f.particles <= hi)
    assert f.estimate()[1][0, 0] > 50.0


def test_3d_filters_run(lut: Classifier) -> None:
    """Errors after 8 scans, seed 6: PF 1.13-1.14 m, FastSLAM 1.543 m (measured); 1.3x allowed."""
    rng = np.random.default_rng(6)
    aps = rng.uniform(0, 20, (8, 3))
    truth = np.array([10.0, 10.0, 3.0])
    rm = RangingModel()
    for cls, measured in zip(FILTERS, (1.136, 1.543), strict=True):
        f = cls(aps, n_particles=3000, mode="sc", classifier=lut, measurement_std=1.0, seed=6)
        assert f.dim == 3
        for _ in range(8):
            f.predict([0.0, 0.0, 0.0], motion_std=0.2)
            f.update(rm.rssi(np.linalg.norm(aps - truth, axis=1)) + rng.normal(0, 1, 8))
        mean, cov = f.estimate()
        assert mean.shape == (3,) and cov.shape == (3, 3)
        assert np.linalg.norm(mean - truth) < 1.3 * measured


def test_tiny_path_loss_exponent_stays_finite() -> None:
    # n = 0.01 maps -140 dBm to 10^1000 m: the filter clamps the range and carries on
    rm = RangingModel(path_loss_exponent=0.01)
    for cls in FILTERS:
        f = cls(APS, n_particles=200, ranging=rm, seed=7)
        assert f.update([-140.0, -60.0, -149.0]) == 3
        assert f.n_recoveries == 0 and np.all(np.isfinite(f.estimate()[0]))


@pytest.mark.parametrize("cls", FILTERS)
def test_estimate_is_the_weighted_mean_and_covariance(cls: type[ParticleFilter]) -> None:
    f = cls(np.array([[0.0, 0.0, 0.0], [9.0, 1.0, 2.0], [3.0, 8.0, 1.0]]), n_particles=500, seed=8,
            resample_threshold=1e-9)
    f.update([-55.0, -60.0, -58.0])
    mean, cov = f.estimate()
    x, w = f.particles.copy(), f.w.copy()
    np.testing.assert_allclose(mean, np.average(x, axis=0, weights=w), rtol=1e-12)
    np.testing.assert_allclose(cov, np.cov(x.T, aweights=w, bias=True), rtol=1e-9, atol=1e-9)
    again = f.estimate()                                  # no state was disturbed
    np.testing.assert_array_equal(again[0], mean)
    np.testing.assert_array_equal(f.w, w)


@pytest.mark.parametrize("mode", ["nc", "hc", "sc", "mix"])
def test_fastslam_with_a_certain_map_weighs_like_the_particle_filter(mode: str, lut: Classifier) -> None:
    """Two implementations, one model: with ap_std -> 0 FastSLAM's weights are the PF's."""
    rng = np.random.default_rng(9)
    aps = rng.uniform(0, 30, (8, 2))
    rssi = RangingModel().rssi(np.linalg.norm(aps - [12.0, 14.0], axis=1)) + rng.normal(0, 3, 8)
    rssi[2] = np.nan
    kw: dict[str, Any] = dict(n_particles=2000, mode=mode, classifier=lut if mode != "nc" else None,
                              measurement_std=rng.uniform(2, 5, 8), resample_threshold=1e-9, seed=10)
    pf = ParticleFilter(aps, **kw)
    fs = FastSLAM(aps, ap_std=1e-4, **kw)
    np.testing.assert_array_equal(pf.particles, fs.particles)   # same generator, same draws
    for _ in range(2):
        pf.update(rssi)
        fs.update(rssi)
    np.testing.assert_allclose(fs.w, pf.w, rtol=1e-4, atol=1e-9)
    assert pf.w.max() > 10 / 2000                               # and the weights are informative


def test_predict_moves_by_delta_with_the_stated_noise() -> None:
    pf = ParticleFilter(APS, n_particles=20000, motion_std=[0.3, 0.6], initial_position=[5.0, 5.0],
                        bounds=[[-100, -100], [100, 100]], seed=11)
    pf.predict([1.0, -2.0])
    x = pf.particles
    np.testing.assert_allclose(x.mean(axis=0), [6.0, 3.0], atol=5 * 0.6 / np.sqrt(20000))
    np.testing.assert_allclose(x.std(axis=0), [0.3, 0.6], rtol=0.03)
    pf.predict([0.0, 0.0], motion_std=[2.0, 2.0])                # per-call override
    np.testing.assert_allclose(pf.particles.std(axis=0), np.sqrt([0.09 + 4, 0.36 + 4]), rtol=0.03)


def test_uniform_start_over_given_bounds() -> None:
    b = [[-5.0, 2.0, 0.0], [15.0, 4.0, 3.0]]
    f = FastSLAM(np.array([[0.0, 3.0, 1.0], [10.0, 3.0, 2.0]]), bounds=b, n_particles=20000, seed=12)
    x = f.particles
    assert np.all(x >= b[0]) and np.all(x <= b[1])
    np.testing.assert_allclose(x.mean(axis=0), np.mean(b, axis=0), atol=0.2)
    np.testing.assert_allclose(x.std(axis=0), (np.array(b[1]) - b[0]) / np.sqrt(12), rtol=0.03)


@pytest.mark.filterwarnings("error")
@pytest.mark.parametrize("dim", [2, 3])
def test_fastslam_extreme_prior_stays_finite(dim: int) -> None:
    """A 10 km prior std against a 1 cm ranging std: float32 cancellation territory (found by fuzzing)."""
    rng = np.random.default_rng(13)
    aps = rng.uniform(-50, 50, (4, dim))
    fs = FastSLAM(aps, ap_std=1e4, n_particles=100, measurement_std=0.01, motion_std=100.0, seed=13)
    for _ in range(40):
        fs.predict(rng.normal(0, 1, dim))
        fs.update(rng.uniform(-100, -20, 4))
        mean, cov = fs.estimate()
        assert np.isfinite(mean).all() and np.isfinite(cov).all()
    means, covs = fs.particle_maps()
    assert np.isfinite(means).all() and np.isfinite(covs).all()
    lo, hi = fs.bounds
    assert np.all(means >= np.minimum(lo, aps.min(axis=0) - 5e4) - 1)
    diag = np.diagonal(covs, axis1=2, axis2=3)
    assert np.all(np.abs(covs) <= np.sqrt(diag[..., :, None] * diag[..., None, :]) * (1 + 1e-5))


@pytest.mark.filterwarnings("error")
def test_seeded_fuzz_never_nan_never_warns(lut: Classifier) -> None:
    """Random filters (dims, modes, absurd stds and scales) fed absurd readings and steps."""
    odd = np.array([np.nan, np.inf, -np.inf, 0.0, 1e300, -1e300, -149.999, -150.0, -1e-300, -1e-9,
                    -30.0, -60.0, -90.0, -120.0, 5e-324, -5e-324])
    for trial in range(80):
        rng = np.random.default_rng(1000 + trial)
        dim, m, n = int(rng.integers(2, 4)), int(rng.integers(1, 8)), int(rng.integers(1, 200))
        mode = str(rng.choice(["nc", "hc", "sc", "mix"]))
        kw: dict[str, Any] = dict(
            n_particles=n, mode=mode, classifier=lut if mode != "nc" else None,
            measurement_std=float(rng.choice([1e-9, 0.01, 3.0, 1e4])),   # 1e4: the limit
            motion_std=float(rng.choice([1e-9, 0.5, 100.0])), seed=trial, range_gate=bool(rng.integers(2)),
            initial_position=None if rng.random() < 0.5 else rng.uniform(-10, 10, dim))
        aps = rng.uniform(-50, 50, (m, dim)) * float(rng.choice([1e-3, 1.0, 100.0]))
        f = (FastSLAM(aps, ap_std=float(rng.choice([1e-9, 1.0, 1e4])), **kw) if trial % 2
             else ParticleFilter(aps, **kw))
        for _ in range(15):
            if rng.random() < 0.5:
                f.predict(float(rng.choice([0.0, 1.0, 1e6, 1e300])) * rng.normal(size=dim))
            f.update(rng.choice(odd, m) if rng.random() < 0.5 else rng.uniform(-100, -20, m))
            if rng.random() < 0.05:
                f.reset(None if rng.random() < 0.5 else np.zeros(dim))
            mean, cov = f.estimate()
            assert np.isfinite(mean).all() and np.isfinite(cov).all(), trial
            assert f.w.sum() == pytest.approx(1.0), trial
        if isinstance(f, FastSLAM):
            am, ac = f.ap_estimates()
            assert np.isfinite(am).all() and np.isfinite(ac).all(), trial


@pytest.mark.parametrize("cls", FILTERS)
def test_sc_per_ap_draw_keeps_more_effective_particles(cls: type[ParticleFilter], lut: Classifier) -> None:
    # dn is a hypothesis about the reading: drawn per pair, its noise ranks the particles at
    # random, weighted by p_NLOS, so the stream has walls: 12 dB more loss on a third of the readings
    c = corridor(seed=3)
    c["scans"] = c["scans"] - 12.0 * (c["rng"].random(c["scans"].shape) < 1 / 3)
    ess = {}
    for draw in ("per_ap", "per_pair"):
        f = cls(c["aps"], n_particles=2000, mode="sc", classifier=lut, measurement_std=3.0,
                initial_position=[0.0, 0.0], initial_std=1.0, seed=0, nlos_draw=draw)
        values = []
        for t in range(len(c["odo"])):
            f.predict(c["odo"][t])
            f.update(c["scans"][t])
            values.append(f.ess)
        ess[draw] = float(np.median(values))
    print(f"{cls.__name__} median ESS of 2000: {ess}")
    assert ess["per_ap"] > 3 * ess["per_pair"]
