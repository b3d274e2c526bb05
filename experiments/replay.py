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

import csv
import math
import os
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deeplocnet.runtime import Classifier, FastSLAM, ParticleFilter, RangingModel

__all__ = ["ReplayConfig", "ReplayResult", "Trial", "ate", "fresh_readings", "initial_pose",
           "load_trial", "new_scan_rows", "replay", "umeyama", "wifi_fixes"]

# z is pinned: a motion std this small keeps the cloud on the robot's floor
PINNED_Z_STD_M = 1e-3


@dataclass
class Trial:
    """One recorded run: AP table, RSSI (NaN = not heard), odometry, ground truth."""

    ap_names: list[str]
    bssids: list[str]
    ap_pos: NDArray[np.float64]              # (M, 3) metres, AP frame
    rssi: NDArray[np.float64]                # (T, M) dBm, NaN = not heard
    odom: NDArray[np.float64]                # (T, 3) odometry frame
    ground_truth: NDArray[np.float64] | None  # (T, 3) map frame, or None


def _read_rows(path: str | os.PathLike[str], width: int | None, what: str) -> NDArray[np.float64]:
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise OSError(f"{what} file {path!r} does not exist")
    rows: list[list[float]] = []
    with open(path, newline="") as fh:
        for n, raw in enumerate(csv.reader(fh), start=1):
            cells = [c.strip() for c in raw if c.strip() != ""]
            if not cells:
                continue
            try:
                rows.append([float(c) for c in cells])
            except ValueError:
                raise ValueError(f"{path}:{n}: non-numeric cell in {what} row {raw!r}") from None
            if width is not None and len(cells) != width:
                raise ValueError(f"{path}:{n}: {what} row has {len(cells)} columns, expected {width}")
    if not rows:
        raise ValueError(f"{path}: no rows in the {what} file")
    return np.asarray(rows, dtype=np.float64)


def _read_aps(path: str | os.PathLike[str]) -> tuple[list[str], list[str], NDArray[np.float64]]:
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise OSError(f"aps file {path!r} does not exist")
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        need = {"column", "bssid", "x_m", "y_m", "z_m"}
        if reader.fieldnames is None or not need <= set(reader.fieldnames):
            raise ValueError(f"{path}: header {reader.fieldnames!r} must include {sorted(need)}")
        table = list(reader)
    if not table:
        raise ValueError(f"{path}: no access points listed")
    try:
        cols = [int(r["column"]) for r in table]
        pos = np.array([[float(r["x_m"]), float(r["y_m"]), float(r["z_m"])] for r in table])
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{path}: bad column or position value ({exc})") from None
    if sorted(cols) != list(range(len(cols))):
        raise ValueError(f"{path}: 'column' values must be 0..{len(cols) - 1} once each, got {cols}")
    order = np.argsort(cols)
    names = [table[i].get("name", "") or "" for i in order]
    bssids = [table[i]["bssid"] for i in order]
    return names, bssids, pos[order]


def load_trial(
    aps_csv: str | os.PathLike[str], wifi_csv: str | os.PathLike[str],
    odom_csv: str | os.PathLike[str], ground_truth_csv: str | os.PathLike[str] | None = None,
) -> Trial:
    """Read the four files, check their shapes agree, map 0 dBm to NaN (not heard)."""
    names, bssids, pos = _read_aps(aps_csv)
    wifi = _read_rows(wifi_csv, len(names), "wifi")
    odom = _read_rows(odom_csv, None, "odometry")
    if odom.shape[1] not in (2, 3):
        raise ValueError(f"{odom_csv}: odometry rows must have 2 or 3 columns, got {odom.shape[1]}")
    if odom.shape[0] != wifi.shape[0]:
        raise ValueError(f"{odom_csv}: {odom.shape[0]} odometry rows but {wifi.shape[0]} wifi rows")
    odom3 = np.zeros((odom.shape[0], 3))
    odom3[:, : odom.shape[1]] = odom
    gt = None
    if ground_truth_csv is not None:
        g = _read_rows(ground_truth_csv, None, "ground truth")
        if g.shape[0] != wifi.shape[0] or g.shape[1] not in (2, 3):
            raise ValueError(f"{ground_truth_csv}: shape {g.shape}, expected ({wifi.shape[0]}, 2 or 3)")
        gt = np.zeros((g.shape[0], 3))
        gt[:, : g.shape[1]] = g
    if np.any(wifi > 0):
        raise ValueError(f"{wifi_csv}: positive RSSI values; dBm readings must be < 0 (0 = not heard)")
    rssi = np.where(wifi == 0.0, np.nan, wifi)
    return Trial(names, bssids, pos, rssi, odom3, gt)


# -- alignment ------------------------------------------------------------------
def umeyama(src: ArrayLike, dst: ArrayLike, *, with_scale: bool = True,
            weights: ArrayLike | None = None) -> tuple[float, NDArray[np.float64], NDArray[np.float64]]:
    """Least-squares similarity ``dst ~ s R src + t`` (Umeyama 1991), any dim.

    Returns ``(s, R, t)``; ``R`` is a proper rotation (det +1). ``weights``
    (one per point, >= 0) weight the squared residuals.
    """
    a = np.asarray(src, dtype=np.float64)
    b = np.asarray(dst, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 2 or a.shape[0] < 2:
        raise ValueError(f"src {a.shape} and dst {b.shape} must be the same (n >= 2, dim) shape")
    w = np.ones(a.shape[0]) if weights is None else np.asarray(weights, dtype=np.float64)
    if w.shape != (a.shape[0],) or np.any(w < 0) or w.sum() <= 0:
        raise ValueError("weights must be one non-negative value per point, not all zero")
    w = w / w.sum()
    mu_a, mu_b = w @ a, w @ b
    ac, bc = a - mu_a, b - mu_b
    cov = (bc * w[:, None]).T @ ac                       # (dim, dim) cross-covariance
    u, sing, vt = np.linalg.svd(cov)
    fix = np.eye(a.shape[1])
    if np.linalg.det(u) * np.linalg.det(vt) < 0:          # reflection -> rotation
        fix[-1, -1] = -1.0
    rot = u @ fix @ vt
    var_a = float(w @ np.einsum("nd,nd->n", ac, ac))
    s = float(np.trace(np.diag(sing) @ fix) / var_a) if with_scale and var_a > 0 else 1.0
    t = mu_b - s * rot @ mu_a
    return s, rot, t


def ate(
    estimate: ArrayLike, truth: ArrayLike, *, with_scale: bool = True,
) -> tuple[float, NDArray[np.float64]]:
    """Absolute trajectory error: RMSE after aligning ``estimate`` onto ``truth``.

    Returns ``(rmse_m, aligned_estimate)``; Sim(2) with ``with_scale`` (the
    default, as for trajectories from different frames), else SE(2).
    """
    e = np.asarray(estimate, dtype=np.float64)
    g = np.asarray(truth, dtype=np.float64)
    s, rot, t = umeyama(e, g, with_scale=with_scale)
    aligned = s * e @ rot.T + t
    return float(np.sqrt(np.mean(np.sum((aligned - g) ** 2, axis=1)))), aligned


# -- WiFi-only initialisation ---------------------------------------------------
def new_scan_rows(rssi: NDArray[np.float64]) -> NDArray[np.bool_]:
    """True where a row differs from the row before (NaN == NaN); row 0 is new if anything is heard."""
    heard = ~np.isnan(rssi)
    filled = np.where(heard, rssi, 0.0)
    new = np.ones(rssi.shape[0], dtype=bool)
    new[1:] = np.any((filled[1:] != filled[:-1]) | (heard[1:] != heard[:-1]), axis=1)
    return new & heard.any(axis=1)


def fresh_readings(rssi: NDArray[np.float64]) -> NDArray[np.bool_]:
    """True where an AP is heard with a value different from its previous reading.

    A phone's scan list carries cached entries: an AP whose dBm is exactly
    what it was at its last reading is taken as the old measurement, not a
    new one (half-dB readings rarely repeat by chance).
    """
    fresh = np.zeros(rssi.shape, dtype=bool)
    last = np.full(rssi.shape[1], np.nan)
    for i, row in enumerate(rssi):
        heard = ~np.isnan(row)
        fresh[i] = heard & ~(row == last)
        last = np.where(heard, row, last)
    return fresh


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
