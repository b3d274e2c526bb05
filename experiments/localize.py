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
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from deeplocnet.experiments.crlb import posterior_crlb, rss_crlb
from deeplocnet.runtime import Classifier, FastSLAM, ParticleFilter, RangingModel
from deeplocnet.runtime._base import HC_NLOS
from deeplocnet.runtime._checks import MODES  # the lists are the runtime's, declared once
from deeplocnet.runtime.algorithms import ALGOS
from deeplocnet.runtime.floormap import FloorMap
from deeplocnet.runtime.measurement import NLOS_MODELS
from deeplocnet.sim.layout import Layout, load_layout
from deeplocnet.sim.propagation import PropagationParams, Propagator, fading_gain_db
from deeplocnet.sim.trajectory import WalkGrid, random_walk, rx_height_range
from deeplocnet.sites.floorplans import floor_map_from_layout

__all__ = ["LocalizeConfig", "TrialResult", "World", "make_world", "run_trial", "PRESETS"]

PRESETS = ("paper", "realistic", "realistic-nomap", "realistic-noterm", "realistic-walls",
           "realistic-walls-learned", "realistic-hcdrop")
LIKELIHOODS = ("range", "db")
PF_MAPS = ("true", "prior")      # run_trial's pf_map: the PF's AP map


# The realistic preset's filter (issue 13): one frozen set, chosen by measurement on the Office,
# Luebbers, homeK_vf and TC1_METIS (20 walks each, shipped classifier) and checked on the other
# seven layouts; never tuned per building. Why each (docs/RESULTS.md, "Realistic preset"):
# * floor map: the layout's walls at 0.1 m, a soft penalty of 0.5 per blocked step. The simulated
#   walker keeps within 0.3 m of a wall 29-41 % of the time and touches a wall cell in 12-25 % of
#   its steps at 0.2 m (7-19 % at 0.1 m; the raster's walls are 1-2 cells thick), so hard walls
#   (or 3, 10) pull the estimate off the walls the truth hugs and, when every particle is blocked,
#   trigger the runtime's recovery (a 10 % re-scatter): 0.1-0.5 m worse than 0.5. 0.1 m cells
#   against 0.2 m: TC1_METIS -0.2 m, the Office unchanged.
# * pose: the per-particle heading offset with the world's own drift statistics (2 deg per 2 m
#   step -> 0.025 rad/sqrt(m), a bias of up to 1 deg per step -> drift prior 0.005 rad/m, 5 % scale);
#   measured neutral (+-0.05 m) here, where a scan every 10 m pins the heading poorly.
# * likelihood "db": the simulator's own path loss (P_tx and FSPL at each AP's frequency, n = 2,
#   from the ranging model), LOS std 3.5 dB (the simulator's LOS residual: 2.6-3.6 dB by layout),
#   NLOS 0 dB / 6 dB under the learned wall term below (without a term: -6 dB / 8 dB, the
#   runtime's; 10 / 10 no better), no device offset (the simulator has none; "marginal" costs
#   0.1-0.8 m in HC). The range likelihood: SC 2-4x worse.
# * the multi-wall term with the loss per wall LEARNED by the filter (runtime/wallcount.py WallLoss:
#   each particle's own loss, drawn from U(0, 15) dB per wall, a 0.1 dB random walk per scan,
#   resampled with the particle; counts on a 0.5 m raster, at most 5 walls, within 45 m; NLOS
#   0 / 6 dB). The simulated buildings lose 1.7-17 dB per counted wall in the tuning layouts, so a
#   fixed figure fits some and not others (below). Chosen on the tuning layouts (20 walks, PF/FS
#   HC/SC mean: no term 2.616, fixed 3 dB 2.421, learned 2.395 m; prior 0-10/20/30 dB, jitter
#   0-0.3 dB, NLOS 1.5-6 dB / 5-8 dB all within 2.395-2.464: docs/results/realistic/wall_learned.md)
#   and then run once in the held-out table's six untouched layouts, where it beats the former
#   default (no term) beyond the noise: all cells 2.09 -> 2.04 m (paired over walks, 95 % CI of the
#   change -0.11 to -0.01), SC 1.97 / 2.00 -> 1.83 / 1.88 m, HC level (2.18 / 2.22 -> 2.20 / 2.24),
#   defsthdiff HC worse (+0.27 m, to 2.54), edge SC 2.90 / 2.98 (+0.05 / +0.13, within the noise);
#   tuning layouts 2.54 -> 2.34 m (docs/results/heldout_presets/wall_learned/paired.md); Office 50
#   walks 1.99 / 1.94 / 2.08 / 2.01 -> 1.95 / 1.76 / 2.03 / 1.86 m. Not adopted with it: taking a
#   pair with a counted wall as LOS in HC/SC (walls_explain_nlos: 2.506 m on the tuning layouts).
#   The former set without a term is the preset "realistic-noterm" (NO_WALL_TERM below), the fixed
#   3 dB term "realistic-walls" (WALL_TERM).
# * the fixed multi-wall term (WALL_TERM below, measured, not adopted): it pays on the tuning
#   layouts and not in the buildings it was not chosen on. 3 dB per wall the floor map puts between
#   AP and particle (0.5 m raster, at most 5 walls, counted within 45 m = 3x the sensing range) with
#   NLOS 0 dB / 6 dB was the best of 13 settings on the four tuning layouts (20 walks, PF/FS HC/SC
#   mean 2.62 -> 2.42 m, every layout and cell better or level; Office 50 walks 1.99 / 1.94 /
#   2.08 / 2.01 -> 1.95 / 1.66 / 2.04 / 1.76 m), but in the held-out table's six untouched layouts
#   it is level on average (2.18 / 1.97 / 2.22 / 2.00 -> 2.21 / 1.98 / 2.24 / 2.04 m) and worse
#   beyond the noise in two (edge SC +0.26 / +0.42 m, to 3.11 / 3.27; defsthdiff +0.17-0.21 m):
#   their simulated walls lose 8-29 dB each (edge 29, defdiff 10-20, 11Dbibli 8.5; the tuning
#   layouts 1.7-17), so one small per-wall loss with a narrow NLOS branch under-explains them.
#   Hence the learned loss above. docs/results/realistic/wall_loss.md,
#   docs/results/heldout_presets/wall_term/.
# * no tempering: the runtime's default (5 scans with a map) costs 0.1-0.4 m; with the sensing-
#   range evidence below the first scan is the best one there is.
# * the sensing-range evidence (the runtime's unheard_penalty / heard_penalty): an AP not heard
#   costs 8 in log-weight at
#   < R - 1.3 m (ramp from R - 0.3 m), a heard one at > R + 1.3 m (R = 15 m, the paper's, the
#   simulated device's hard cut): the largest single gain (Office PF-HC 3.3 -> 2.0 m, SC 4.0 ->
#   1.9 m with 3 / 1 m; 8 / 0.3 m a further 0.05-0.15 m in the Office, TC1_METIS, Luebbers).
# * motion std 0.3 m per axis per step (the world's white odometry noise is at most 0.3).
# * FastSLAM gets the same set: its 0.08-0.10 m behind the PF is its 0.54 m-off prior map, not
#   a setting (a PF on that prior scores the same; the evidence margin widened by twice the
#   prior's std is no better: docs/results/realistic_diagnosis.py).
# * hc weighs a pair it calls NLOS by the NLOS branch (hc_nlos="branch", runtime/_params.py; the
#   PF and FastSLAM) instead of dropping it: a dropped pair's 0 beats a kept pair's
#   log-density at any residual, so "drop" favours particles from which many pairs look NLOS
#   (HC was worse than NC and SC in every tuning layout). Tuning layouts, 20 walks
#   (docs/results/realistic/hc_branch.py): FS-HC 2.627 -> 2.231 m, every layout better (Office
#   1.93 -> 1.87, Luebbers 3.33 -> 3.10, homeK_vf 2.80 -> 1.88, TC1_METIS 2.46 -> 2.07);
#   refining the map from the NLOS calls too (r = the NLOS variance) 2.232, so FastSLAM's hc
#   still refines from its LOS calls only. PF-HC 2.592 -> 2.181 m (Office 1.86 -> 1.86,
#   Luebbers 3.37 -> 3.07, homeK_vf 2.80 -> 1.74, TC1_METIS 2.34 -> 2.05). The former set
#   (both filters' hc dropping) is the preset "realistic-hcdrop".
REALISTIC_FILTER: dict[str, Any] = {
    "floor_map": True, "map_resolution_m": 0.1, "wall_penalty": 0.5,
    "pose": True, "heading_std": 0.025, "initial_heading_std": 0.05, "initial_drift_std": 0.005,
    "initial_scale_std": 0.05, "scale_std": 0.0,
    "likelihood": "db", "db_std": 3.5, "db_dof": None, "nlos_loss_db": 0.0, "nlos_db_std": 6.0,
    "wall_loss_db": 0.0, "wall_count_resolution_m": 0.5, "wall_count_max": 5, "wall_count_range_m": 45.0,
    "wall_loss_learn": True, "wall_loss_min_db": 0.0, "wall_loss_max_db": 15.0, "wall_loss_jitter_db": 0.1,
    "device_offset": "none", "temper_scans": 0, "temper_ess": 0.5,
    "unheard_penalty": 8.0, "unheard_margin_m": 0.3, "heard_penalty": 8.0,
    "filter_motion_std_m": 0.3, "hc_nlos": "branch",
}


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
    # issue 13 (the realistic preset): the layout's walls, the pose state, the dB likelihood
    floor_map: bool = False                   # the layout's walls as the filter's FloorMap
    map_resolution_m: float = 0.2             # its cell size
    wall_penalty: float = math.inf            # log-weight lost by a step into / across a wall
    pose: bool = False                        # per-particle heading offset, drift rate, scale
    heading_std: float = 0.0                  # offset random walk, rad / sqrt(m)
    initial_heading_std: float = 0.0          # prior std of the offset, rad
    initial_drift_std: float = 0.0            # prior std of the drift rate, rad / m
    initial_scale_std: float = 0.0            # prior std of the log-scale
    scale_std: float = 0.0                    # log-scale random walk per sqrt(m)
    likelihood: str = "range"                 # "range" (the paper's) or "db" (dBm, runtime/db_likelihood)
    db_std: float = 6.0                       # db: LOS residual std, dB
    db_dof: float | None = None               # db: Student-t degrees of freedom; None = Gaussian
    nlos_loss_db: float = 6.0                 # db: NLOS extra loss, dB
    nlos_db_std: float = 8.0                  # db: NLOS branch std, dB
    device_offset: str = "none"               # db: "none" (the simulator has none) or "marginal"
    temper_scans: int | None = None           # None: the runtime's default (5 with a map, global start)
    temper_ess: float = 0.5
    unheard_penalty: float = 0.0              # log-weight per AP not heard within R (runtime option)
    unheard_margin_m: float = 1.0             # ... counted only closer than R - this
    heard_penalty: float = 0.0                # log-weight per AP heard but farther than R + margin
    wall_loss_db: float = 0.0                 # db: multi-wall term, dB per wall (0: off; needs floor_map)
    wall_count_resolution_m: float = 0.5      # ... its wall-count raster's cell
    wall_count_max: int = 5                   # ... the cap on a count
    wall_count_range_m: float | None = None   # ... counted this far from each AP (None: everywhere)
    wall_loss_learn: bool = False             # db: the wall loss learned per particle (runtime WallLoss)
    wall_loss_min_db: float = 0.0             # ... its prior, uniform over [min, max] dB per wall
    wall_loss_max_db: float = 15.0
    wall_loss_jitter_db: float = 0.1          # ... its random walk per scan, dB
    walls_explain_nlos: bool = False          # db: pairs with a wall counted taken as LOS (hc/sc)
    hc_nlos: str = "drop"                     # hc in db (PF, FastSLAM): an NLOS call dropped or its "branch"

    def __post_init__(self) -> None:
        if self.preset not in PRESETS:
            raise ValueError(f"preset == {self.preset!r}, must be one of {PRESETS}")
        if self.algo not in ALGOS:
            raise ValueError(f"algo == {self.algo!r}, must be one of {ALGOS}")
        if self.mode not in MODES:
            raise ValueError(f"mode == {self.mode!r}, must be one of {MODES}")
        if self.nlos_model not in NLOS_MODELS:
            raise ValueError(f"nlos_model == {self.nlos_model!r}, must be one of {NLOS_MODELS}")
        if self.likelihood not in LIKELIHOODS:
            raise ValueError(f"likelihood == {self.likelihood!r}, must be one of {LIKELIHOODS}")
        if self.hc_nlos not in HC_NLOS:
            raise ValueError(f"hc_nlos == {self.hc_nlos!r}, must be one of {HC_NLOS}")
        if self.device_offset not in ("none", "marginal"):
            raise ValueError(f"device_offset == {self.device_offset!r}, must be 'none' or 'marginal'")
        if not (self.wall_penalty > 0 and not math.isnan(self.wall_penalty)):
            raise ValueError(f"wall_penalty == {self.wall_penalty!r}, must be > 0 (math.inf: hard)")
        if self.temper_scans is not None and not (isinstance(self.temper_scans, int)
                                                  and self.temper_scans >= 0):
            raise ValueError(f"temper_scans == {self.temper_scans!r}, must be an integer >= 0 or None")
        if not 0 < self.temper_ess <= 1:
            raise ValueError(f"temper_ess == {self.temper_ess!r}, must be in (0, 1]")
        if self.wall_loss_db > 0 and not (self.floor_map and self.likelihood == "db"):
            raise ValueError(f"wall_loss_db == {self.wall_loss_db!r} needs floor_map=True and "
                             "likelihood='db'")
        if self.wall_loss_learn and not (self.floor_map and self.likelihood == "db"
                                         and self.wall_loss_db == 0):
            raise ValueError("wall_loss_learn == True needs floor_map=True, likelihood='db' and "
                             f"wall_loss_db == 0 (it is {self.wall_loss_db!r})")
        if not 0 <= self.wall_loss_min_db <= self.wall_loss_max_db < math.inf:
            raise ValueError(f"wall_loss_min_db, wall_loss_max_db == {self.wall_loss_min_db!r}, "
                             f"{self.wall_loss_max_db!r}: need 0 <= min <= max, finite")
        if not (isinstance(self.wall_count_max, int) and 1 <= self.wall_count_max <= 255):
            raise ValueError(f"wall_count_max == {self.wall_count_max!r}, must be an integer in [1, 255]")
        if self.dim not in (2, 3):
            raise ValueError(f"dim == {self.dim!r}, must be 2 or 3")
        if not (isinstance(self.n_particles, int) and self.n_particles > 0):
            raise ValueError(f"n_particles == {self.n_particles!r}, must be an integer > 0")
        if not (isinstance(self.scan_every, int) and self.scan_every >= 1):
            raise ValueError(f"scan_every == {self.scan_every!r}, must be an integer >= 1")
        for name in ("step_m", "motion_std_max_m", "sensing_range_m", "map_resolution_m", "db_std",
                     "nlos_db_std", "wall_count_resolution_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} == {v!r}, must be finite and > 0")
        for name in ("min_walk_m", "ap_noise_max_m", "ap_noise_ball_m", "heading_drift_deg",
                     "heading_bias_deg", "scale_error", "heading_std", "initial_heading_std",
                     "initial_drift_std", "initial_scale_std", "scale_std", "nlos_loss_db",
                     "unheard_penalty", "unheard_margin_m", "heard_penalty", "wall_loss_db",
                     "wall_loss_jitter_db"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} == {v!r}, must be finite and >= 0")
        lo, hi = self.measurement_std_range_m
        if not (0 < lo <= hi and math.isfinite(hi)):
            raise ValueError(
                f"measurement_std_range_m == {self.measurement_std_range_m!r}, need 0 < lo <= hi")
        for name in ("filter_motion_std_m", "shadowing_sigma_db", "db_dof", "wall_count_range_m"):
            f = getattr(self, name)
            if f is not None and not (math.isfinite(f) and f > 0):
                raise ValueError(f"{name} == {f!r}, must be > 0 or None")

    @staticmethod
    def preset_values(name: str) -> dict[str, Any]:
        """The fields a preset sets (the rest keep their defaults)."""
        if name == "paper":
            return {"preset": "paper"}
        if name in ("realistic", "realistic-nomap", "realistic-noterm", "realistic-walls",
                    "realistic-walls-learned", "realistic-hcdrop"):
            # the world (the same walks, RSSI and odometry under both names)
            world = {
                "preset": name, "known_start": False, "scan_every": 5, "odometry_noise": True,
                "heading_drift_deg": 2.0, "heading_bias_deg": 1.0, "scale_error": 0.05,
                "motion_std_max_m": 0.3, "filter_motion_std_m": 0.5,
                "measurement_std_range_m": (5.0, 5.0), "ap_noise_max_m": 0.0,
                "ap_noise_ball_m": 0.8,
            }
            # realistic-nomap: the former realistic preset's filter, kept for the comparison
            # realistic-noterm: the realistic filter without the wall term (the default until the
            # learned loss, NO_WALL_TERM); realistic-walls: with the fixed 3 dB term (WALL_TERM,
            # measured, not adopted)
            if name == "realistic-nomap":
                return world
            # realistic-walls-learned: the realistic filter, whose learned loss it was measured as
            # realistic-hcdrop: the realistic filter with hc (PF and FastSLAM) dropping its NLOS calls
            extra = {"realistic-noterm": NO_WALL_TERM, "realistic-walls": {**NO_WALL_TERM, **WALL_TERM},
                     "realistic-walls-learned": WALL_LEARNED, "realistic-hcdrop": HC_DROP}.get(name, {})
            return {**world, **REALISTIC_FILTER, **extra}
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
        if math.isinf(self.wall_penalty):
            d["wall_penalty"] = "inf"                # hard walls (JSON has no infinity)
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
    floor_maps: dict[float, FloorMap] = field(default_factory=dict)   # by resolution, built once

    def floor_map(self, resolution: float) -> FloorMap:
        """The layout's walls (doors and openings passable) as a FloorMap, built once per resolution.

        Shared by every trial of this world (its scratch is sized for the largest filter).
        """
        if resolution not in self.floor_maps:
            self.floor_maps[resolution] = floor_map_from_layout(self.layout, resolution=resolution)
        return self.floor_maps[resolution]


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
    spread_m: NDArray[np.float64] | None = None   # (T,) sqrt(trace) of the filter's covariance


# The realistic filter without the wall term, its default until the learned loss (see
# REALISTIC_FILTER's comment): the preset "realistic-noterm" (the Office table 1.99 / 1.94 / 2.08 /
# 2.01 m, the held-out table docs/results/heldout_presets/heldout.md)
NO_WALL_TERM: dict[str, Any] = {"wall_loss_learn": False, "nlos_loss_db": 6.0, "nlos_db_std": 8.0,
                                "hc_nlos": "drop"}
# The fixed multi-wall term, measured and not adopted (see REALISTIC_FILTER's comment): the preset
# "realistic-walls" (= LocalizeConfig.from_preset("realistic", **WALL_TERM))
WALL_TERM: dict[str, Any] = {"wall_loss_learn": False, "wall_loss_db": 3.0, "nlos_loss_db": 0.0,
                             "nlos_db_std": 6.0, "hc_nlos": "drop"}
# The learned wall loss (runtime/wallcount.py WallLoss), REALISTIC_FILTER's since it was measured
# as the preset "realistic-walls-learned" (now the same as "realistic")
WALL_LEARNED: dict[str, Any] = {k: REALISTIC_FILTER[k] for k in (
    "wall_loss_learn", "wall_loss_min_db", "wall_loss_max_db", "wall_loss_jitter_db", "nlos_loss_db",
    "nlos_db_std")}
# The realistic filter before hc (PF's and FastSLAM's) weighed its NLOS calls by the NLOS branch
# (see REALISTIC_FILTER's comment): the preset "realistic-hcdrop", which pins hc_nlos="drop" for
# both filters (the Office table 1.95 / 1.76 / 2.03 / 1.86 m, the held-out table
# docs/results/heldout_presets/wall_learned/). The two sets above were measured with it too.
HC_DROP: dict[str, Any] = {"hc_nlos": "drop"}


def filter_extras(world: World, cfg: LocalizeConfig) -> dict[str, Any]:
    """The filter keywords of issue 13's parts a config switches on (none: the paper's filter).

    Only what is on is passed, so a config with all of it off builds exactly the filter it
    always did. With the map, the particles' x, y bounds are the map's free cells' box.
    """
    kw: dict[str, Any] = {}
    if cfg.floor_map:
        fm = world.floor_map(cfg.map_resolution_m)
        bounds = world.bounds.copy()
        bounds[:, :2] = fm.bounds                      # the map acts on x, y; z as without it
        kw.update(floor_map=fm, wall_penalty=cfg.wall_penalty, bounds=bounds)
    if cfg.pose:
        kw.update(pose=True, heading_std=cfg.heading_std, initial_heading_std=cfg.initial_heading_std,
                  drift_std=0.0, initial_drift_std=cfg.initial_drift_std, scale_std=cfg.scale_std,
                  initial_scale_std=cfg.initial_scale_std, pose_noise="per_metre")
    if cfg.floor_map or cfg.pose:
        kw.update(temper_scans=cfg.temper_scans, temper_ess=cfg.temper_ess)
    if cfg.likelihood == "db":
        # in simulation the dB model is the simulator's own path loss: the level at 1 m and the
        # exponent of the ranging model (P_tx, FSPL at each AP's frequency), taken by the filter
        kw.update(likelihood="db", db_std=cfg.db_std, db_dof=cfg.db_dof, nlos_loss_db=cfg.nlos_loss_db,
                  nlos_db_std=cfg.nlos_db_std, device_offset=cfg.device_offset)
        if cfg.wall_loss_db > 0:                       # the multi-wall term: the map's walls counted
            kw.update(wall_loss_db=cfg.wall_loss_db, wall_count_resolution_m=cfg.wall_count_resolution_m,
                      wall_count_max=cfg.wall_count_max, wall_count_range_m=cfg.wall_count_range_m)
        if cfg.walls_explain_nlos:
            kw.update(walls_explain_nlos=True)
        if cfg.wall_loss_learn:                        # the same counts, the loss learned per particle
            kw.update(wall_loss_learn=True, wall_loss_min_db=cfg.wall_loss_min_db,
                      wall_loss_max_db=cfg.wall_loss_max_db, wall_loss_jitter_db=cfg.wall_loss_jitter_db,
                      wall_count_resolution_m=cfg.wall_count_resolution_m,
                      wall_count_max=cfg.wall_count_max, wall_count_range_m=cfg.wall_count_range_m)
    return kw


def run_trial(world: World, cfg: LocalizeConfig, *, trial: int, seed: int,
              classifier: Classifier | None, pf_map: str = "true") -> TrialResult:
    """Draw trial ``trial`` and run the configured filter over it.

    ``pf_map="prior"`` gives the PF FastSLAM's prior map instead of the true one (a diagnosis:
    the PF with the map error FastSLAM starts from, docs/results/realistic_diagnosis.py).
    """
    if pf_map not in PF_MAPS:
        raise ValueError(f"pf_map == {pf_map!r}, must be one of {PF_MAPS}")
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
    kw.update(filter_extras(world, cfg))
    filt: ParticleFilter | FastSLAM
    if cfg.unheard_penalty > 0 or cfg.heard_penalty > 0:   # the runtime's sensing-range evidence
        kw.update(unheard_penalty=cfg.unheard_penalty, unheard_margin_m=cfg.unheard_margin_m,
                  heard_penalty=cfg.heard_penalty)
    if cfg.hc_nlos != "drop" and cfg.likelihood == "db":       # both filters' hc (the range
        kw.update(hc_nlos=cfg.hc_nlos)                         # likelihood has no branch)
    if cfg.algo == "fastslam":
        filt = FastSLAM(tw.ap_prior, ap_std=tw.ap_prior_std, **kw)
    else:
        filt = ParticleFilter(world.ap_true if pf_map == "true" else tw.ap_prior, **kw)
    est = np.empty_like(tw.path)
    spread = np.empty(tw.path.shape[0])
    for t in range(tw.path.shape[0]):
        if t > 0:
            filt.predict(tw.odometry[t - 1])
        if tw.scan_rows[t]:
            filt.update(tw.rssi[t])
        est[t], cov = filt.estimate()
        spread[t] = math.sqrt(max(float(np.trace(cov)), 0.0))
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
        n_heard_mean=float(heard.sum(axis=1).mean()), spread_m=spread,
    )
    if isinstance(filt, FastSLAM):
        ap_mean, _ = filt.ap_estimates()
        res.ap_prior = tw.ap_prior
        res.ap_estimates = ap_mean
        res.ap_error_prior_m = float(np.linalg.norm(tw.ap_prior - world.ap_true, axis=1).mean())
        res.ap_error_final_m = float(np.linalg.norm(ap_mean - world.ap_true, axis=1).mean())
    return res
