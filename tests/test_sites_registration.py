"""AP plan to floor map: footprint candidates, and the evidence search recovering a planted transform."""

from __future__ import annotations

import math

import numpy as np
import pytest

from deeplocnet.experiments.register import register
from deeplocnet.experiments.replay import ReplayConfig, replay
from deeplocnet.runtime import FloorMap
from deeplocnet.sites.registration import Registration, footprint_candidates
from deeplocnet.sites.robot_trial import Trial

RES = 0.25


def _l_corridor() -> FloorMap:
    """A 2 m wide L: 40 m along x at y in [0, 2], then 24 m up x in [38, 40] (asymmetric)."""
    occ = np.ones((int(30 / RES), int(44 / RES)), dtype=bool)
    occ[0:int(2 / RES), 0:int(40 / RES)] = False
    occ[0:int(26 / RES), int(38 / RES):int(40 / RES)] = False
    return FloorMap(occ, resolution=RES)


def _walk() -> np.ndarray:
    """Waypoints 1 m apart along the L's centre line (map frame)."""
    east = np.column_stack([np.arange(1.0, 39.0), np.full(38, 1.0)])
    north = np.column_stack([np.full(23, 39.0), np.arange(2.0, 25.0)])
    return np.vstack([east, north])


APS_MAP = np.array([[3.0, 3.2], [12.0, -1.0], [20.0, 3.0], [28.0, -1.2], [36.0, 3.0],
                    [41.0, 6.0], [37.0, 12.0], [41.0, 18.0], [37.0, 24.0], [8.0, -1.0]])
PLANTED = Registration(math.radians(35.0), (6.0, -4.0))     # plan -> map


def plan_aps() -> np.ndarray:
    """APS_MAP in the AP plan's own frame: the planted transform undone."""
    c, s = math.cos(-PLANTED.rotation_rad), math.sin(-PLANTED.rotation_rad)
    out: np.ndarray = (APS_MAP - np.asarray(PLANTED.offset)) @ np.array([[c, -s], [s, c]]).T
    return out


def _trial(rng: np.random.Generator) -> Trial:
    """Readings from a log-distance model (-40 dBm at 1 m, n = 2, 4 dB noise), a scan every
    5 waypoints; odometry with a 1 deg/m heading drift; the AP plan in its own frame."""
    path = _walk()
    plan = plan_aps()
    d = np.linalg.norm(path[:, None, :] - APS_MAP[None, :, :], axis=2)
    rssi = -40.0 - 20.0 * np.log10(np.maximum(d, 1.0)) + rng.normal(0.0, 4.0, d.shape)
    rssi[np.arange(len(path)) % 5 != 0] = np.nan
    steps = np.diff(path, axis=0)
    drift = np.cumsum(np.radians(1.0) * np.linalg.norm(steps, axis=1)) + 0.7   # odometry frame
    cs, sn = np.cos(drift), np.sin(drift)
    odo_steps = np.column_stack([cs * steps[:, 0] - sn * steps[:, 1], sn * steps[:, 0] + cs * steps[:, 1]])
    odom = np.vstack([np.zeros(2), np.cumsum(odo_steps, axis=0)])
    m = len(APS_MAP)
    return Trial([f"ap{i}" for i in range(m)], [f"00:00:00:00:00:{i:02x}" for i in range(m)],
                 np.column_stack([plan, np.zeros(m)]), rssi,
                 np.column_stack([odom, np.zeros(len(path))]),
                 np.column_stack([path, np.zeros(len(path))]))


def _error(reg: Registration) -> float:
    """Mean distance (m) between the APs placed by ``reg`` and where they are."""
    placed = reg.apply(_trial(np.random.default_rng(0)).ap_pos[:, :2])
    return float(np.linalg.norm(placed - APS_MAP, axis=1).mean())


def test_apply_and_moved_are_rigid_transforms() -> None:
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0]])
    out = Registration(math.pi / 2, (1.0, 1.0)).apply(pts)
    np.testing.assert_allclose(out, [[1.0, 1.0], [1.0, 2.0], [-1.0, 1.0]], atol=1e-12)
    moved = Registration(0.0, (0.0, 0.0)).moved(math.pi, (0.0, 0.0), pivot=[1.0, 0.0])
    np.testing.assert_allclose(moved.apply(pts), [[2.0, 0.0], [1.0, 0.0], [2.0, -2.0]], atol=1e-12)


def test_footprint_candidates_include_the_planted_transform() -> None:
    trial = _trial(np.random.default_rng(0))
    cands = footprint_candidates(_l_corridor(), trial.ap_pos[:, :2], keep=8)
    assert cands[0].score == pytest.approx(1.0)
    assert min(_error(c) for c in cands) < 3.5       # measured 2.92 m: a grid step or two off


def test_register_recovers_a_planted_rotation_and_offset() -> None:
    """Geometry narrows the search, the filter's evidence picks (12 seeds x 800 particles).
    Measured: mean AP error 1.81 m, rotation 31 deg against the planted 35 (the same with 3 seeds)."""
    trial = _trial(np.random.default_rng(0))
    fm = _l_corridor()
    cfg = ReplayConfig(algo="pf", mode="nc", map_particles=800)
    reg, table = register(trial, fm, cfg, classifier=None, particles=800)
    assert len(table) >= 8
    assert _error(reg) < 2.4
    turn = (reg.rotation_rad - PLANTED.rotation_rad + math.pi) % (2 * math.pi) - math.pi
    assert abs(turn) < math.radians(6)
    res = replay(trial, cfg, classifier=None, seed=0, floor_map=fm, registration=reg, n_particles=2000)
    assert res.frame == "map" and res.smoothed is not None
    assert res.extra["smoothed_ate_se2_m"] < 1.5 < res.odometry_ate_se2_m   # odometry drifts away


def test_bad_arguments_are_named() -> None:
    with pytest.raises(ValueError, match="ap_xy"):
        footprint_candidates(_l_corridor(), np.zeros((1, 2)))
    with pytest.raises(ValueError, match="near_m"):
        footprint_candidates(_l_corridor(), APS_MAP, near_m=0.0)



def test_an_hc_replay_is_registered_with_the_mixture(monkeypatch: pytest.MonkeyPatch) -> None:
    """hc drops a different set of readings at each particle, so its evidence is not that of
    the same data under each registration: the search runs the PF in sc for an hc replay."""
    from deeplocnet.experiments import register as reg_mod

    seen: list[tuple[str, str]] = []

    def fake(trial, floor_map, cfg, reg, classifier, particles, seeds):  # type: ignore[no-untyped-def]
        seen.append((cfg.algo, cfg.mode))
        return 0.0

    monkeypatch.setattr(reg_mod, "_evidence", fake)
    trial, fm = _trial(np.random.default_rng(0)), _l_corridor()
    for mode, expect in (("hc", "sc"), ("sc", "sc"), ("nc", "nc"), ("mix", "mix")):
        seen.clear()
        reg_mod.register(trial, fm, ReplayConfig(algo="fastslam", mode=mode), classifier=None,
                         candidates=2)
        assert seen and set(seen) == {("pf", expect)}, (mode, seen)
