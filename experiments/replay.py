"""Replay a recorded trial (the NAME building robot run) through PF or FastSLAM.

    trial = load_trial("aps.csv", "trial1/wifi.csv", "trial1/odom.csv", "trial1/ground_truth.csv")
    result = replay(trial, ReplayConfig(algo="fastslam", mode="sc"), classifier=clf, seed=0)
    result.trajectory        # (T, 2) one pose per wifi row, in the AP frame (metres)
    result.ate_m             # RMSE after a Sim(2) alignment to the ground truth
    result.odometry_ate_m    # the same for the raw odometry

Formats (docs in ../shared/data/README.md): ``aps.csv`` has ``column, name,
bssid, x_m, y_m, z_m`` (``column`` = column in ``wifi.csv``); ``wifi.csv`` one
row per waypoint, dBm, 0 = not heard; ``odom.csv`` / ``ground_truth.csv``
x, y, z per row. The three frames differ.

How the frames are tied together without the ground truth: the robot moves
by the odometry increments, rotated into the AP frame. That rotation and the
start are found from WiFi alone - each fresh scan gives a coarse fix (the
RSSI-weighted centroid of the APs heard) and a rigid (SE(2)) Umeyama fit of
the odometry at those rows onto the fixes gives heading and start.

Stale readings: a phone's scan list repeats cached entries. A reading equal
to that AP's previous reading is not a new measurement and is not fed again
(``fresh_only``); in trial 1 only 5 of 48 rows differ from the row before,
and one of those (row 19) holds nothing but row 7's values, so 4 scans are used.
Feeding the stale rows would pin the estimate where the last scan was.

Geometry: the filter runs in 3D with z pinned at ``height_m`` (motion std
~0 on z), so ranges to APs one floor up or down are 3D distances while the
estimate stays on the robot's floor; the reported trajectory is (x, y).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from deeplocnet.experiments.alignment import ate, umeyama
from deeplocnet.runtime import Classifier, FastSLAM, ParticleFilter, RangingModel
from deeplocnet.sites.robot_trial import Trial, fresh_readings, new_scan_rows

__all__ = ["ReplayConfig", "ReplayResult", "initial_pose", "replay", "wifi_fixes"]

# z is pinned: a motion std this small keeps the cloud on the robot's floor
PINNED_Z_STD_M = 1e-3


# -- WiFi-only initialisation ---------------------------------------------------
def wifi_fixes(rssi: NDArray[np.float64], ap_xy: NDArray[np.float64], *,
               power: float = 1.0) -> NDArray[np.float64]:
    """RSSI-weighted AP centroid per row, weights ``(10^(dBm/10))^power``; NaN rows stay NaN."""
    lin = np.where(np.isnan(rssi), 0.0, 10.0 ** (np.nan_to_num(rssi, nan=-200.0) / 10.0 * power))
    total = lin.sum(axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        out: NDArray[np.float64] = (lin @ ap_xy) / total
    return out


@dataclass(frozen=True)
class ReplayConfig:
    """Every parameter of a replay run (all metres / dBm)."""

    algo: str = "fastslam"            # "pf" or "fastslam"
    mode: str = "sc"                  # nc, hc, sc, mix
    n_particles: int = 3000
    motion_std_m: float = 1.0         # per axis per step (the paper: 1 m, from ORB-SLAM)
    measurement_std_m: float = 10.0   # range likelihood std
    ap_std_m: float = 0.8             # FastSLAM AP prior std (the authors' <= 0.8 m)
    sensing_range_m: float = 15.0
    tx_power_dbm: float = 0.0         # the paper's ranging: FSPL from 0 dBm
    path_loss_exponent: float = 2.0
    frequency_mhz: float = 2437.0
    height_m: float = 0.0             # robot's z in the AP frame
    initial_std_m: float = 3.0        # spread around the WiFi-derived start
    fresh_only: bool = True           # feed only readings that changed since the AP's last one
    bounds_pad_m: float = 5.0         # particles stay within the APs' box padded by this
    fix_power: float = 1.0            # centroid weight exponent for the initial fixes
    start_xy: tuple[float, float] | None = None    # known start in the AP frame (else from WiFi)
    heading_deg: float | None = None  # known odometry-to-AP-frame rotation (else from WiFi)
    nlos_model: str = "fixed"         # mix's q: fixed constants or the classifier's "learned" one

    def __post_init__(self) -> None:
        if self.algo not in ("pf", "fastslam"):
            raise ValueError(f"algo == {self.algo!r}, must be 'pf' or 'fastslam'")
        if self.mode not in ("nc", "hc", "sc", "mix"):
            raise ValueError(f"mode == {self.mode!r}, must be nc, hc, sc or mix")
        if self.nlos_model not in ("fixed", "learned"):
            raise ValueError(f"nlos_model == {self.nlos_model!r}, must be 'fixed' or 'learned'")
        if self.n_particles <= 0:
            raise ValueError(f"n_particles == {self.n_particles!r}, must be > 0")
        for name in ("motion_std_m", "measurement_std_m", "ap_std_m", "sensing_range_m",
                     "path_loss_exponent", "frequency_mhz", "initial_std_m", "fix_power",
                     "bounds_pad_m"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} == {v!r}, must be finite and > 0")
        if self.start_xy is not None and (len(self.start_xy) != 2 or not np.all(np.isfinite(self.start_xy))):
            raise ValueError(f"start_xy == {self.start_xy!r}, must be two finite numbers (m)")
        if self.heading_deg is not None and not np.isfinite(self.heading_deg):
            raise ValueError(f"heading_deg == {self.heading_deg!r}, must be finite")


@dataclass
class ReplayResult:
    trajectory: NDArray[np.float64]          # (T, 2) AP frame
    odometry_in_ap_frame: NDArray[np.float64]  # (T, 2) odometry placed by the WiFi-only fit
    used_rows: NDArray[np.bool_]             # rows whose scan was fed to the filter
    heading_rad: float
    start_xy: NDArray[np.float64]
    config: ReplayConfig
    ate_m: float | None = None
    odometry_ate_m: float | None = None
    ate_se2_m: float | None = None           # rigid alignment (no scale), a stricter check
    odometry_ate_se2_m: float | None = None
    aligned: NDArray[np.float64] | None = None          # trajectory aligned to ground truth
    odometry_aligned: NDArray[np.float64] | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "trajectory": np.round(self.trajectory, 4).tolist(),
            "n_rows": int(self.trajectory.shape[0]),
            "n_scans_used": int(self.used_rows.sum()),
            "initial_heading_deg": round(float(np.degrees(self.heading_rad)), 3),
            "initial_xy_m": np.round(self.start_xy, 4).tolist(),
            "config": asdict(self.config),
        }
        if self.ate_m is not None:
            out["ate_m"] = round(self.ate_m, 4)
            out["odometry_ate_m"] = round(float(self.odometry_ate_m or 0.0), 4)
            out["ate_se2_m"] = round(float(self.ate_se2_m or 0.0), 4)
            out["odometry_ate_se2_m"] = round(float(self.odometry_ate_se2_m or 0.0), 4)
            out["alignment"] = "Sim(2) Umeyama, estimate onto ground truth, all rows"
        out.update(self.extra)
        return out


def initial_pose(trial: Trial, cfg: ReplayConfig) -> tuple[float, NDArray[np.float64], NDArray[np.bool_]]:
    """Heading and start of the odometry in the AP frame: given, or from WiFi fixes (SE(2) Umeyama)."""
    rssi = _fed(trial, cfg)
    rows = ~np.all(np.isnan(rssi), axis=1)
    if cfg.start_xy is not None and cfg.heading_deg is not None:
        return math.radians(cfg.heading_deg), np.asarray(cfg.start_xy, dtype=np.float64), rows
    if rows.sum() < 2:
        raise ValueError(f"only {int(rows.sum())} fresh scans: cannot place the odometry in the AP frame")
    fixes = wifi_fixes(rssi[rows], trial.ap_pos[:, :2], power=cfg.fix_power)
    odo = trial.odom[rows, :2]
    if float(np.ptp(odo, axis=0).max()) < 1e-6:
        raise ValueError("odometry does not move between the distinct scans: heading is unobservable")
    if cfg.heading_deg is not None:               # heading known: fit the offset only
        heading = math.radians(cfg.heading_deg)
        c, s = math.cos(heading), math.sin(heading)
        rot = np.array([[c, -s], [s, c]])
        t = np.mean(fixes - odo @ rot.T, axis=0)
    else:
        _, rot, t = umeyama(odo, fixes, with_scale=False)
        heading = float(np.arctan2(rot[1, 0], rot[0, 0]))
    start = rot @ trial.odom[0, :2] + t
    if cfg.start_xy is not None:
        start = np.asarray(cfg.start_xy, dtype=np.float64)
    return heading, start, rows


def _fed(trial: Trial, cfg: ReplayConfig) -> NDArray[np.float64]:
    """The readings the filter sees: fresh ones only (``fresh_only``), else whole new rows."""
    if cfg.fresh_only:
        return np.where(fresh_readings(trial.rssi), trial.rssi, np.nan)
    return np.where(new_scan_rows(trial.rssi)[:, None], trial.rssi, np.nan)


def replay(trial: Trial, cfg: ReplayConfig, *, classifier: Classifier | None = None,
           seed: int = 0) -> ReplayResult:
    """Run the filter over every row: predict by the rotated odometry step, update on new scans."""
    heading, start, use = initial_pose(trial, cfg)
    rssi = _fed(trial, cfg)
    c, s = np.cos(heading), np.sin(heading)
    rot = np.array([[c, -s], [s, c]])
    steps = np.diff(trial.odom[:, :2], axis=0) @ rot.T              # (T-1, 2) in the AP frame
    aps = trial.ap_pos
    pad = cfg.bounds_pad_m
    bounds = np.array([[aps[:, 0].min() - pad, aps[:, 1].min() - pad, cfg.height_m - 0.01],
                       [aps[:, 0].max() + pad, aps[:, 1].max() + pad, cfg.height_m + 0.01]])
    ranging = RangingModel(tx_power_dbm=cfg.tx_power_dbm, path_loss_exponent=cfg.path_loss_exponent,
                           frequency_mhz=cfg.frequency_mhz)
    kw: dict[str, Any] = dict(
        n_particles=cfg.n_particles, mode=cfg.mode, classifier=classifier,
        sensing_range=cfg.sensing_range_m, ranging=ranging, measurement_std=cfg.measurement_std_m,
        motion_std=[cfg.motion_std_m, cfg.motion_std_m, PINNED_Z_STD_M], bounds=bounds,
        initial_position=[start[0], start[1], cfg.height_m], initial_std=cfg.initial_std_m,
        nlos_model=cfg.nlos_model, seed=seed,
    )
    # z stays within height +- 1 cm: the filters clip particles to the bounds
    filt: ParticleFilter | FastSLAM = (FastSLAM(aps, ap_std=cfg.ap_std_m, **kw) if cfg.algo == "fastslam"
                            else ParticleFilter(aps, **kw))
    traj = np.empty((trial.rssi.shape[0], 2))
    for i in range(trial.rssi.shape[0]):
        if i > 0:
            filt.predict([steps[i - 1, 0], steps[i - 1, 1], 0.0])
        if use[i]:
            filt.update(rssi[i])
        traj[i] = filt.estimate()[0][:2]
    odo_ap = trial.odom[:, :2] @ rot.T + (start - rot @ trial.odom[0, :2])
    res = ReplayResult(traj, odo_ap, use, heading, start, cfg)
    if trial.ground_truth is not None:
        gt = trial.ground_truth[:, :2]
        res.ate_m, res.aligned = ate(traj, gt)
        res.odometry_ate_m, res.odometry_aligned = ate(trial.odom[:, :2], gt)
        res.ate_se2_m = ate(traj, gt, with_scale=False)[0]
        res.odometry_ate_se2_m = ate(trial.odom[:, :2], gt, with_scale=False)[0]
    if isinstance(filt, FastSLAM):
        ap_mean, _ = filt.ap_estimates()
        res.extra["ap_shift_m"] = round(float(np.mean(np.linalg.norm(ap_mean[:, :2] - aps[:, :2],
                                                                     axis=1))), 4)
    return res
