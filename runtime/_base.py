"""What ParticleFilter and FastSLAM share: state sizing, motion, weights, resampling.

Layout (chosen for speed, not shown to callers): particle positions are
``(dim, N)`` float64 so each coordinate is one contiguous row; per-pair work
arrays are ``(M, N)`` float32 with the APs heard in a scan packed into the
first ``k`` rows, so a scan of 10 APs out of 45 touches 10 rows. float32 is
enough for pair arithmetic (metres inside a building, sub-millimetre
resolution) and halves memory traffic; weights and positions stay float64.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from deeplocnet.runtime import _checks
from deeplocnet.runtime.classifier import Classifier
from deeplocnet.runtime.measurement import MeasurementConfig
from deeplocnet.runtime.ranging import RangingModel
from deeplocnet.runtime.weights import normalise, systematic_indices
from numpy.typing import ArrayLike, NDArray

F32 = np.float32
# RSSI outside (-150, 0) dBm is no reading a WiFi chip reports: skipped and counted
MIN_VALID_DBM = -150.0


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
        range_gate: bool = False, seed: int | np.random.Generator | None = None,
    ) -> None:
        self.aps = _checks.points("aps", aps)
        self.n_aps, self.dim = self.aps.shape
        self.n_particles = n = _checks.positive_int("n_particles", n_particles)
        self.mode = _checks.mode(mode, classifier is not None)
        self.classifier = classifier
        self.sensing_range = _checks.positive_float("sensing_range", sensing_range)
        self.ranging = ranging if ranging is not None else RangingModel()
        self.measurement_std = _checks.per_item("measurement_std", measurement_std, self.n_aps)
        self.motion_std = _checks.per_item("motion_std", motion_std, self.dim)
        if not 0.0 < resample_threshold <= 1.0:
            raise ValueError(f"resample_threshold == {resample_threshold!r}, must be in (0, 1]")
        if not 0.0 < recovery_fraction <= 1.0:
            raise ValueError(f"recovery_fraction == {recovery_fraction!r}, must be in (0, 1]")
        if not (np.isfinite(initial_std) and initial_std >= 0):
            raise ValueError(f"initial_std == {initial_std!r}, must be >= 0")
        self.resample_threshold = float(resample_threshold)
        self.recovery_fraction = float(recovery_fraction)
        self.rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        self.bounds = self._bounds(bounds)
        self.measurement = MeasurementConfig(
            mode=self.mode, classifier=classifier, sensing_range=self.sensing_range,
            range_gate=bool(range_gate),
        )
        d, m = self.dim, self.n_aps
        # state
        self._pos = np.empty((d, n))
        self._pos_next = np.empty((d, n))           # resampling target, swapped in
        self.logw = np.zeros(n)
        self.w = np.full(n, 1.0 / n)
        # work buffers, sized once
        self._noise = np.empty((d, n))
        self._ll = np.empty(n)
        self._pair = [np.empty((m, n), dtype=F32) for _ in range(self._n_pair_buffers)]
        self._cdf = np.empty(n)
        self._base = np.arange(n) / n
        self._idx = np.empty(n, dtype=np.intp)
        self.rejected_readings = 0
        self.n_used = 0                              # APs used by the last update
        self.ess = float(n)
        self.n_recoveries = 0
        self._init_positions(initial_position, initial_std)

    # -- set-up ---------------------------------------------------------------
    def _bounds(self, bounds: ArrayLike | None) -> NDArray[np.float64]:
        if bounds is None:
            pad = self.sensing_range
            return np.stack([self.aps.min(axis=0) - pad, self.aps.max(axis=0) + pad])
        b = np.asarray(bounds, dtype=np.float64)
        if b.shape != (2, self.dim) or not np.all(np.isfinite(b)) or np.any(b[1] <= b[0]):
            raise ValueError(
                f"bounds == {b.tolist()!r}, must be [[min...], [max...]] of shape (2, {self.dim})"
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

    # -- public API -----------------------------------------------------------
    @property
    def particles(self) -> NDArray[np.float64]:
        """Particle positions, ``(N, dim)`` (a view; do not write)."""
        return self._pos.T

    @property
    def nbytes(self) -> int:
        """Bytes held by state and work buffers (sized once, in the constructor)."""
        return sum(int(a.nbytes) for a in self._arrays())

    def _arrays(self) -> list[NDArray[Any]]:
        return [self._pos, self._pos_next, self.logw, self.w, self._noise, self._ll,
                *self._pair, self._cdf, self._base, self._idx]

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

        Invalid readings (inf, >= 0 dBm, below -150 dBm) are skipped and
        counted in ``rejected_readings``. Returns the number of APs used; with
        none, the weights are left alone.
        """
        r = np.asarray(rssi_dbm, dtype=np.float64)
        if r.shape != (self.n_aps,):
            raise ValueError(f"rssi_dbm has shape {r.shape}, must be ({self.n_aps},), one per AP")
        heard = ~np.isnan(r)
        valid = heard & np.isfinite(r) & (r < 0.0) & (r > MIN_VALID_DBM)
        self.rejected_readings += int(np.count_nonzero(heard & ~valid))
        idx = np.flatnonzero(valid)
        self.n_used = int(idx.size)
        if idx.size == 0:
            return 0
        dr = np.asarray(self.ranging.distance(r), dtype=np.float64)
        dr = np.broadcast_to(dr, r.shape)[idx]
        self._measure(idx, dr)
        self.logw += self._ll
        self.ess = normalise(self.logw, self.w)
        if self.ess == 0.0:
            self._recover()
        elif self.ess < self.resample_threshold * self.n_particles:
            self._resample()
        return self.n_used

    def estimate(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Weighted mean ``(dim,)`` and covariance ``(dim, dim)`` of the position."""
        mean = self._pos @ self.w
        centred = self._pos - mean[:, None]
        cov = (centred * self.w) @ centred.T
        return mean, 0.5 * (cov + cov.T)

    # -- internals --------------------------------------------------------------
    def _measure(self, idx: NDArray[np.intp], dr: NDArray[np.float64]) -> None:
        raise NotImplementedError

    def _resample(self) -> None:
        systematic_indices(self.w, self.rng, self._cdf, self._base, self._idx)
        self._gather(self._idx)
        self.logw.fill(0.0)
        self.w.fill(1.0 / self.n_particles)

    def _gather(self, idx: NDArray[np.intp]) -> None:
        np.take(self._pos, idx, axis=1, out=self._pos_next, mode="clip")
        self._pos, self._pos_next = self._pos_next, self._pos

    def _recover(self) -> None:
        """Every weight is zero: keep the cloud but re-scatter a share of it uniformly."""
        self.n_recoveries += 1
        n_new = max(1, int(round(self.recovery_fraction * self.n_particles)))
        chosen = self.rng.choice(self.n_particles, size=n_new, replace=False)
        fresh = np.empty((self.dim, n_new))
        self._uniform(fresh)
        self._reinit_particles(chosen, fresh)
        self.logw.fill(0.0)
        self.w.fill(1.0 / self.n_particles)
        self.ess = float(self.n_particles)

    def _reinit_particles(self, chosen: NDArray[np.intp], fresh: NDArray[np.float64]) -> None:
        self._pos[:, chosen] = fresh

    def _distances(self, points: NDArray[np.float32] | NDArray[np.float64], k: int,
                   out: NDArray[np.float32], tmp: NDArray[np.float32]) -> NDArray[np.float32]:
        """``out[j, n] = |pos_n - points_j|`` for ``points`` shaped ``(dim, k, 1 or N)``."""
        for a in range(self.dim):
            np.subtract(points[a], self._pos[a], out=tmp[:k])
            np.square(tmp[:k], out=tmp[:k])
            if a == 0:
                out[:k] = tmp[:k]
            else:
                out[:k] += tmp[:k]
        np.sqrt(out[:k], out=out[:k])
        return out[:k]
