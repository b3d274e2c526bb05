"""What ParticleFilter and FastSLAM share: state sizing, motion, weights, resampling.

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
* Particles are clipped to ``bounds``, which keeps a huge motion step finite.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deeplocnet.runtime import _checks
from deeplocnet.runtime.classifier import Classifier
from deeplocnet.runtime.measurement import NLOS_DRAWS, NLOS_MODELS, MeasurementConfig
from deeplocnet.runtime.ranging import RangingModel
from deeplocnet.runtime.weights import ResampleWorkspace, normalise, systematic_indices

F32 = np.float32
# RSSI outside (-150, 0) dBm is no reading a WiFi chip reports: skipped and counted
MIN_VALID_DBM = -150.0
# floor for every variance used in a likelihood (1 mm std): keeps dz^2 / var finite in float32
MIN_VARIANCE_M2 = 1e-6
# ceiling on ranged distances (100 km): a tiny path-loss exponent must not turn -149 dBm into inf
MAX_RANGE_M = 1e5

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

    Attributes: ``nbytes``, ``particles`` ``(N, dim)``, ``w``, ``ess`` (before
    any resampling in the last update), ``n_used``, ``rejected_readings``,
    ``n_resamples``, ``n_recoveries``.
"""


class FilterBase:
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
    ) -> None:
        self.aps = _checks.points("aps", aps)
        self.n_aps, self.dim = self.aps.shape
        self.n_particles = n = _checks.positive_int("n_particles", n_particles)
        self.mode = _checks.mode(mode, classifier is not None)
        if classifier is not None and not callable(getattr(classifier, "p_los", None)):
            raise ValueError(f"classifier == {classifier!r}, must be a Classifier (Classifier.load(path))")
        self.classifier = classifier
        self.nlos_model = _checks.nlos_model(nlos_model, self.mode, classifier, NLOS_MODELS)
        self.sensing_range = _checks.positive_float("sensing_range", sensing_range)
        self.ranging = ranging if ranging is not None else RangingModel()
        if not isinstance(self.ranging, RangingModel):
            raise ValueError(f"ranging == {ranging!r}, must be a RangingModel")
        for name in ("tx_power_dbm", "path_loss_exponent", "frequency_mhz", "reference_loss_db"):
            _checks.per_ap(name, getattr(self.ranging, name), self.n_aps)
        self.measurement_std = _checks.per_item("measurement_std", measurement_std, self.n_aps)
        self.motion_std = _checks.per_item("motion_std", motion_std, self.dim)
        self.resample_threshold = _checks.fraction("resample_threshold", resample_threshold)
        self.recovery_fraction = _checks.fraction("recovery_fraction", recovery_fraction)
        self.initial_std = _checks.non_negative_float("initial_std", initial_std)
        if seed is not None and not isinstance(seed, (int, np.integer, np.random.Generator)):
            raise ValueError(f"seed == {seed!r}, must be an int, a numpy Generator or None")
        self.rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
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
        self._pair = [np.empty((m, n), dtype=F32) for _ in range(self._n_pair_buffers)]
        self._resample_ws = ResampleWorkspace(n)
        self._idx = np.empty(n, dtype=np.intp)
        reserve = getattr(classifier, "reserve", None)
        if callable(reserve) and self.mode != "nc":  # nc never calls the classifier
            reserve(m * n, m)                        # the LUT's scratch, sized now, not mid-run
        self.rejected_readings = 0
        self.n_used = 0                              # APs used by the last update
        self.ess = float(n)
        self.n_resamples = 0
        self.n_recoveries = 0
        self._init_positions(initial_position, self.initial_std)

    # -- set-up ---------------------------------------------------------------
    def _bounds(self, bounds: ArrayLike | None) -> NDArray[np.float64]:
        if bounds is None:
            pad = self.sensing_range
            return np.stack([self.aps.min(axis=0) - pad, self.aps.max(axis=0) + pad])
        try:
            b = np.asarray(bounds, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"bounds == {bounds!r}, must be [[min...], [max...]]") from None
        if b.shape != (2, self.dim) or not np.all(np.isfinite(b)) or np.any(b[1] <= b[0]):
            raise ValueError(
                f"bounds == {b.tolist()!r}, must be [[min...], [max...]] of shape (2, {self.dim}), min < max"
            )
        return b

    def _init_positions(self, initial_position: ArrayLike | None, initial_std: float) -> None:
        if initial_position is None:  # global localisation: uniform over the bounds
            self._uniform(self._pos)
        else:
            start = _checks.vector("initial_position", initial_position, self.dim)
            self.rng.standard_normal(out=self._pos)
            self._pos *= initial_std
            self._pos += start[:, None]
        self._clip()

    def _uniform(self, out: NDArray[np.float64]) -> None:
        self.rng.random(out=out)
        lo, hi = self.bounds
        out *= (hi - lo)[:, None]
        out += lo[:, None]

    def _clip(self) -> None:
        # particles stay inside the bounds: keeps a huge motion step finite
        lo, hi = self.bounds
        np.clip(self._pos, lo[:, None], hi[:, None], out=self._pos)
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

        Includes the classifier's reserved scratch (shared, not doubled, if
        several filters share one classifier: count it once yourself).
        """
        own = sum(int(a.nbytes) for a in self._arrays()) + self._resample_ws.nbytes
        used = self.classifier is not None and self.mode != "nc"
        scratch = int(getattr(self.classifier, "nbytes", 0)) if used else 0
        return own + scratch

    def _arrays(self) -> list[NDArray[Any]]:
        return [self._pos, self._pos_next, self._pos32, self.logw, self.w, self._noise,
                self._ll, self._ll32, *self._pair, self._idx, self._var32]

    def reset(self, initial_position: ArrayLike | None = None, initial_std: float | None = None) -> None:
        """Start again as if just constructed (the generator carries on, counters restart).

        ``initial_position=None`` scatters the particles uniformly over ``bounds``;
        ``initial_std=None`` keeps the constructor's value.
        """
        std = self.initial_std if initial_std is None else _checks.non_negative_float(
            "initial_std", initial_std)
        if initial_position is not None:   # validate before touching any state
            _checks.vector("initial_position", initial_position, self.dim)
        self._init_positions(initial_position, std)
        self._reset_maps()
        self.logw.fill(0.0)
        self.w.fill(1.0 / self.n_particles)
        self.rejected_readings = 0
        self.n_used = 0
        self.ess = float(self.n_particles)
        self.n_resamples = 0
        self.n_recoveries = 0

    def _reset_maps(self) -> None:
        pass

    def predict(self, delta: ArrayLike, motion_std: ArrayLike | None = None) -> None:
        """Move every particle by ``delta`` (metres, ``(dim,)``) plus Gaussian noise."""
        step = _checks.vector("delta", delta, self.dim)
        std = (self.motion_std if motion_std is None
               else _checks.per_item("motion_std", motion_std, self.dim))
        self.rng.standard_normal(out=self._noise)
        self._noise *= std[:, None]
        self._noise += step[:, None]
        self._pos += self._noise
        self._clip()

    def update(self, rssi_dbm: ArrayLike) -> int:
        """Weight by one scan: ``(M,)`` dBm in ``aps`` order, NaN = not heard.

        Invalid readings (inf, >= 0 dBm, at or below -150 dBm) are skipped and
        counted in ``rejected_readings``. Returns the number of APs used; with
        none, the weights are left alone.
        """
        r = _checks.reading_vector("rssi_dbm", rssi_dbm, self.n_aps)
        heard = ~np.isnan(r)
        valid = heard & np.isfinite(r) & (r < 0.0) & (r > MIN_VALID_DBM)
        self.rejected_readings += int(np.count_nonzero(heard & ~valid))
        idx = np.flatnonzero(valid)
        self.n_used = int(idx.size)
        if idx.size == 0:
            return 0
        # range only usable readings (a placeholder elsewhere: no overflow from absurd values)
        dr = self.ranging.distance(np.where(valid, r, -60.0))
        dr = np.minimum(np.broadcast_to(dr, r.shape)[idx], MAX_RANGE_M)
        self._measure(idx, dr.astype(F32)[:, None])
        self._ll[...] = self._ll32                   # cast by assignment: no temporary
        self.logw += self._ll
        self.ess = normalise(self.logw, self.w)
        if self.ess == 0.0:
            self._recover()
        elif self.ess < self.resample_threshold * self.n_particles:
            self._resample()
        return self.n_used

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

    # -- internals --------------------------------------------------------------
    def _measure(self, idx: NDArray[np.intp], dr: NDArray[np.float32]) -> None:
        """``self._ll32`` <- the scan's log-likelihood per particle; ``dr`` is ``(k, 1)``."""
        raise NotImplementedError

    def _resample(self) -> None:
        self.n_resamples += 1
        systematic_indices(self.w, self.rng.random(), self._resample_ws, self._idx)
        self._gather(self._idx)
        self.logw.fill(0.0)
        self.w.fill(1.0 / self.n_particles)

    def _gather(self, idx: NDArray[np.intp]) -> None:
        np.take(self._pos, idx, axis=1, out=self._pos_next, mode="clip")
        self._pos, self._pos_next = self._pos_next, self._pos
        self._sync32()

    def _recover(self) -> None:
        """Every weight is zero: keep the cloud but re-scatter a share of it uniformly."""
        self.n_recoveries += 1
        n_new = max(1, int(round(self.recovery_fraction * self.n_particles)))
        order = self._idx
        order[...] = self._resample_ws.rank
        order -= 1                                   # 0 .. N-1
        self.rng.shuffle(order)                      # in place
        chosen = order[:n_new]
        fresh = self._noise.reshape(-1)[: self.dim * n_new].reshape(self.dim, n_new)  # contiguous
        self._uniform(fresh)
        self._reinit_particles(chosen, fresh)
        self._sync32()
        self.logw.fill(0.0)
        self.w.fill(1.0 / self.n_particles)
        self.ess = float(self.n_particles)

    def _reinit_particles(self, chosen: NDArray[np.intp], fresh: NDArray[np.float64]) -> None:
        self._pos[:, chosen] = fresh

    def _distances(self, points: list[NDArray[np.float32]], k: int,
                   out: NDArray[np.float32], tmp: NDArray[np.float32]) -> NDArray[np.float32]:
        """``out[j, n] = |pos_n - points_j|``; ``points[a]`` is ``(k, 1)`` or ``(k, N)``."""
        o, t = out[:k], tmp[:k]
        for a in range(self.dim):
            np.subtract(points[a], self._pos32[a], out=t)
            np.square(t, out=t)
            if a == 0:
                o[...] = t
            else:
                o += t
        np.sqrt(o, out=o)
        return o
