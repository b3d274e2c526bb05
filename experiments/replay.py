"""Replay a recorded trial (the NAME building robot run) through PF or FastSLAM.

    trial = load_trial("aps.csv", "trial1/wifi.csv", "trial1/odom.csv", "trial1/ground_truth.csv")
    result = replay(trial, ReplayConfig(algo="fastslam", mode="sc"), classifier=clf, seed=0)
    result.trajectory        # (T, 2) one pose per wifi row (metres): smoothed, or online (paper)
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
from deeplocnet.experiments.smoothing import trace_back, weighted_mean
from deeplocnet.runtime import Classifier, FastSLAM, FloorMap, ParticleFilter, RangingModel, _checks
from deeplocnet.runtime._base import HC_NLOS
from deeplocnet.runtime._checks import MODES
from deeplocnet.runtime.algorithms import ALGOS
from deeplocnet.runtime.db_likelihood import LIKELIHOODS
from deeplocnet.runtime.measurement import NLOS_MODELS
from deeplocnet.runtime.ranging import free_space_loss_db
from deeplocnet.sites.floorplans import floor_map_from_ros, read_ros_yaml
from deeplocnet.sites.registration import Registration
from deeplocnet.sites.robot_trial import Trial, fresh_readings, new_scan_rows

__all__ = ["PRESETS", "ReplayConfig", "ReplayResult", "initial_pose", "load_floor_map", "replay",
           "robot_height", "wifi_fixes"]

PRESETS = ("real", "paper")
# a replay has the whole recording: "smoothed" reports the final particles' histories (the
# best estimate of the path), "online" the filter's estimate at each row (what a device shows)
ESTIMATES = ("smoothed", "online")
# z is pinned: a motion std this small keeps the cloud on the robot's floor
PINNED_Z_STD_M = 1e-3
# an AP more than this above or below the robot is on another floor (storeys are ~3 m)
OTHER_FLOOR_M = 2.0
# replay --map works on cells of about this size: finer adds wall-check sub-steps, not accuracy
MAP_CELL_M = 0.1
# a heading prior this wide is uniform on the circle (wrapped Gaussian, R = exp(-50))
UNKNOWN_HEADING_STD = 10.0
# the motion model's defaults without / with a floor map (ReplayConfig fields left None). With
# walls correcting the heading, the state may wander more: on trial 1 the filter's evidence
# (not the ground truth) was highest for these among heading 1-3 deg/sqrt(m), motion 0.15-0.5 m
# per step, drift prior 0-1 deg/m (docs/RESULTS.md); without walls a looser state follows noisy
# WiFi and the narrow one is kept
MAP_DEPENDENT = {"motion_std_m": (0.3, 0.5), "heading_std_deg": (1.0, 3.0),
                 "initial_drift_std_deg": (1.0, 0.3)}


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
    """Every parameter of a replay run (metres, dBm, degrees). ``from_preset`` fills a set.

    ``real`` (the default) is for recorded data: a heading state (odometry drifts),
    the RSSI likelihood in dB with a per-scan device offset marginalised (real APs
    are not free-space emitters at 0 dBm), the robot's floor from the readings.
    ``paper`` is the paper's filter as this project first replayed it (FSPL from
    0 dBm, range likelihood, no pose state); every figure it gave stays reachable.
    hc weighs a reading it calls NLOS by the NLOS branch (``hc_nlos="branch"``, as
    ``--preset realistic`` in simulation; the paper preset drops it), and on a map that
    branch is fitted from the run's own evidence (``nlos_db``, set by
    ``experiments.register.fit_nlos``): with the runtime's unfitted 6 / 8 dB branch hc
    did better dropping its NLOS calls (docs/RESULTS.md, "Real trial 1 on its floor map").
    """

    preset: str = "real"
    algo: str = "fastslam"            # "pf" or "fastslam"
    mode: str = "sc"                  # nc, hc, sc, mix
    n_particles: int = 3000
    motion_std_m: float | None = None   # per axis per odometry step; None: 0.3 m, 0.5 m with a map
    measurement_std_m: float = 10.0   # range likelihood std (likelihood="range")
    ap_std_m: float = 0.8             # FastSLAM AP prior std (the authors' <= 0.8 m)
    sensing_range_m: float = 15.0
    tx_power_dbm: float = 0.0         # the paper's ranging: FSPL from 0 dBm
    path_loss_exponent: float = 2.0
    frequency_mhz: float = 2437.0
    height_m: float | None = None     # robot's z in the AP frame; None: the floor heard best
    initial_std_m: float = 3.0        # spread around the WiFi-derived start (no map)
    fresh_only: bool = True           # feed only readings that changed since the AP's last one
    bounds_pad_m: float = 5.0         # no map: particles stay within the APs' box padded by this
    fix_power: float = 1.0            # centroid weight exponent for the initial fixes
    start_xy: tuple[float, float] | None = None    # known start in the AP frame (else from WiFi)
    heading_deg: float | None = None  # known odometry-to-AP-frame rotation (else from WiFi)
    nlos_model: str = "fixed"         # mix's q: fixed constants or the classifier's "learned" one
    # the real-data model (preset "real")
    likelihood: str = "db"            # "db" (RSSI in dB) or "range" (the paper's)
    pose: bool = True                 # per-particle heading offset, drift rate and scale
    heading_std_deg: float | None = None    # heading random walk, deg per sqrt(m); None: 1, 3 with a map
    initial_heading_std_deg: float = 15.0   # no map: prior spread around the WiFi-fit heading
    initial_drift_std_deg: float | None = None  # heading drift prior, deg per m; None: 1, 0.3 with a map
    db_std_db: float = 7.0            # LOS residual std of the dB model
    db_dof: float | None = 4.0        # Student-t: a few wild readings do not decide
    offset_std_db: float = 20.0       # per-scan offset prior: unknown transmit power and device
    floor_loss_db: float = 15.0       # APs on another floor (ITU-R P.1238, office, one floor)
    wall_penalty: float = 10.0        # with a map: log-weight lost by a step through a wall
    map_particles: int = 10000        # with a map and no start: the global start needs more
    estimate: str = "smoothed"        # the trajectory reported: "smoothed" (offline) or "online"
    hc_nlos: str = "branch"           # hc (dB likelihood): an NLOS call on the NLOS "branch" or "drop"ped
    # the NLOS branch (dB likelihood): (extra loss, std) in dB; None: the runtime's 6 / 8. replay --map
    # and real_trial fit it on the map from the run's own data (experiments.register.fit_nlos)
    nlos_db: tuple[float, float] | None = None
    # runs from independent seeds; the smoothed trajectory is the highest-evidence run's (offline:
    # a global start can lock onto the wrong place in some runs), the online one always the first's
    restarts: int = 4

    def __post_init__(self) -> None:
        _checks.choice("preset", self.preset, PRESETS)
        _checks.choice("algo", self.algo, ALGOS)
        _checks.choice("mode", self.mode, MODES)
        _checks.choice("nlos_model", self.nlos_model, NLOS_MODELS)
        _checks.choice("likelihood", self.likelihood, LIKELIHOODS)
        _checks.choice("estimate", self.estimate, ESTIMATES)
        _checks.choice("hc_nlos", self.hc_nlos, HC_NLOS)
        if self.hc_nlos != "drop" and self.likelihood != "db":
            raise ValueError(f"hc_nlos == {self.hc_nlos!r} needs likelihood='db' (it is {self.likelihood!r})")
        for name in ("n_particles", "map_particles", "restarts"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v <= 0:
                raise ValueError(f"{name} == {v!r}, must be an integer > 0")
        for name in ("motion_std_m", "measurement_std_m", "ap_std_m", "sensing_range_m",
                     "path_loss_exponent", "frequency_mhz", "initial_std_m", "fix_power",
                     "bounds_pad_m", "heading_std_deg", "initial_heading_std_deg",
                     "initial_drift_std_deg", "db_std_db", "offset_std_db", "wall_penalty"):
            v = getattr(self, name)
            if v is None and name in MAP_DEPENDENT:
                continue
            if not (math.isfinite(v) and v > 0) and not (name == "wall_penalty" and v == math.inf):
                raise ValueError(f"{name} == {v!r}, must be finite and > 0")
        if not (math.isfinite(self.floor_loss_db) and self.floor_loss_db >= 0):
            raise ValueError(f"floor_loss_db == {self.floor_loss_db!r}, must be finite and >= 0")
        if self.db_dof is not None and not (math.isfinite(self.db_dof) and self.db_dof > 0):
            raise ValueError(f"db_dof == {self.db_dof!r}, must be > 0 or None (Gaussian)")
        if self.height_m is not None and not math.isfinite(self.height_m):
            raise ValueError(f"height_m == {self.height_m!r}, must be finite or None")
        if self.start_xy is not None and (len(self.start_xy) != 2 or not np.all(np.isfinite(self.start_xy))):
            raise ValueError(f"start_xy == {self.start_xy!r}, must be two finite numbers (m)")
        if self.heading_deg is not None and not np.isfinite(self.heading_deg):
            raise ValueError(f"heading_deg == {self.heading_deg!r}, must be finite")
        if self.nlos_db is not None:
            if self.likelihood != "db":
                raise ValueError(f"nlos_db == {self.nlos_db!r} needs likelihood='db' "
                                 f"(it is {self.likelihood!r})")
            if (len(self.nlos_db) != 2 or not all(math.isfinite(v) for v in self.nlos_db)
                    or self.nlos_db[0] < 0 or self.nlos_db[1] <= 0):
                raise ValueError(f"nlos_db == {self.nlos_db!r}, must be (loss >= 0, std > 0) in dB")

    @staticmethod
    def preset_values(name: str) -> dict[str, Any]:
        """The fields a preset sets (the rest keep their defaults)."""
        _checks.choice("preset", name, PRESETS)
        if name == "paper":
            return {"preset": "paper", "likelihood": "range", "pose": False, "motion_std_m": 1.0,
                    "height_m": 0.0, "floor_loss_db": 0.0, "estimate": "online", "hc_nlos": "drop",
                    "restarts": 1}
        return {"preset": "real"}

    def motion(self, on_map: bool) -> tuple[float, float, float]:
        """``(motion_std_m, heading_std_deg, initial_drift_std_deg)`` for a run with or without a map."""
        vals = [getattr(self, k) for k in MAP_DEPENDENT]
        out = [v if v is not None else MAP_DEPENDENT[k][int(on_map)] for k, v in zip(MAP_DEPENDENT, vals,
                                                                                    strict=True)]
        return out[0], out[1], out[2]

    @classmethod
    def from_preset(cls, name: str = "real", **overrides: Any) -> ReplayConfig:
        """A config from a preset with explicit ``overrides`` (field names) on top."""
        return cls(**{**cls.preset_values(name), **overrides})


@dataclass
class ReplayResult:
    trajectory: NDArray[np.float64]          # (T, 2) the reported one: config.estimate's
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
    smoothed: NDArray[np.float64] | None = None         # (T, 2) offline: the final particles' histories
    headings: NDArray[np.float64] | None = None         # (T,) filtered heading, rad (the filter's frame)
    online: NDArray[np.float64] | None = None           # (T, 2) the filter's estimate at each row
    log_evidence: float = 0.0
    frame: str = "ap"                        # "ap" (the AP plan's) or "map" (the floor map's)
    extra: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "frame": self.frame,
            "trajectory": np.round(self.trajectory, 4).tolist(),
            "n_rows": int(self.trajectory.shape[0]),
            "n_scans_used": int(self.used_rows.sum()),
            "initial_heading_deg": round(float(np.degrees(self.heading_rad)), 3),
            "initial_xy_m": np.round(self.start_xy, 4).tolist(),
            "log_evidence": round(self.log_evidence, 4) if math.isfinite(self.log_evidence) else None,
            "config": asdict(self.config),
        }
        out["estimate"] = self.config.estimate
        for key in ("online", "smoothed"):
            arr = getattr(self, key)
            if arr is not None:
                out[key] = np.round(arr, 4).tolist()
        if self.ate_m is not None:
            out["ate_m"] = round(self.ate_m, 4)
            out["odometry_ate_m"] = round(float(self.odometry_ate_m or 0.0), 4)
            out["ate_se2_m"] = round(float(self.ate_se2_m or 0.0), 4)
            out["odometry_ate_se2_m"] = round(float(self.odometry_ate_se2_m or 0.0), 4)
            out["alignment"] = "Umeyama, estimate onto ground truth, all rows (Sim(2); se2: SE(2))"
        out.update(self.extra)
        return out


def load_floor_map(yaml_path: str, coarsen: int | None = None) -> FloorMap:
    """A ROS map_server map for ``replay --map``; ``coarsen=None`` merges pixels up to cells of
    about ``MAP_CELL_M`` (a 0.05 m laser map: 2x2; a 0.1 m or coarser map: as it is)."""
    if coarsen is None:
        try:
            res = float(read_ros_yaml(yaml_path)["resolution"])
        except (KeyError, TypeError, ValueError):   # floor_map_from_ros names the bad field
            res = MAP_CELL_M
        coarsen = max(1, round(MAP_CELL_M / res)) if math.isfinite(res) and res > 0 else 1
    return floor_map_from_ros(yaml_path, coarsen=coarsen)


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


def robot_height(trial: Trial, cfg: ReplayConfig) -> float:
    """``height_m``, or the z of the AP floor whose APs give the strongest fresh reading most often."""
    if cfg.height_m is not None:
        return cfg.height_m
    rssi = _fed(trial, cfg)
    rows = np.flatnonzero(~np.all(np.isnan(rssi), axis=1))
    if rows.size == 0:
        return float(np.median(trial.ap_pos[:, 2]))
    best = np.nanargmax(rssi[rows], axis=1)
    levels, votes = np.unique(np.round(trial.ap_pos[best, 2], 1), return_counts=True)
    return float(levels[np.argmax(votes)])


def _db_levels(trial: Trial, cfg: ReplayConfig, height: float) -> NDArray[np.float64]:
    """Per-AP level at 1 m (dBm): free space from ``tx_power_dbm``, less a floor's loss for APs
    on another floor (more than 2 m above or below the robot)."""
    ref = cfg.tx_power_dbm - float(free_space_loss_db(1.0, cfg.frequency_mhz))
    other = np.abs(trial.ap_pos[:, 2] - height) > OTHER_FLOOR_M
    return np.where(other, ref - cfg.floor_loss_db, ref)


def replay(trial: Trial, cfg: ReplayConfig, *, classifier: Classifier | None = None, seed: int | Any = 0,
           floor_map: FloorMap | None = None, registration: Registration | None = None,
           n_particles: int | None = None) -> ReplayResult:
    """Run the filter over every row: predict by the odometry step, update on fresh scans.

    Without ``floor_map`` the filter runs in the AP frame, the odometry placed by the
    WiFi-only fit (:func:`initial_pose`). With it, in the map's frame: the AP plan moved
    by ``registration`` (``experiments.register`` finds one from the run's own data),
    particles stratified over the free cells with any heading (the pose state's offset
    is then the odometry-to-map rotation), steps through walls penalised; the NLOS
    branch is ``cfg.nlos_db``, which ``experiments.register.register_and_fit`` fits on
    the map (left None, the runtime's unfitted 6 / 8 dB). With ``cfg.restarts`` > 1 the
    recording is replayed that many times from independent seeds (:func:`restart_seeds`): the
    online trajectory and headings are the first run's (what one device would have shown), the
    smoothed one, the evidence and FastSLAM's maps the run's with the highest evidence.
    """
    height = robot_height(trial, cfg)
    rssi = _fed(trial, cfg)
    use = ~np.all(np.isnan(rssi), axis=1)
    on_map = floor_map is not None
    if on_map:
        if registration is None:
            raise ValueError("a floor map needs a registration of the AP plan (experiments.register)")
        heading, start = 0.0, np.full(2, np.nan)
        rot = np.eye(2)
        aps = np.column_stack([registration.apply(trial.ap_pos[:, :2]), trial.ap_pos[:, 2]])
    else:
        heading, start, _ = initial_pose(trial, cfg)
        c, s = math.cos(heading), math.sin(heading)
        rot = np.array([[c, -s], [s, c]])
        aps = trial.ap_pos
    steps = np.diff(trial.odom[:, :2], axis=0) @ rot.T
    seeds = restart_seeds(seed, cfg.restarts)
    filt = _make_filter(cfg, aps, height, start, classifier, seeds[0], floor_map, n_particles, trial)
    traj, smoothed, headings = _run(filt, steps, rssi, use)
    evidences, best = [float(filt.log_evidence)], 0
    for j, run_seed in enumerate(seeds[1:], start=1):
        run = _make_filter(cfg, aps, height, start, classifier, run_seed, floor_map, n_particles, trial)
        _, run_smoothed, _ = _run(run, steps, rssi, use)
        evidences.append(float(run.log_evidence))
        if evidences[j] > evidences[best]:                       # the first on a tie
            best, filt, smoothed = j, run, run_smoothed
    odo_placed = trial.odom[:, :2] @ rot.T + ((start - rot @ trial.odom[0, :2]) if not on_map else 0.0)
    primary = smoothed if cfg.estimate == "smoothed" else traj
    res = ReplayResult(primary, odo_placed, use, heading, start, cfg, smoothed=smoothed, headings=headings,
                       online=traj,
                       log_evidence=float(filt.log_evidence), frame="map" if on_map else "ap")
    res.extra["height_m"] = height
    if cfg.restarts > 1:
        res.extra["restarts"] = {"log_evidence": [round(e, 4) for e in evidences], "smoothed_from": best}
    if registration is not None:
        res.extra["registration"] = registration.to_json()
    _score(res, trial)
    if cfg.algo == "fastslam":
        ap_mean, _ = filt.ap_estimates()   # type: ignore[union-attr]
        res.extra["ap_shift_m"] = round(float(np.mean(np.linalg.norm(ap_mean[:, :2] - aps[:, :2],
                                                                     axis=1))), 4)
    return res


def restart_seeds(seed: int | Any, restarts: int) -> list[Any]:
    """``seed`` itself, then ``restarts - 1`` independent generators derived from it (an int seed
    ``s`` gives ``default_rng([s, j])``, a Generator its ``spawn``, None fresh entropy)."""
    _checks.seed(seed)                  # the filters' own message for a bad seed, before numpy's
    if restarts == 1:
        return [seed]
    if isinstance(seed, np.random.Generator):
        return [seed, *seed.spawn(restarts - 1)]
    if seed is None:
        return [None] * restarts
    return [seed, *(np.random.default_rng([int(seed), j]) for j in range(1, restarts))]


def _make_filter(cfg: ReplayConfig, aps: NDArray[np.float64], height: float, start: NDArray[np.float64],
                 classifier: Classifier | None, seed: int | Any, floor_map: FloorMap | None,
                 n_particles: int | None, trial: Trial) -> ParticleFilter | FastSLAM:
    on_map = floor_map is not None
    if on_map:
        assert floor_map is not None
        lo, hi = floor_map.bounds
    else:
        pad = cfg.bounds_pad_m
        lo, hi = aps[:, :2].min(axis=0) - pad, aps[:, :2].max(axis=0) + pad
    # z stays within height +- 1 cm: the filters clip particles to the bounds
    bounds = np.array([[lo[0], lo[1], height - 0.01], [hi[0], hi[1], height + 0.01]])
    ranging = RangingModel(tx_power_dbm=cfg.tx_power_dbm, path_loss_exponent=cfg.path_loss_exponent,
                           frequency_mhz=cfg.frequency_mhz)
    n = n_particles or (cfg.map_particles if on_map else cfg.n_particles)
    motion_std, heading_std_deg, drift_std_deg = cfg.motion(on_map)
    kw: dict[str, Any] = dict(
        n_particles=n, mode=cfg.mode, classifier=classifier,
        sensing_range=cfg.sensing_range_m, ranging=ranging, measurement_std=cfg.measurement_std_m,
        motion_std=[motion_std, motion_std, PINNED_Z_STD_M], bounds=bounds,
        initial_position=None if on_map else [start[0], start[1], height],
        initial_std=0.0 if on_map else cfg.initial_std_m, nlos_model=cfg.nlos_model, seed=seed,
    )
    if cfg.likelihood == "db":
        kw.update(likelihood="db", ref_dbm=_db_levels(trial, cfg, height),
                  path_loss_exponent=cfg.path_loss_exponent, db_std=cfg.db_std_db, db_dof=cfg.db_dof,
                  device_offset="marginal", offset_std_db=cfg.offset_std_db)
        if cfg.hc_nlos != "drop":             # the runtime's default otherwise (bit-identical)
            kw.update(hc_nlos=cfg.hc_nlos)
        if cfg.nlos_db is not None:
            kw.update(nlos_loss_db=cfg.nlos_db[0], nlos_db_std=cfg.nlos_db[1])
    if cfg.pose:
        prior = UNKNOWN_HEADING_STD if on_map else math.radians(cfg.initial_heading_std_deg)
        kw.update(pose=True, heading_std=math.radians(heading_std_deg), initial_heading_std=prior,
                  initial_drift_std=math.radians(drift_std_deg))
    if on_map:
        # no tempering: with a handful of scans per run a tempered scan's information is lost for
        # good, and on trial 1 the evidence was higher without it (docs/RESULTS.md)
        kw.update(floor_map=floor_map, wall_penalty=cfg.wall_penalty, temper_scans=0)
    if cfg.algo == "fastslam":
        return FastSLAM(aps, ap_std=cfg.ap_std_m, **kw)
    return ParticleFilter(aps, **kw)


def _run(filt: ParticleFilter | FastSLAM, steps: NDArray[np.float64], rssi: NDArray[np.float64],
         use: NDArray[np.bool_]) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Filtered position and heading per row, and the smoothed positions: the final
    particles' histories, traced back through ``ancestry``, weighted by the final weights."""
    rows, n = rssi.shape[0], filt.n_particles
    traj = np.empty((rows, 2))
    heading = np.empty(rows)
    hist = np.empty((rows, n, 2))
    parent = np.empty((rows, n), dtype=np.intp)
    for i in range(rows):
        filt.mark_ancestry()
        if i > 0:
            filt.predict([steps[i - 1, 0], steps[i - 1, 1], 0.0])
        if use[i]:
            filt.update(rssi[i])
        traj[i] = filt.estimate()[0][:2]
        heading[i] = filt.estimate_heading()[0]
        hist[i] = filt.particles[:, :2]
        parent[i] = filt.ancestry
    smoothed = trace_back(hist, parent, filt.w, weighted_mean)
    return traj, smoothed, heading


def _score(res: ReplayResult, trial: Trial) -> None:
    if trial.ground_truth is None:
        return
    gt = trial.ground_truth[:, :2]
    res.ate_m, res.aligned = ate(res.trajectory, gt)
    res.odometry_ate_m, res.odometry_aligned = ate(trial.odom[:, :2], gt)
    res.ate_se2_m = ate(res.trajectory, gt, with_scale=False)[0]
    res.odometry_ate_se2_m = ate(trial.odom[:, :2], gt, with_scale=False)[0]
    for key in ("online", "smoothed"):
        arr = getattr(res, key)
        if arr is not None:
            res.extra[f"{key}_ate_m"] = round(ate(arr, gt)[0], 4)
            res.extra[f"{key}_ate_se2_m"] = round(ate(arr, gt, with_scale=False)[0], 4)
