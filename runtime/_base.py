"""What ParticleFilter and FastSLAM share: FilterBase, its constructor, state and read-outs.

The rest of FilterBase is in mixins, one concern each: runtime/_params.py (the parameters'
docs, checks and model builders), _motion.py (predict, pose, walls), _update.py (a scan's
update), _weighing.py (weights, evidence, tempering, resampling), _recovery.py (recovery,
kidnap); _state.py declares the attributes they share. Every name is importable from here.

Layout (chosen for speed, not shown to callers): particle positions are
``(dim, N)`` float64 so each coordinate is one contiguous row, mirrored in a
float32 copy for the pair arithmetic; per-pair work arrays are ``(M, N)``
float32 with the APs heard in a scan packed into the first ``k`` rows, so a
scan of 10 APs out of 45 touches 10 rows. float32 is enough for pair
arithmetic (metres inside a building, sub-millimetre resolution) and halves
memory traffic; weights and positions stay float64.

Memory: every buffer is allocated in the constructor (the classifier's LUT
scratch too, through ``Classifier.reserve``); ``predict`` and ``update``
write into them and allocate only ``(k,)``-sized index arrays and numpy's
small cast buffers; ``estimate`` allocates only its two small results.
``ap_estimates`` and ``particle_maps`` allocate (they are for inspection).

Behaviour notes (choices the paper leaves open):

* "In range" means heard: every valid reading contributes. The paper's
  per-particle gate ``de <= R`` is available as ``range_gate=True`` but off
  by default, because it gives a particle far from every heard AP the
  highest possible weight (all its pairs are dropped, so its likelihood is 1).
* Readings that are not numbers a WiFi chip reports (inf, >= 0 dBm, at or
  below -150 dBm) are skipped and counted in ``rejected_readings``. NaN is
  "not heard" and not counted. With nothing usable the weights are untouched.
* Variances are floored at ``MIN_VARIANCE_M2`` (1 mm std) in float32 so
  every log-likelihood term is finite; weights are log-domain with the max
  subtracted, so they cannot underflow to all-zero from finite terms. If
  they are nevertheless all -inf (NaN from a user classifier, say),
  ``recovery_fraction`` of the particles, chosen at random, are re-scattered
  uniformly over ``bounds`` and every weight is reset to 1/N; the scan that
  caused it is not applied again. ``n_recoveries`` counts these.
* Particles are clipped to ``bounds``, which keeps a huge motion step finite;
  an ``initial_position`` outside ``bounds`` is clipped into them too.
* Kidnapped device (``kidnap_detection=True``; off by default; runtime/kidnap.py): before
  each scan the misfit ``mean over heard APs of ln(dr / de)^2`` at the estimate feeds a
  fast and a slow running mean; when the fast one rises 0.10 above the slow one, ``N``
  candidates spread over ``bounds`` (the free cells with a floor map) are weighed by how
  well they explain the scan, and if the best explains it ``kidnap_threshold`` (default
  12, log-likelihood) better than the estimate does, and the estimate is more than 3
  spreads of the scan's fix from it (a jump, not a lapse), the cloud is resampled and
  ``kidnap_fraction`` (default 0.2) of it re-drawn from the candidates by their weights;
  the test then waits 3 scans. ``n_kidnaps`` counts it. Measured (tests/test_runtime_kidnap.py,
  24 seeds, a 30 m jump): caught in 24 of 24 at the jump's scan, back at scan 10 (within
  1.3x the undisturbed filter) in 20 of 24 (a filter reset 5 m from the truth: 21), no
  trigger over 100 normal walks; Table II's paper grid (Office, 12 cells x 50 trials, seed
  1; 4626 judged scans): no trigger. Off by default all the same: a suspicion costs
  about three updates, the candidate draws shift the random stream, and no repo command
  measures it on real phone walks (whose short walks barely pass the warm-up).
* Physical ranges, checked in the constructor (runtime/_checks.py, the
  bridge's limits): coordinates within 1e6 m, stds and ``sensing_range`` at
  most 1e4 m, ``n_particles`` at most 10^7 and ``n_particles x n_aps`` at most
  10^8 pairs, ``seed`` an int >= 0; beyond them a ``ValueError`` names the
  parameter.

Beyond the paper (issue 13; all off by default, and off they change no number):

* ``pose=True``: per-particle heading offset, drift rate and odometry scale
  (runtime/pose.py); ``predict_odometry(forward, left, dtheta)`` and
  ``predict_step(length, heading)`` besides ``predict(delta)``;
  ``estimate_heading()``.
* ``floor_map``: a particle whose step ends in, or crosses, an occupied cell
  loses ``wall_penalty`` in log-weight (``math.inf``: it dies, and the dead
  are replaced by a resampling at once, so no live particle is ever across a
  wall; if all die, the recovery rule above, re-scattering over the free
  cells). Soft penalties resample on low ESS, as an update does. Default
  bounds are the map's (x, y); a start without a position is stratified over
  the free cells. The map acts on x and y only. The default penalty is soft,
  3 (a crosser keeps e^-3 = 5 % of its weight), measured on a simulated
  40 m office (four rooms, 2 m doors, odometry drifting 0.86 deg/m and 1 %
  long, a 12-AP dB scan every 10 m, 2000 particles, 5 seeds): with a right
  map, penalty 3 / 10 / inf gave 1.23 / 1.20 / 1.18 m mean error (0.4 m
  misregistered: 1.09 / 1.05 / 1.04); with a door missing from the map (the
  path crosses a wall) 1.27 / 5.14 / 6.00 m, inf needing a recovery in every
  run. A wrong map costs hard walls far more than a right map gains.
* ``likelihood="db"``: the RSSI likelihood in dBm (runtime/db_likelihood.py).
* Tempering of a global start: for the first ``temper_scans`` scans after a
  start without a position (construction, reset, recovery), each scan's
  log-likelihood is scaled by the largest beta in (0, 1] that keeps the ESS
  at ``temper_ess`` x the ESS before the scan (bisection, 12 steps), so the
  first readings cannot concentrate the cloud on a few particles of one mode
  before motion and walls have spoken. Default (``None``): 5 scans with a
  floor map and no initial position, otherwise none. ``temper_beta`` holds
  the last factor used. Tempering scales the weights only: FastSLAM's AP-map
  updates from a tempered scan are made in full. Measured on two symmetric
  corridors (tests/test_runtime_map_filter.py): a mode fell below 20 % in 3
  of 20 untempered runs and in none tempered (1 dB model, 1000 particles);
  with 0.5 dB and 500 particles, 19 of 20 against 2 of 20. A fixed scan
  count rather than a rule on the cloud's spread: tempering discards part of
  each scan for good, so it is kept to the start.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deeplocnet.runtime import _checks, kidnap
from deeplocnet.runtime._motion import MIN_WALL_FACTOR, MotionMixin
from deeplocnet.runtime._params import HC_NLOS, PARAMETERS_DOC, SetupMixin
from deeplocnet.runtime._recovery import RecoveryMixin
from deeplocnet.runtime._state import F32
from deeplocnet.runtime._update import MAX_RANGE_M, MIN_VALID_DBM, UpdateMixin
from deeplocnet.runtime._weighing import DEFAULT_TEMPER_SCANS, TEMPER_STEPS, WeighingMixin
from deeplocnet.runtime.classifier import Classifier
from deeplocnet.runtime.db_likelihood import LIKELIHOODS
from deeplocnet.runtime.floormap import FloorMap
from deeplocnet.runtime.measurement import NLOS_DRAWS, NLOS_MODELS, MeasurementConfig
from deeplocnet.runtime.pose import POSE_NOISE, PoseState, wrap
from deeplocnet.runtime.ranging import RangingModel
from deeplocnet.runtime.weights import ResampleWorkspace

# the names other code imports from here, whichever piece defines them
__all__ = ["DEFAULT_TEMPER_SCANS", "F32", "HC_NLOS", "MAX_RANGE_M", "MIN_VALID_DBM", "MIN_VARIANCE_M2",
           "MIN_WALL_FACTOR", "PARAMETERS_DOC", "TEMPER_STEPS", "FilterBase"]

# floor for every variance used in a likelihood (1 mm std): keeps dz^2 / var finite in float32
MIN_VARIANCE_M2 = 1e-6


class FilterBase(UpdateMixin, MotionMixin, RecoveryMixin, WeighingMixin, SetupMixin):
    """Shared machinery; use :class:`ParticleFilter` or :class:`FastSLAM`."""

    _n_pair_buffers = 5  # (M, N) float32 work arrays the measurement step needs

    def __init__(
        self, aps: ArrayLike, *, n_particles: int = 3000, mode: str = "nc",
        classifier: Classifier | None = None, sensing_range: float = 15.0,
        ranging: RangingModel | None = None, measurement_std: ArrayLike = 3.0,
        motion_std: ArrayLike = 0.5, bounds: ArrayLike | None = None,
        initial_position: ArrayLike | None = None, initial_std: float = 0.0,
        resample_threshold: float = 0.5, recovery_fraction: float = 0.1,
        range_gate: bool = False, nlos_draw: str = "per_pair", nlos_model: str = "fixed",
        seed: int | np.random.Generator | None = None,
        likelihood: str = "range", ref_dbm: ArrayLike | None = None,
        path_loss_exponent: ArrayLike | None = None, db_std: ArrayLike = 6.0,
        db_dof: float | None = None, nlos_loss_db: float = 6.0, nlos_db_std: float = 8.0,
        device_offset: str = "marginal", offset_std_db: float = 6.0, db_min_distance_m: float = 1.0,
        wall_loss_db: float = 0.0, wall_count_resolution_m: float = 0.5, wall_count_max: int = 5,
        wall_count_range_m: float | None = None, wall_loss_learn: bool = False,
        wall_loss_min_db: float = 0.0, wall_loss_max_db: float = 15.0, wall_loss_jitter_db: float = 0.1,
        walls_explain_nlos: bool = False, hc_nlos: str = "drop", max_readings: int | None = None,
        pose: bool = False, heading_std: float = 0.005, initial_heading_std: float = 0.05,
        drift_std: float = 0.0, initial_drift_std: float = 0.02, scale_std: float = 0.001,
        initial_scale_std: float = 0.02, pose_noise: str = "per_metre", initial_heading: float = 0.0,
        floor_map: FloorMap | None = None, wall_penalty: float = 3.0,
        temper_scans: int | None = None, temper_ess: float = 0.5,
        unheard_penalty: float = 0.0, heard_penalty: float = 0.0, unheard_margin_m: float = 1.0,
        kidnap_detection: bool = False, kidnap_threshold: float = kidnap.DEFAULT_THRESHOLD,
        kidnap_fraction: float = kidnap.DEFAULT_FRACTION,
    ) -> None:
        self.aps = _checks.points("aps", aps)
        self.n_aps, self.dim = self.aps.shape
        self.n_particles = n = _checks.particle_count(n_particles, self.n_aps)
        self.mode = _checks.mode(mode, classifier is not None)
        if classifier is not None and not callable(getattr(classifier, "p_los", None)):
            raise ValueError(f"classifier == {classifier!r}, must be a Classifier (Classifier.load(path))")
        self.classifier = classifier
        self.nlos_model = _checks.nlos_model(nlos_model, self.mode, classifier, NLOS_MODELS)
        self.sensing_range = _checks.positive_float("sensing_range", sensing_range, _checks.MAX_STD_M)
        self.ranging = ranging if ranging is not None else RangingModel()
        if not isinstance(self.ranging, RangingModel):
            raise ValueError(f"ranging == {ranging!r}, must be a RangingModel")
        for name in ("tx_power_dbm", "path_loss_exponent", "frequency_mhz", "reference_loss_db"):
            _checks.per_ap(name, getattr(self.ranging, name), self.n_aps)
        self.measurement_std = _checks.per_item("measurement_std", measurement_std, self.n_aps,
                                                _checks.MAX_STD_M)
        self.motion_std = _checks.per_item("motion_std", motion_std, self.dim, _checks.MAX_STD_M)
        self.resample_threshold = _checks.fraction("resample_threshold", resample_threshold)
        self.recovery_fraction = _checks.fraction("recovery_fraction", recovery_fraction)
        self.initial_std = _checks.non_negative_float("initial_std", initial_std, _checks.MAX_COORD_M)
        _checks.seed(seed)
        self.rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        if floor_map is not None and not isinstance(floor_map, FloorMap):
            raise ValueError(f"floor_map == {floor_map!r}, must be a FloorMap or None")
        self.floor_map = floor_map
        self.wall_penalty = _checks.penalty("wall_penalty", wall_penalty)
        self.likelihood = _checks.choice("likelihood", likelihood, LIKELIHOODS)
        self.db = self._db_model(ref_dbm, path_loss_exponent, db_std, db_dof, nlos_loss_db,
                                 nlos_db_std, device_offset, offset_std_db, db_min_distance_m,
                                 bool(range_gate))
        self._wall_loss = self._learned_loss(wall_loss_learn, wall_loss_db, wall_loss_min_db,
                                             wall_loss_max_db, wall_loss_jitter_db, n)
        self.db = self._db_walls(self.db, floor_map, wall_loss_db, wall_count_resolution_m,
                                 wall_count_max, wall_count_range_m, n,
                                 learned=self._wall_loss is not None)
        if self._wall_loss is not None and self.db is not None and self.db.walls is not None:
            self.db.walls.learned = self._wall_loss
        self.walls_explain_nlos = _checks.boolean("walls_explain_nlos", walls_explain_nlos)
        if self.walls_explain_nlos and (self.db is None or self.db.walls is None):
            raise ValueError("walls_explain_nlos == True needs the multi-wall term (wall_loss_db > 0 "
                             "or wall_loss_learn)")
        self.hc_nlos = _checks.choice("hc_nlos", hc_nlos, HC_NLOS)
        if self.hc_nlos != "drop" and self.likelihood != "db":
            raise ValueError(f"hc_nlos == {hc_nlos!r} needs likelihood='db' (it is {likelihood!r})")
        # hc's calls into sc's mixture: _p_los hardens them, the filters run loglik's "mix"
        self._hc_branch = self.mode == "hc" and self.hc_nlos == "branch"
        self.max_readings = self._max_readings(max_readings)
        self.pose = _checks.boolean("pose", pose)
        pose_kw = {k: _checks.non_negative_float(k, v) for k, v in (
            ("heading_std", heading_std), ("initial_heading_std", initial_heading_std),
            ("drift_std", drift_std), ("initial_drift_std", initial_drift_std),
            ("scale_std", scale_std), ("initial_scale_std", initial_scale_std))}
        noise_unit = _checks.choice("pose_noise", pose_noise, POSE_NOISE)
        self.initial_heading = wrap(_checks.finite_float("initial_heading", initial_heading))
        self.heading_reference = self.initial_heading
        self._temper_auto = temper_scans is None
        self.temper_scans = (0 if temper_scans is None
                             else _checks.non_negative_int("temper_scans", temper_scans))
        self.temper_ess = _checks.fraction("temper_ess", temper_ess)
        for name, v in (("unheard_penalty", unheard_penalty), ("heard_penalty", heard_penalty),
                        ("unheard_margin_m", unheard_margin_m)):
            _checks.non_negative_float(name, v)
        self.unheard_penalty = float(unheard_penalty)
        self.heard_penalty = float(heard_penalty)
        self.unheard_margin_m = float(unheard_margin_m)
        self.temper_beta = 1.0
        self._temper_left = 0
        self.kidnap_detection = _checks.boolean("kidnap_detection", kidnap_detection)
        self.kidnap_threshold = _checks.positive_float("kidnap_threshold", kidnap_threshold)
        self.kidnap_fraction = _checks.fraction("kidnap_fraction", kidnap_fraction)
        self.n_kidnaps = 0
        self._kidnap = (kidnap.KidnapState(self.n_aps, n, self.dim, self.kidnap_fraction)
                        if self.kidnap_detection else None)
        self.bounds = self._bounds(bounds)
        self.measurement = MeasurementConfig(
            mode=self.mode, classifier=classifier, sensing_range=self.sensing_range,
            range_gate=bool(range_gate), nlos_draw=_checks.choice("nlos_draw", nlos_draw, NLOS_DRAWS),
            nlos_model=self.nlos_model,
            nlos_range=getattr(classifier, "nlos_range", None) if self.nlos_model == "learned" else None,
        )
        d, m = self.dim, self.n_aps
        # variances in the float32 the pair arithmetic uses, floored so dz^2 / var stays finite
        self._var32 = np.maximum(self.measurement_std**2, MIN_VARIANCE_M2).astype(F32)
        # state
        self._pos = np.empty((d, n))
        self._pos_next = np.empty((d, n))           # resampling target, swapped in
        self._pos32 = np.empty((d, n), dtype=F32)   # float32 mirror for the pair arithmetic
        self.logw = np.zeros(n)
        self.w = np.full(n, 1.0 / n)
        # work buffers, sized once
        self._noise = np.empty((d, n))
        self._ll = np.empty(n)
        self._ll32 = np.empty(n, dtype=F32)
        rows = self._pair_rows(m, n)                 # AP rows a measurement call handles at once
        self._pair = [np.empty((rows, n), dtype=F32) for _ in range(self._n_pair_buffers)]
        self._resample_ws = ResampleWorkspace(n)
        self._idx = np.empty(n, dtype=np.intp)
        self._ancestry = np.arange(n, dtype=np.intp)   # see ancestry / mark_ancestry
        self._anc_next = np.empty(n, dtype=np.intp)
        self.log_evidence = 0.0                        # see the class docstring
        reserve = getattr(classifier, "reserve", None)
        if callable(reserve) and self.mode != "nc":  # nc never calls the classifier
            reserve(rows * n, rows)                  # the LUT's scratch, sized now, not mid-run
        # issue 13's state, allocated only when asked for (off, nbytes is what it was)
        self._pose = PoseState(n, noise=noise_unit, **pose_kw) if self.pose else None
        self._blocked = np.empty(n if floor_map is not None else 0, dtype=np.bool_)
        if floor_map is not None:
            floor_map.reserve(n)
        self._nwork = np.empty((3, n) if self.db is not None else (0, 0), dtype=F32)
        self.rejected_readings = 0
        self.n_used = 0                              # APs used by the last update
        self.ess = float(n)
        self.n_resamples = 0
        self.n_recoveries = 0
        self._init_positions(initial_position, self.initial_std)

    def _pair_rows(self, m: int, n: int) -> int:
        """Rows of the (rows, N) pair buffers and of the classifier's reservation: all M APs,
        or ``max_readings`` (FastSLAM's range update works in chunks of AP rows, fewer)."""
        return m if self.max_readings is None else min(m, self.max_readings)

    # -- set-up ---------------------------------------------------------------
    def _init_positions(self, initial_position: ArrayLike | None, initial_std: float) -> None:
        if self._pose is not None:
            self._pose.init(self.rng)
        if self._wall_loss is not None:
            self._wall_loss.init(self.rng)
        self.heading_reference = self.initial_heading
        self._temper_left = 0
        if initial_position is None:  # global localisation: uniform over the bounds
            self._uniform(self._pos)   # (over the free cells with a map)
            self._temper_left = self._temper_start()
        else:
            start = _checks.vector("initial_position", initial_position, self.dim)
            _checks.coordinates("initial_position", start)
            self.rng.standard_normal(out=self._pos)
            self._pos *= initial_std
            self._pos += start[:, None]
        self._clip()

    def _uniform(self, out: NDArray[np.float64]) -> None:
        self.rng.random(out=out)
        lo, hi = self.bounds
        out *= (hi - lo)[:, None]
        out += lo[:, None]
        if self.floor_map is not None:   # x, y stratified over the free cells; z stays uniform
            self.floor_map.sample_free(self.rng, out[:2])

    def _clip(self) -> None:
        # particles stay inside the bounds: keeps a huge motion step finite
        lo, hi = self.bounds
        self._pos.clip(lo[:, None], hi[:, None], out=self._pos)   # the method: np.clip adds 3.6 us
        self._sync32()

    def _sync32(self) -> None:
        self._pos32[...] = self._pos

    # -- public API -----------------------------------------------------------
    @property
    def particles(self) -> NDArray[np.float64]:
        """Particle positions, ``(N, dim)``: a read-only view, valid until the next update
        (resampling swaps buffers); copy it to keep it."""
        view = self._pos.T.view()
        view.flags.writeable = False
        return view

    @property
    def nbytes(self) -> int:
        """Bytes held by state and work buffers (sized once, in the constructor).

        Includes the classifier's reserved scratch and the floor map (raster and
        scratch), shared, not doubled, if several filters share one classifier
        or map: count them once yourself.
        """
        own = sum(int(a.nbytes) for a in self._arrays()) + self._resample_ws.nbytes
        used = self.classifier is not None and self.mode != "nc"
        scratch = int(getattr(self.classifier, "nbytes", 0)) if used else 0
        floor = self.floor_map.nbytes if self.floor_map is not None else 0
        return own + scratch + floor

    def _arrays(self) -> list[NDArray[Any]]:
        extra: list[NDArray[Any]] = [self._blocked, self._nwork, self._ancestry, self._anc_next]
        if self._pose is not None:
            extra += self._pose.arrays
        if self._kidnap is not None:
            extra += self._kidnap.arrays
        if self._wall_loss is not None:
            extra += self._wall_loss.arrays
        if self.db is not None:
            extra += [self.db.ref_dbm, self.db.c10n, self.db.cn, self.db.var]
            if self.db.walls is not None:
                extra += self.db.walls.arrays
        return [self._pos, self._pos_next, self._pos32, self.logw, self.w, self._noise,
                self._ll, self._ll32, *self._pair, self._idx, self._var32, *extra]

    def reset(self, initial_position: ArrayLike | None = None, initial_std: float | None = None) -> None:
        """Start again as if just constructed (the generator carries on, counters restart).

        ``initial_position=None`` scatters the particles uniformly over ``bounds``;
        ``initial_std=None`` keeps the constructor's value.
        """
        std = self.initial_std if initial_std is None else _checks.non_negative_float(
            "initial_std", initial_std, _checks.MAX_COORD_M)
        if initial_position is not None:   # validate before touching any state
            _checks.coordinates("initial_position",
                                _checks.vector("initial_position", initial_position, self.dim))
        self._init_positions(initial_position, std)   # also the pose and the tempering
        self._reset_maps()
        self.logw.fill(0.0)
        self.w.fill(1.0 / self.n_particles)
        self.rejected_readings = 0
        self.n_used = 0
        self.ess = float(self.n_particles)
        self.n_resamples = 0
        self.n_recoveries = 0
        self.n_kidnaps = 0
        self._kidnap_reset()
        self.temper_beta = 1.0
        self.log_evidence = 0.0
        self.mark_ancestry()

    def _reset_maps(self) -> None:
        pass

    def estimate_wall_loss(self) -> tuple[float, float] | None:
        """Weighted mean and std of the learned wall loss, dB per wall (None unless
        ``wall_loss_learn``)."""
        if self._wall_loss is None:
            return None
        return self._wall_loss.estimate(self.w)

    def estimate(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Weighted mean ``(dim,)`` and covariance ``(dim, dim)`` of the position.

        Allocates only the two small results: the centred, sqrt-weighted cloud
        goes into the motion-noise buffer (scratch between predicts), so
        ``cov = X X^T`` is symmetric positive semi-definite by construction.
        """
        mean: NDArray[np.float64] = self._pos @ self.w
        x, root_w = self._noise, self._ll                # both pure scratch outside predict/update
        np.subtract(self._pos, mean[:, None], out=x)
        np.sqrt(self.w, out=root_w)
        x *= root_w
        cov: NDArray[np.float64] = x @ x.T
        return mean, cov
