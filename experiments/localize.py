"""Simulated localisation trials: a random walk, its RSSI, and a PF / FastSLAM run.

    cfg = LocalizeConfig.from_preset("paper", algo="pf", mode="sc", dim=2)
    world = make_world("TA-Office.lay", "TA-Office.ini", cfg)     # layout + radio, reused
    result = run_trial(world, cfg, trial=0, seed=1, classifier=clf)
    result.rmse_m, result.errors_m, result.crlb_m

One trial (everything drawn from generators seeded by ``(seed, trial)``):

1. ground truth: ``random_walk`` (step ``step_m``) between random start and goal;
2. RSSI at every waypoint from the simulator (walls, floors, spatially
   correlated shadowing, fading, 1 dB quantisation); an AP farther than the
   sensing range is not heard (NaN), as in the paper;
3. odometry: the true step, the filter diffusing its particles by N(0, s^2)
   per axis, s = rand() x 0.8 m (``paper``: what the authors' code does;
   ``odometry_noise`` also adds one such draw to the step fed), or a drifting
   odometry - white noise, heading random walk and bias, scale error (``realistic``);
4. the filter: ``predict(odometry step)``, ``update(scan)`` at the waypoints
   that get a scan (all, or every ``scan_every``), estimate = weighted mean;
5. bounds on the true path: the static RSS CRLB per waypoint (``crlb_m``) and
   the posterior CRLB with the odometry's white noise (``pcrlb_m``; 0 when the
   true step is fed: exact odometry from a known start), both with the
   simulator's LOS spread (shadowing and fading), see ``crlb``.

The world of a trial (walk, RSSI, odometry, per-AP std, AP prior) depends on
``(seed, trial, dim, preset)`` only, not on the algorithm or mode, so every
cell of the grid sees the same trials (paired comparisons); the filter gets
its own generator.

How ``measurement_std`` is used: it is the std of the filter's range
likelihood (Algorithm 1's ``sz``), drawn per AP per trial. No extra noise is
added to the ranges: the simulator's RSSI already carries shadowing, fading
and wall loss, which is the error the paper models with that noise. See
docs/RESULTS.md for why ``paper`` draws it in [2.5, 25] m.
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from deeplocnet.experiments.crlb import posterior_crlb, rss_crlb
from deeplocnet.runtime import Classifier, FastSLAM, ParticleFilter, RangingModel
from deeplocnet.runtime._checks import MODES  # the lists are the runtime's, declared once
from deeplocnet.runtime.algorithms import ALGOS
from deeplocnet.runtime.measurement import NLOS_MODELS
from deeplocnet.sim.layout import Layout, load_layout
from deeplocnet.sim.propagation import PropagationParams, Propagator, fading_gain_db
from deeplocnet.sim.trajectory import WalkGrid, random_walk, rx_height_range

__all__ = ["LocalizeConfig", "TrialResult", "World", "make_world", "run_trial", "PRESETS"]

PRESETS = ("paper", "realistic")


@dataclass(frozen=True)
class LocalizeConfig:
    """Every parameter of a trial; ``preset`` fills the paper's or a realistic set."""

    preset: str = "paper"
    algo: str = "pf"
    mode: str = "sc"
    dim: int = 2
    n_particles: int = 3000
    step_m: float = 2.0                       # random-walk step
    min_walk_m: float = 20.0                  # shortest start-goal path accepted
    motion_std_max_m: float = 0.8             # per-axis std ~ U(0, 1) * this, per trial
    measurement_std_range_m: tuple[float, float] = (2.5, 25.0)   # per-AP likelihood std, uniform
    sensing_range_m: float = 15.0
    ap_noise_max_m: float = 10.0              # FastSLAM prior: per-axis std ~ U(0, 1) * this
    ap_noise_ball_m: float = 0.0              # realistic: prior error uniform in a ball of this radius
    known_start: bool = True
    odometry_noise: bool = False              # False: feed the true step (the authors' code)
    scan_every: int = 1                       # a scan at every k-th waypoint (and at the first)
    heading_drift_deg: float = 0.0            # odometry heading random walk, std per step
    heading_bias_deg: float = 0.0             # odometry heading bias per step, ~ U(-b, b) per trial
    scale_error: float = 0.0                  # odometry scale ~ 1 + N(0, this^2) per trial
    filter_motion_std_m: float | None = None  # None: the odometry's own std (paper)
    shadowing_sigma_db: float | None = None   # None: the simulator's default (LOS; NLOS its own)
    range_gate: bool = False                  # Algorithm 1's de <= R gate on particles
    nlos_draw: str = "per_pair"               # sc's dn: per pair (Algorithm 1) or "per_ap" (shared)
    nlos_model: str = "fixed"                 # mix's q: the fixed constants or the classifier's "learned"

    def __post_init__(self) -> None:
        if self.preset not in PRESETS:
            raise ValueError(f"preset == {self.preset!r}, must be one of {PRESETS}")
        if self.algo not in ALGOS:
            raise ValueError(f"algo == {self.algo!r}, must be one of {ALGOS}")
        if self.mode not in MODES:
            raise ValueError(f"mode == {self.mode!r}, must be one of {MODES}")
        if self.nlos_model not in NLOS_MODELS:
            raise ValueError(f"nlos_model == {self.nlos_model!r}, must be one of {NLOS_MODELS}")
        if self.dim not in (2, 3):
            raise ValueError(f"dim == {self.dim!r}, must be 2 or 3")
        if not (isinstance(self.n_particles, int) and self.n_particles > 0):
            raise ValueError(f"n_particles == {self.n_particles!r}, must be an integer > 0")
        if not (isinstance(self.scan_every, int) and self.scan_every >= 1):
            raise ValueError(f"scan_every == {self.scan_every!r}, must be an integer >= 1")
        for name in ("step_m", "motion_std_max_m", "sensing_range_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} == {v!r}, must be finite and > 0")
        for name in ("min_walk_m", "ap_noise_max_m", "ap_noise_ball_m", "heading_drift_deg",
                     "heading_bias_deg", "scale_error"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} == {v!r}, must be finite and >= 0")
        lo, hi = self.measurement_std_range_m
        if not (0 < lo <= hi and math.isfinite(hi)):
            raise ValueError(
                f"measurement_std_range_m == {self.measurement_std_range_m!r}, need 0 < lo <= hi")
        for name in ("filter_motion_std_m", "shadowing_sigma_db"):
            f = getattr(self, name)
            if f is not None and not (math.isfinite(f) and f > 0):
                raise ValueError(f"{name} == {f!r}, must be > 0 or None")

    @staticmethod
    def preset_values(name: str) -> dict[str, Any]:
        """The fields a preset sets (the rest keep their defaults)."""
        if name == "paper":
            return {"preset": "paper"}
        if name == "realistic":
            return {
                "preset": "realistic", "known_start": False, "scan_every": 5, "odometry_noise": True,
                "heading_drift_deg": 2.0, "heading_bias_deg": 1.0, "scale_error": 0.05,
                "motion_std_max_m": 0.3, "filter_motion_std_m": 0.5,
                "measurement_std_range_m": (5.0, 5.0), "ap_noise_max_m": 0.0,
                "ap_noise_ball_m": 0.8,
            }
        raise ValueError(f"preset == {name!r}, must be one of {PRESETS}")

    @classmethod
    def from_preset(cls, name: str = "paper", **overrides: Any) -> LocalizeConfig:
        """A config from a preset, with explicit ``overrides`` (field names) on top."""
        return cls(**{**cls.preset_values(name), **overrides})

    def with_(self, **changes: Any) -> LocalizeConfig:
        return replace(self, **changes)

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["measurement_std_range_m"] = list(self.measurement_std_range_m)
        return d


@dataclass
class World:
    """A layout with its radio model and walk grid, built once per (layout, dim)."""

    layout: Layout
    propagator: Propagator
    grid: WalkGrid
    dim: int
    ap_true: NDArray[np.float64]              # (M, dim)
    bounds: NDArray[np.float64]               # (2, dim) where particles may be
    ranging: RangingModel
    effective_sigma_db: float                 # shadowing + LOS fading spread, for the CRLB
    source: str


def effective_sigma_db(params: PropagationParams, n: int = 20000) -> float:
    """Spread of the simulator's RSSI about its mean for a LOS link: shadowing (+) fading.

    The fading term is sampled (fixed seed: this is a constant of the model,
    not part of any trial). LOS fading is the mildest, so the bound stays a
    lower bound for NLOS links too.
    """
    var = params.shadowing_sigma_db**2
    if params.fading:
        g = fading_gain_db(np.ones(n, dtype=bool), np.random.default_rng(12345),
                           k_db=params.rician_k_db, samples=params.scan_samples)
        var += float(np.var(g))
    return math.sqrt(var)


def make_world(layout_path: str | os.PathLike[str], ini_path: str | os.PathLike[str],
               cfg: LocalizeConfig) -> World:
    """Load the layout, build the propagator (the paper's FSPL, P_tx from the .ini) and walk grid."""
    lay = load_layout(os.fspath(layout_path), os.fspath(ini_path))
    if lay.n_aps < 1:
        raise ValueError(f"{ini_path}: no access points switched on")
    params = PropagationParams()
    if cfg.shadowing_sigma_db is not None:
        params = params.replace(shadowing_sigma_db=cfg.shadowing_sigma_db)
    prop = Propagator(lay, params)
    grid = WalkGrid(lay, z_range=rx_height_range(lay, dim=cfg.dim))
    d = cfg.dim
    (x0, y0), (x1, y1) = lay.bbox
    z0, z1 = float(lay.levels[0][0]), float(lay.levels[0][1])
    lo = [x0 - 1.0, y0 - 1.0, z0][:d]
    hi = [x1 + 1.0, y1 + 1.0, z1][:d]
    # the filter knows the APs' transmit power and channel (from the .ini), FSPL as the simulator
    ranging = RangingModel(tx_power_dbm=lay.ap_tx_dbm.astype(np.float64),
                           path_loss_exponent=params.path_loss_exponent,
                           frequency_mhz=lay.ap_freq_mhz.astype(np.float64))
    return World(lay, prop, grid, d, lay.ap_pos[:, :d].astype(np.float64),
                 np.array([lo, hi], dtype=np.float64), ranging, effective_sigma_db(params),
                 f"{os.path.basename(os.fspath(layout_path))} + {os.path.basename(os.fspath(ini_path))}")


@dataclass
class TrialWorld:
    """What one trial draws, shared by every algorithm and mode."""

    path: NDArray[np.float64]                 # (T, dim) ground truth
    rssi: NDArray[np.float64]                 # (T, M) dBm, NaN = not heard
    los: NDArray[np.bool_]                    # (T, M)
    odometry: NDArray[np.float64]             # (T - 1, dim) steps fed to the filter
    odo_std: NDArray[np.float64]              # (dim,) odometry noise std per axis
    meas_std: NDArray[np.float64]             # (M,)
    ap_prior: NDArray[np.float64]             # (M, dim) FastSLAM's prior map
    ap_prior_std: NDArray[np.float64]         # (M,)
    scan_rows: NDArray[np.bool_]              # (T,) waypoints with a scan


def draw_trial(world: World, cfg: LocalizeConfig, *, trial: int, seed: int) -> TrialWorld:
    """The walk, its RSSI, odometry and noise parameters for ``(seed, trial)``."""
    rng = np.random.default_rng([seed, trial, cfg.dim, 7 if cfg.preset == "paper" else 11])
    d, m = cfg.dim, world.ap_true.shape[0]
    path3 = random_walk(world.layout, rng, step=cfg.step_m, dim=d, grid=world.grid,
                        min_length=cfg.min_walk_m)
    field = world.propagator.shadowing_field(rng)
    rssi, los = world.propagator.scan(path3, rng, shadowing=field)
    dist = np.linalg.norm(path3[:, None, :] - world.layout.ap_pos[None, :, :], axis=2)
    rssi = np.where(dist <= cfg.sensing_range_m, rssi, np.nan)      # the device's sensing range
    path = path3[:, :d].copy()
    true_steps = np.diff(path, axis=0)
    odo_std = np.maximum(rng.random(d) * cfg.motion_std_max_m, 1e-3)
    noise = rng.standard_normal(true_steps.shape) * odo_std
    steps = true_steps.copy()
    if cfg.heading_drift_deg > 0 or cfg.heading_bias_deg > 0 or cfg.scale_error > 0:
        bias = math.radians(cfg.heading_bias_deg) * rng.uniform(-1.0, 1.0)
        walk = np.cumsum(bias + math.radians(cfg.heading_drift_deg) * rng.standard_normal(len(steps)))
        scale = 1.0 + cfg.scale_error * rng.standard_normal()
        c, s = np.cos(walk), np.sin(walk)
        x, y = steps[:, 0].copy(), steps[:, 1].copy()
        steps[:, 0] = scale * (c * x - s * y)
        steps[:, 1] = scale * (s * x + c * y)
        if d == 3:
            steps[:, 2] *= scale
    # the draws above are made either way, so the walk and RSSI do not depend on this flag
    odometry = steps + noise if cfg.odometry_noise else steps
    lo, hi = cfg.measurement_std_range_m
    meas_std = np.asarray(rng.uniform(lo, hi, m), dtype=np.float64)
    if cfg.ap_noise_ball_m > 0:                     # uniform in a ball of that radius
        u = rng.standard_normal((m, d))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        err = u * (cfg.ap_noise_ball_m * rng.random((m, 1)) ** (1.0 / d))
        prior_std = np.full(m, cfg.ap_noise_ball_m / math.sqrt(d + 2))   # rms per axis of that ball
    else:
        axis_std = rng.random(d) * cfg.ap_noise_max_m
        err = rng.standard_normal((m, d)) * axis_std
        prior_std = np.full(m, max(float(np.sqrt(np.mean(axis_std**2))), 0.05))
    scan_rows = (np.arange(path.shape[0]) % cfg.scan_every) == 0
    return TrialWorld(path, rssi, los, odometry, odo_std, meas_std, world.ap_true + err,
                      prior_std, scan_rows)


@dataclass
class TrialResult:
    rmse_m: float
    errors_m: NDArray[np.float64]             # (T,) per waypoint
    estimate: NDArray[np.float64]             # (T, dim)
    truth: NDArray[np.float64]                # (T, dim)
    crlb_m: float                             # mean of the finite per-waypoint bounds
    crlb_finite_share: float                  # waypoints where the bound is finite
    pcrlb_m: float                            # mean posterior CRLB (RSS + the odometry's noise)
    n_heard_mean: float
    ap_error_prior_m: float | None = None     # FastSLAM: mean AP position error
    ap_error_final_m: float | None = None
    ap_estimates: NDArray[np.float64] | None = None
    ap_prior: NDArray[np.float64] | None = None


def run_trial(world: World, cfg: LocalizeConfig, *, trial: int, seed: int,
              classifier: Classifier | None) -> TrialResult:
    """Draw trial ``trial`` and run the configured filter over it."""
    if cfg.dim != world.dim:
        raise ValueError(f"cfg.dim == {cfg.dim} but the world was built for dim {world.dim}")
    if cfg.mode != "nc" and classifier is None:
        raise ValueError(f"mode {cfg.mode!r} needs a classifier")
    tw = draw_trial(world, cfg, trial=trial, seed=seed)
    filter_rng = np.random.default_rng([seed, trial, cfg.dim, ALGOS.index(cfg.algo),
                                        MODES.index(cfg.mode), 99])
    motion_std = (tw.odo_std if cfg.filter_motion_std_m is None
                  else np.full(cfg.dim, cfg.filter_motion_std_m))
    kw: dict[str, Any] = dict(
        n_particles=cfg.n_particles, mode=cfg.mode,
        classifier=classifier if cfg.mode != "nc" else None,
        sensing_range=cfg.sensing_range_m, ranging=world.ranging, measurement_std=tw.meas_std,
        motion_std=motion_std, bounds=world.bounds,
        initial_position=tw.path[0] if cfg.known_start else None, initial_std=0.0,
        range_gate=cfg.range_gate, nlos_draw=cfg.nlos_draw, nlos_model=cfg.nlos_model, seed=filter_rng,
    )
    filt: ParticleFilter | FastSLAM
    if cfg.algo == "fastslam":
        filt = FastSLAM(tw.ap_prior, ap_std=tw.ap_prior_std, **kw)
    else:
        filt = ParticleFilter(world.ap_true, **kw)
    est = np.empty_like(tw.path)
    for t in range(tw.path.shape[0]):
        if t > 0:
            filt.predict(tw.odometry[t - 1])
        if tw.scan_rows[t]:
            filt.update(tw.rssi[t])
        est[t] = filt.estimate()[0]
    err = np.linalg.norm(est - tw.path, axis=1)
    heard = ~np.isnan(tw.rssi)
    bound = rss_crlb(tw.path, world.ap_true, sigma_db=world.effective_sigma_db,
                     path_loss_exponent=world.propagator.params.path_loss_exponent, heard=heard)
    finite = np.isfinite(bound)
    # a uniform start over the bounds has std (hi - lo) / sqrt(12) per axis
    start_std = 0.0 if cfg.known_start else float(np.sqrt(np.mean(np.ptp(world.bounds, axis=0) ** 2 / 12)))
    pbound = posterior_crlb(tw.path, world.ap_true, sigma_db=world.effective_sigma_db,
                            path_loss_exponent=world.propagator.params.path_loss_exponent, heard=heard,
                            # the odometry's own error: none when the true step is fed (bound 0)
                            motion_std=tw.odo_std if cfg.odometry_noise else 0.0,
                            initial_std=start_std, scan=tw.scan_rows)
    res = TrialResult(
        rmse_m=float(np.sqrt(np.mean(err**2))), errors_m=err, estimate=est, truth=tw.path,
        crlb_m=float(bound[finite].mean()) if finite.any() else float("inf"),
        crlb_finite_share=float(finite.mean()), pcrlb_m=float(pbound.mean()),
        n_heard_mean=float(heard.sum(axis=1).mean()),
    )
    if isinstance(filt, FastSLAM):
        ap_mean, _ = filt.ap_estimates()
        res.ap_prior = tw.ap_prior
        res.ap_estimates = ap_mean
        res.ap_error_prior_m = float(np.linalg.norm(tw.ap_prior - world.ap_true, axis=1).mean())
        res.ap_error_final_m = float(np.linalg.norm(ap_mean - world.ap_true, axis=1).mean())
    return res
