"""Pose particles (runtime/pose.py): predict variants against a per-particle float64 loop,
the circular heading estimate, resampling/reset/recovery of the pose rows, a drifting odometry."""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from deeplocnet.runtime import FastSLAM, ParticleFilter, RangingModel

POSE_KW: dict[str, Any] = {"pose": True, "heading_std": 0.03, "initial_heading_std": 0.2,
                           "drift_std": 0.002, "initial_drift_std": 0.02, "scale_std": 0.01,
                           "initial_scale_std": 0.05}


def loop_predict(pos: NDArray[Any], state: NDArray[Any], rng: np.random.Generator, step: NDArray[Any],
                 std: NDArray[Any], kw: dict[str, Any], per_metre: bool) -> tuple[NDArray[Any], NDArray[Any]]:
    """One predict, particle by particle, with the draws the runtime makes in its order."""
    n, dim = pos.shape
    dist = math.hypot(step[0], step[1])
    root_u = math.sqrt(dist) if per_metre else 1.0
    zh = rng.standard_normal(n) if kw["heading_std"] > 0 and root_u > 0 else np.zeros(n)
    zd = rng.standard_normal(n) if kw["drift_std"] > 0 and root_u > 0 else np.zeros(n)
    zs = rng.standard_normal(n) if kw["scale_std"] > 0 and root_u > 0 else np.zeros(n)
    noise = rng.standard_normal((dim, n))
    pos, state = pos.copy(), state.copy()
    for i in range(n):
        theta, drift, logs = state[:, i]
        theta = theta + kw["heading_std"] * root_u * zh[i] + drift * dist
        drift = drift + kw["drift_std"] * root_u * zd[i]
        logs = logs + kw["scale_std"] * root_u * zs[i]
        s = math.exp(logs)
        dx = s * (math.cos(theta) * step[0] - math.sin(theta) * step[1])
        dy = s * (math.sin(theta) * step[0] + math.cos(theta) * step[1])
        pos[i, 0] += std[0] * noise[0, i] + dx
        pos[i, 1] += std[1] * noise[1, i] + dy
        if dim == 3:
            pos[i, 2] += std[2] * noise[2, i] + step[2]
        state[:, i] = theta, drift, logs
    return pos, state


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("unit", ["per_metre", "per_predict"])
@pytest.mark.parametrize("cls", [ParticleFilter, FastSLAM])
def test_pose_predict_variants_match_per_particle_loop(dim: int, unit: str,
                                                       cls: type[ParticleFilter]) -> None:
    rng0 = np.random.default_rng(1)
    aps = rng0.uniform(0, 50, (5, dim))
    std = np.array([0.1, 0.2, 0.05][:dim])
    f = cls(aps, n_particles=40, initial_position=[20.0] * dim, initial_std=1.0, motion_std=std,
            pose_noise=unit, initial_heading=0.4, bounds=[[-1e3] * dim, [1e3] * dim], seed=5, **POSE_KW)
    heading = 0.4
    moves = [("delta", (1.2, -0.7, 0.3)), ("odo", (0.8, 0.1, 0.25)), ("step", (0.7, 2.9)),
             ("odo", (0.0, 0.0, -0.5)), ("delta", (0.0, 0.0, 0.0)), ("step", (0.0, -1.0))]
    for kind, args in moves:
        assert f.heading_offsets is not None
        pos, state = f.particles.copy(), np.array(f.heading_offsets)
        rng = copy.deepcopy(f.rng)
        if kind == "delta":
            step = np.array(args[:dim])
            f.predict(step)
            if step[0] or step[1]:
                heading = math.atan2(step[1], step[0])
        elif kind == "odo":
            fw, left, dth = args
            psi = heading + dth / 2
            step = np.zeros(dim)
            step[:2] = fw * math.cos(psi) - left * math.sin(psi), fw * math.sin(psi) + left * math.cos(psi)
            f.predict_odometry(fw, left, dth)
            heading += dth
        else:
            length, h = args
            step = np.zeros(dim)
            step[:2] = length * math.cos(h), length * math.sin(h)
            f.predict_step(length, h)
            heading = h
        ref_pos, ref_state = loop_predict(pos, state, rng, step, std, POSE_KW, unit == "per_metre")
        np.testing.assert_allclose(f.particles, ref_pos, rtol=0, atol=1e-5)   # float32 trig
        np.testing.assert_allclose(f.heading_offsets, ref_state, rtol=0, atol=1e-12)
        assert f.heading_reference == pytest.approx((heading + math.pi) % (2 * math.pi) - math.pi)


def test_pose_off_odometry_and_step_are_map_frame_predicts() -> None:
    aps = np.random.default_rng(0).uniform(0, 30, (6, 2))
    a = ParticleFilter(aps, n_particles=100, initial_position=[10, 10], seed=2, initial_heading=0.3)
    b = ParticleFilter(aps, n_particles=100, initial_position=[10, 10], seed=2, initial_heading=0.3)
    a.predict_odometry(1.0, 0.5, 0.2)
    psi = 0.3 + 0.1
    b.predict([math.cos(psi) - 0.5 * math.sin(psi), math.sin(psi) + 0.5 * math.cos(psi)])
    np.testing.assert_allclose(a.particles, b.particles, rtol=0, atol=1e-12)
    a.predict_step(0.7, -2.0)
    b.predict([0.7 * math.cos(-2.0), 0.7 * math.sin(-2.0)])
    np.testing.assert_allclose(a.particles, b.particles, rtol=0, atol=1e-12)
    assert a.estimate_heading() == pytest.approx((-2.0, 0.0)) and a.heading_offsets is None


def test_estimate_heading_is_circular() -> None:
    pf = ParticleFilter(np.zeros((3, 2)), n_particles=1000, initial_position=[0, 0], seed=3,
                        pose=True, initial_heading_std=0.1, initial_heading=math.pi - 0.05)
    mean, std = pf.estimate_heading()
    assert pf.heading_offsets is not None
    h = pf.initial_heading + pf.heading_offsets[0]
    ref = math.atan2(np.mean(np.sin(h)), np.mean(np.cos(h)))
    assert mean == pytest.approx(ref, abs=1e-9)
    assert abs(abs(mean) - math.pi) < 0.05            # straddles +-pi, not a linear mean near 0
    assert std == pytest.approx(0.1, rel=0.1)


def test_pose_rows_follow_resampling_reset_and_recovery() -> None:
    aps = np.random.default_rng(4).uniform(0, 30, (6, 2))
    pf = ParticleFilter(aps, n_particles=500, initial_position=[15, 15], initial_std=3.0, seed=4, **POSE_KW)
    assert pf.heading_offsets is not None
    pairs = set(zip(pf.particles[:, 0].round(9), pf.heading_offsets[0].round(9), strict=True))
    rssi = RangingModel().rssi(np.linalg.norm(aps - [15, 15], axis=1))
    resamples = pf.n_resamples
    pf.update(rssi)
    assert pf.n_resamples > resamples
    after = set(zip(pf.particles[:, 0].round(9), pf.heading_offsets[0].round(9), strict=True))
    assert after <= pairs and len(after) < len(pairs)  # copies of (position, pose) pairs, never mixed
    pf.reset(initial_position=[1.0, 1.0])
    np.testing.assert_allclose(np.std(pf.heading_offsets[0]), 0.2, rtol=0.15)
    pf._pose.state[0] = 5.0                            # type: ignore[union-attr]
    pf.logw.fill(-np.inf)
    pf.logw[0] = np.nan
    pf._recover()
    fresh = pf.heading_offsets[0] != 5.0
    assert pf.n_recoveries == 1 and fresh.sum() == 50   # recovery_fraction 0.1 drawn from the prior


def test_heading_state_tracks_a_drifting_odometry() -> None:
    """Odometry turning 1 deg/m too far: the pose state keeps the estimate on the path."""
    rng = np.random.default_rng(8)
    aps = rng.uniform(-5, 65, (20, 2))
    rm = RangingModel()
    truth, err = np.array([0.0, 30.0]), {}
    drift = math.radians(1.0)
    steps = 80
    scans = []
    for _ in range(steps):
        truth = truth + [0.75, 0.0]
        scans.append(rm.rssi(np.linalg.norm(aps - truth, axis=1)) + rng.normal(0, 2, 20))
    for pose in (False, True):
        pf = ParticleFilter(aps, n_particles=2000, measurement_std=6.0, motion_std=0.1,
                            initial_position=[0.0, 30.0], seed=1, pose=pose, initial_drift_std=0.03,
                            heading_std=0.002)
        pos = np.array([0.0, 30.0])
        for t in range(steps):
            pf.predict_odometry(0.75, 0.0, drift * 0.75)     # the odometry believes it turns
            pos = pos + [0.75, 0.0]
            if t % 4 == 3:
                pf.update(scans[t])
        err[pose] = float(np.linalg.norm(pf.estimate()[0] - pos))
    print(err)
    assert err[True] < 0.5 * err[False]


@pytest.mark.parametrize("kw, frag", [
    ({"pose": 1}, "pose == 1"), ({"heading_std": -0.1}, "heading_std == -0.1"),
    ({"initial_scale_std": math.nan}, "initial_scale_std == nan"),
    ({"pose_noise": "per_second"}, "pose_noise == 'per_second'"),
    ({"initial_heading": math.inf}, "initial_heading == inf"),
])
def test_pose_bad_arguments(kw: dict[str, Any], frag: str) -> None:
    with pytest.raises(ValueError, match=frag):
        ParticleFilter(np.zeros((2, 2)), n_particles=5, **kw)


def test_predict_variants_bad_arguments() -> None:
    pf = ParticleFilter(np.zeros((2, 2)), n_particles=5, pose=True)
    with pytest.raises(ValueError, match="forward == nan"):
        pf.predict_odometry(math.nan, 0.0, 0.0)
    with pytest.raises(ValueError, match="dtheta == 'x'"):
        pf.predict_odometry(1.0, 0.0, "x")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="length == -1.0"):
        pf.predict_step(-1.0, 0.0)
    with pytest.raises(ValueError, match="heading == inf"):
        pf.predict_step(1.0, math.inf)
