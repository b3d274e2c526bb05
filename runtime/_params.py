"""The filters' constructor parameters: their documentation (PARAMETERS_DOC, which
ParticleFilter and FastSLAM put in their docstrings), the declared choices, and SetupMixin's
checks and model builders (the dB model, the multi-wall term, the learned loss, bounds).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deeplocnet.runtime import _checks, wallcount
from deeplocnet.runtime._state import FilterState
from deeplocnet.runtime.db_likelihood import DEVICE_OFFSETS, DbModel
from deeplocnet.runtime.floormap import FloorMap

# what mode hc does with a pair its classifier calls NLOS (the dB likelihood; both filters):
# "drop" (the paper's hc, the default: the pair gives 0, and FastSLAM does not refine its AP)
# or "branch" (the pair is weighed by the model's NLOS branch, the classifier's hard call
# plugged into sc's mixture; FastSLAM still does not refine the AP from it). Declared once:
# the constructor's check and experiments.localize read it.
HC_NLOS = ("drop", "branch")

PARAMETERS_DOC = """
    Parameters
    ----------
    aps : ``(M, dim)`` AP positions in metres, dim 2 or 3 (FastSLAM: the prior map).
    n_particles : N, > 0.
    mode : "nc" (no classifier), "hc" (drop NLOS), "sc" (the paper's soft
        mix), or "mix" (mixture likelihood); all but "nc" need ``classifier``.
    classifier : a :class:`Classifier`. Use the LUT form: its cost per step does
        not grow with the network, and its scratch is reserved here, while
        an ``MLPClassifier`` allocates activations on every update.
    sensing_range : R in metres (the sc mode's dn ~ N(R, 3^2); default bounds).
    ranging : the :class:`RangingModel` turning dBm into metres; its
        parameters may be scalars or one per AP (``(M,)``).
    measurement_std : ranging std in metres, a scalar or ``(M,)``.
    motion_std : per-axis motion noise std in metres, a scalar or ``(dim,)``.
    bounds : ``[[min...], [max...]]``, default the APs' box padded by R.
    initial_position : ``(dim,)``; ``None`` starts uniform over ``bounds``.
    initial_std : spread around ``initial_position`` in metres (default 0).
    resample_threshold : resample when ESS < this x N (default 0.5).
    recovery_fraction : share of particles re-scattered on total weight loss.
    range_gate : apply the paper's per-particle ``de <= R`` gate (default off).
    nlos_draw : sc's dn: "per_pair" (default, Algorithm 1) or "per_ap" (one
        draw per AP and scan shared by the particles; see measurement.py).
    nlos_model : mix's NLOS range density: "fixed" (default: log(dr/de) ~
        N(0.7, 0.6^2)) or "learned" (the classifier file's fitted mu(de),
        sigma(de), ``classifier.nlos_range``; refused if it has none).
    seed : an int, a ``np.random.Generator`` or None.

    likelihood : "range" (default: the paper's, on distances ranged from dBm)
        or "db" (runtime/db_likelihood.py: Gaussian or Student-t in dBm).
    ref_dbm, path_loss_exponent : the dB model's level at 1 m (dBm) and
        exponent, scalars or ``(M,)`` (an ``APMap``'s ``ref_dbm``, ``exponent``);
        None (default) takes them from ``ranging`` (its level at 1 m, its n).
    db_std : LOS residual std in dB, a scalar or ``(M,)`` (default 6).
    db_dof : Student-t degrees of freedom (> 0) or None (default: Gaussian).
    nlos_loss_db, nlos_db_std : NLOS: the extra loss (default 6 dB, >= 0) and
        the NLOS branch's std (default 8 dB).
    hc_nlos : what mode hc does with a pair it calls NLOS (needs ``likelihood="db"``
        unless "drop"): "drop" (default, the paper's: the pair gives 0) or "branch"
        (weighed by the NLOS branch, ``log N(z + L; 0, nlos_var)``: sc's mixture with
        p_LOS replaced by the hard call). Why: a dropped pair's 0 beats a kept pair's
        log-density at any residual, so "drop" favours particles from which many pairs
        look NLOS (docs/RESULTS.md, "Realistic preset").
    device_offset : "marginal" (default: a per-scan offset b ~ N(0,
        offset_std_db^2) marginalised per particle) or "none".
    offset_std_db : prior std of the device offset (default 6 dB).
    db_min_distance_m : the model's distance clamp (default 1 m, as ``APMap``).
    wall_loss_db : the dB model's multi-wall term, dB lost per wall between AP and
        particle, >= 0 (default 0: off; needs ``floor_map``; runtime/wallcount.py).
    wall_count_resolution_m : the wall-count raster's cell, > 0 (default 0.5 m).
    wall_count_max : the cap on a wall count, an int in [1, 255] (default 5).
    wall_count_range_m : counts walked only this far from each AP, > 0; farther cells
        count ``wall_count_max`` (default None: the whole map).
    wall_loss_learn : learn the multi-wall term's loss per particle instead of a fixed
        ``wall_loss_db`` (default False; needs ``floor_map`` and ``likelihood="db"``, and
        ``wall_loss_db`` 0): drawn uniformly from [``wall_loss_min_db``, ``wall_loss_max_db``]
        (default 0-15 dB per wall), a random walk of ``wall_loss_jitter_db`` per scan (default
        0.1 dB), resampled with the particle (runtime/wallcount.py ``WallLoss``).
    max_readings : None (default: all M) or the most readings an update uses (needs
        ``likelihood="db"``): the (rows, N) work arrays hold that many rows instead of M, so
        a large AP map costs per-AP, not per-pair, memory; a scan with more valid readings
        is updated with its strongest ``max_readings`` (``n_used`` counts them).
    walls_explain_nlos : with the multi-wall term, a pair with at least one wall counted
        is taken as LOS by hc/sc/mix (p_LOS = 1: the term explains its loss), the classifier
        deciding the pairs with none (default False).
    pose : per-particle heading offset, drift rate and scale (default False).
    heading_std : the offset's random walk, rad per sqrt(unit) (default 0.005).
    initial_heading_std : prior std of the offset, rad (default 0.05).
    drift_std : the drift rate's random walk, rad/m per sqrt(unit) (default 0).
    initial_drift_std : prior std of the drift rate, rad/m (default 0.02; see pose.py).
    scale_std : the log-scale's random walk per sqrt(unit) (default 0.001).
    initial_scale_std : prior std of the log-scale (default 0.02).
    pose_noise : the walks' unit: "per_metre" (default) or "per_predict".
    initial_heading : map-frame heading of the body at the start, rad, for
        ``predict_odometry`` (default 0).
    floor_map : a :class:`FloorMap` (runtime/floormap.py) or None.
    wall_penalty : log-weight lost per blocked step, > 0 (default 3: a
        crosser keeps 5 % of its weight; ``math.inf`` = hard; see above).
    temper_scans : scans tempered after a global start (None: 5 with a floor
        map and no initial position, else 0).
    temper_ess : the tempered ESS target, a fraction of the ESS before the
        scan (default 0.5).
    unheard_penalty, heard_penalty : the sensing-range evidence (default 0: off):
        log-weight lost per AP not heard although the particle is closer than
        ``sensing_range - unheard_margin_m``, and per AP heard although it is
        farther than ``sensing_range + unheard_margin_m`` (a 1 m linear ramp;
        see ``_sensing_range_evidence``). For a device that hears every AP
        within R, as the simulated one does; a phone's silence is weaker.
    unheard_margin_m : the margin above, m (default 1).
    kidnap_detection : re-scatter ``kidnap_fraction`` of the particles when the
        scans stop fitting the estimate (default False; see ``_base``'s
        "Kidnapped device").
    kidnap_threshold : how much better (log-likelihood) the best candidate must explain
        the scan than the estimate does to re-draw, > 0 (default 12).
    kidnap_fraction : share re-scattered when it fires, in (0, 1] (default 0.2).

    Attributes: ``nbytes``, ``particles`` ``(N, dim)``, ``w``, ``ess`` (before
    any resampling in the last update), ``n_used``, ``rejected_readings``,
    ``n_resamples``, ``n_recoveries``, ``n_kidnaps``, ``temper_beta``, ``heading_reference``,
    ``log_evidence`` (the sum over updates and blocked steps of log sum_i w_i l_i,
    the filter's estimate of log p(readings, walls kept | motion): what comparing
    two AP-map registrations or models needs; tempered scans count tempered; -inf
    once every particle was lost), ``ancestry`` (see :meth:`mark_ancestry`).
"""


class SetupMixin(FilterState):
    """FilterBase's constructor checks and model builders (the state: runtime/_state.py)."""

    def _max_readings(self, value: int | None) -> int | None:
        """``max_readings`` checked: None, or an int >= 1 with the dB likelihood."""
        if value is None:
            return None
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
            raise ValueError(f"max_readings == {value!r}, must be an integer >= 1 or None")
        if self.likelihood != "db":
            raise ValueError(f"max_readings == {value!r} needs likelihood='db' (it is {self.likelihood!r})")
        return int(value)

    @staticmethod
    def _learned_loss(learn: bool, wall_loss_db: float, lo: float, hi: float, jitter: float,
                      n: int) -> wallcount.WallLoss | None:
        """The learned wall loss's state (its settings validated even if off)."""
        on = _checks.boolean("wall_loss_learn", learn)
        lo = _checks.non_negative_float("wall_loss_min_db", lo)
        hi = _checks.non_negative_float("wall_loss_max_db", hi)
        if hi < lo:
            raise ValueError(f"wall_loss_max_db == {hi!r}, must be >= wall_loss_min_db ({lo!r})")
        jitter = _checks.non_negative_float("wall_loss_jitter_db", jitter)
        if not on:
            return None
        if wall_loss_db != 0.0:
            raise ValueError(f"wall_loss_db == {wall_loss_db!r} with wall_loss_learn=True: the "
                             "loss is learned, leave wall_loss_db at 0")
        return wallcount.WallLoss(n, low_db=lo, high_db=hi, jitter_db=jitter)

    def _db_walls(self, db: DbModel | None, floor_map: FloorMap | None, wall_loss_db: float,
                  resolution_m: float, max_walls: int, range_m: float | None, n: int,
                  learned: bool = False) -> DbModel | None:
        """The dB model with its multi-wall term (runtime/wallcount.py; validated even if off):
        ``wall_loss_db > 0`` needs ``likelihood="db"`` and a ``floor_map``; the counts are built
        from ``aps`` (FastSLAM: the prior map, not rebuilt as its APs move)."""
        loss = _checks.non_negative_float("wall_loss_db", wall_loss_db)
        res = _checks.positive_float("wall_count_resolution_m", resolution_m, _checks.MAX_COORD_M)
        cap = _checks.positive_int("wall_count_max", max_walls)
        if cap > wallcount.MAX_WALLS_LIMIT:
            raise ValueError(f"wall_count_max == {max_walls!r}, must be <= {wallcount.MAX_WALLS_LIMIT}")
        reach = None if range_m is None else _checks.positive_float("wall_count_range_m", range_m)
        if loss == 0.0 and not learned:
            return db
        what = "wall_loss_learn == True" if learned else f"wall_loss_db == {wall_loss_db!r}"
        if db is None:
            raise ValueError(f"{what} needs likelihood='db' (the range likelihood has no dB model)")
        if floor_map is None:
            raise ValueError(f"{what} needs a floor_map (the walls to count)")
        walls = wallcount.WallCounts(floor_map, self.aps, resolution_m=res, max_walls=cap,
                                     max_distance_m=reach)
        walls.reserve(n)
        return replace(db, walls=walls, wall_loss_db=loss)

    def _db_model(self, ref_dbm: ArrayLike | None, path_loss_exponent: ArrayLike | None,
                  db_std: ArrayLike, db_dof: float | None, nlos_loss_db: float, nlos_db_std: float,
                  device_offset: str, offset_std_db: float, db_min_distance_m: float,
                  range_gate: bool) -> DbModel | None:
        """The dB model's checked constants (validated even if unused: a typo must not pass)."""
        m = self.n_aps
        if ref_dbm is None:   # the ranging model's level at 1 m
            ref = np.broadcast_to(self.ranging.rssi(1.0), (m,)).astype(np.float64)
        else:
            ref = _checks.finite_per_item("ref_dbm", ref_dbm, m)
        if path_loss_exponent is None:
            expo = np.broadcast_to(self.ranging.path_loss_exponent, (m,)).astype(np.float64)
        else:
            expo = _checks.per_item("path_loss_exponent", path_loss_exponent, m)
        std = _checks.per_item("db_std", db_std, m)
        dof = None if db_dof is None else _checks.positive_float("db_dof", db_dof)
        loss = _checks.non_negative_float("nlos_loss_db", nlos_loss_db)
        nstd = _checks.positive_float("nlos_db_std", nlos_db_std)
        offset = _checks.choice("device_offset", device_offset, DEVICE_OFFSETS)
        tau = _checks.positive_float("offset_std_db", offset_std_db)
        dmin = _checks.positive_float("db_min_distance_m", db_min_distance_m)
        if self.likelihood != "db":
            return None
        if range_gate:
            raise ValueError("range_gate == True is for likelihood='range' (the paper's de <= R "
                             "gate); the dB likelihood has none")
        return DbModel.build(ref_dbm=ref, path_loss_exponent=expo, db_std=std, db_dof=dof,
                             nlos_loss_db=loss, nlos_db_std=nstd, device_offset=offset,
                             offset_std_db=tau, min_distance_m=dmin)

    def _bounds(self, bounds: ArrayLike | None) -> NDArray[np.float64]:
        if bounds is None:
            pad = self.sensing_range
            box = np.stack([self.aps.min(axis=0) - pad, self.aps.max(axis=0) + pad])
            if self.floor_map is not None:   # the map's x, y; z as without a map
                box[:, :2] = self.floor_map.bounds
            return box
        try:
            b = np.asarray(bounds, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"bounds == {bounds!r}, must be [[min...], [max...]]") from None
        if b.shape != (2, self.dim) or not np.all(np.isfinite(b)) or np.any(b[1] <= b[0]):
            raise ValueError(
                f"bounds == {b.tolist()!r}, must be [[min...], [max...]] of shape (2, {self.dim}), min < max"
            )
        _checks.coordinates("bounds", b)
        return b
