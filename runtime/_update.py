"""A scan's update: readings checked and ranged (or kept in dBm), the subclass's measurement
step, the classifier's p_LOS for the dB likelihood, the sensing-range evidence, and ``weigh``.

UpdateMixin; ParticleFilter and FastSLAM supply ``_measure`` / ``_measure_db``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deeplocnet.runtime import _checks, db_likelihood
from deeplocnet.runtime._state import F32, FilterState

# RSSI outside (-150, 0) dBm is no reading a WiFi chip reports: skipped and counted
MIN_VALID_DBM = -150.0
# ceiling on ranged distances (100 km): a tiny path-loss exponent must not turn -149 dBm into inf
MAX_RANGE_M = 1e5


class UpdateMixin(FilterState):
    """FilterBase's scan update and outside evidence (the state: runtime/_state.py)."""

    def update(self, rssi_dbm: ArrayLike) -> int:
        """Weight by one scan: ``(M,)`` dBm in ``aps`` order, NaN = not heard.

        Invalid readings (inf, >= 0 dBm, at or below -150 dBm) are skipped and
        counted in ``rejected_readings``. Returns the number of APs used; with
        none, the weights are left alone.
        """
        r = _checks.reading_vector("rssi_dbm", rssi_dbm, self.n_aps)
        heard = ~np.isnan(r)
        valid = (r < 0.0) & (r > MIN_VALID_DBM)           # False for NaN and +-inf too
        self.rejected_readings += int(np.count_nonzero(heard & ~valid))
        idx = valid.nonzero()[0]                          # np.flatnonzero, 2 us less
        if self.max_readings is not None and idx.size > self.max_readings:   # the strongest, in AP order
            idx = np.sort(idx[np.argsort(-r[idx], kind="stable")[: self.max_readings]])
        self.n_used = int(idx.size)
        penalised = self._sensing_range_evidence(heard, valid)
        if idx.size == 0:
            if penalised:                              # nothing ranged, but the silence weighs
                self._renormalise()
                self._settle()
            return 0
        dr: NDArray[np.float64] | None = None
        if self.db is not None:
            if self.db.walls is not None:              # each particle's cell for the wall counts
                self.db.walls.locate(self._pos[0], self._pos[1])
            if self._wall_loss is not None:            # the learned loss's random walk
                self._wall_loss.walk(self.rng)
            self._measure_db(idx, r[idx])
        else:
            # range only usable readings (a placeholder elsewhere: no overflow from absurd values)
            dr = self.ranging.distance(np.where(valid, r, -60.0))
            dr = np.minimum(np.broadcast_to(dr, r.shape)[idx], MAX_RANGE_M)
            self._measure(idx, dr.astype(F32)[:, None])
        self._ll[...] = self._ll32                   # cast by assignment: no temporary
        tempered = self._temper_left > 0
        if tempered:
            self._temper_left -= 1
            self._temper()
        misfit = self._misfit(idx, r, dr) if self._kidnap is not None and not tempered else math.nan
        self._weigh(self._ll)
        if self.ess != 0.0 and self._kidnap_found(misfit):
            self._kidnapped()
        else:
            self._settle()
        return self.n_used

    def weigh(self, log_likelihood: ArrayLike) -> None:
        """Weight by evidence from outside the filter: ``(N,)`` log-likelihood per particle, in
        ``particles`` order (a fingerprint match, a position fix; -inf = impossible), then as
        after a scan: the recovery if every weight is lost, a resampling on low ESS. Not
        tempered; adds to ``log_evidence``. ``ValueError`` on another shape, NaN or +inf."""
        ll = np.asarray(log_likelihood, dtype=np.float64)
        if ll.shape != (self.n_particles,):
            raise ValueError(f"log_likelihood has shape {ll.shape}, must be ({self.n_particles},)")
        bad = int(np.count_nonzero(np.isnan(ll) | (ll == np.inf)))
        if bad:
            raise ValueError(f"log_likelihood has {bad} NaN or +inf values, must have none "
                             "(-inf = impossible)")
        self._weigh(ll)
        self._settle()

    def _sensing_range_evidence(self, heard: NDArray[np.bool_], valid: NDArray[np.bool_]) -> bool:
        """``logw -=`` the sensing-range evidence (``unheard_penalty``, ``heard_penalty``); True if any.

        Per AP not heard: ``unheard_penalty * clip(R - margin - d, 0, 1)`` (nothing beyond
        ``R - margin``, the full penalty closer than ``R - margin - 1 m``, linear between);
        per AP heard: ``heard_penalty * clip(d - R - margin, 0, 1)``. ``d`` is the particle's
        distance to the AP (FastSLAM: its prior position), ``R`` ``sensing_range``. The
        motion-noise rows are the scratch (free outside predict).
        """
        terms = []
        if self.unheard_penalty > 0:
            terms += [(int(j), 1.0, self.unheard_penalty) for j in np.flatnonzero(~heard)]
        if self.heard_penalty > 0:
            terms += [(int(j), -1.0, self.heard_penalty) for j in np.flatnonzero(valid)]
        d, t = self._noise[0], self._noise[1]
        for j, sign, pen in terms:
            d.fill(0.0)
            for a in range(self.dim):
                np.subtract(self._pos[a], self.aps[j, a], out=t)
                np.square(t, out=t)
                d += t
            np.sqrt(d, out=d)
            np.subtract(d, self.sensing_range, out=d)
            d *= -sign
            d -= self.unheard_margin_m
            np.clip(d, 0.0, 1.0, out=d)
            d *= pen
            self.logw -= d
        return bool(terms)

    def _measure(self, idx: NDArray[np.intp], dr: NDArray[np.float32]) -> None:
        """``self._ll32`` <- the scan's log-likelihood per particle; ``dr`` is ``(k, 1)``."""
        raise NotImplementedError

    def _measure_db(self, idx: NDArray[np.intp], r: NDArray[np.float64]) -> None:
        """``self._ll32`` <- the dB likelihood per particle; ``r`` the ``(k,)`` readings (dBm)."""
        raise NotImplementedError

    def _p_los(self, de: NDArray[np.float32], e: NDArray[np.float32], idx: NDArray[np.intp],
               r: NDArray[np.float64], inv_var: NDArray[Any], out: NDArray[np.float32],
               tmp: NDArray[np.float32]) -> None:
        """The classifier on (de, dr), dr the dB model inverted at the reading less the scan's
        offset estimate (the weighted mean of each particle's LOS-only estimate)."""
        assert self.db is not None and self.classifier is not None
        b_scan = 0.0
        tau2 = self.db.offset_var
        if tau2 is not None:
            num, den, b = self._nwork
            db_likelihood.los_offset(e, inv_var, tau2, num, den, tmp)
            np.divide(num, den, out=b)
            self._ll[...] = b                       # float64, so the dot needs no cast buffer
            b_scan = float(np.dot(self.w, self._ll))
        dr = self.db.classifier_range(idx, r, b_scan)
        res = self.classifier.p_los(de, dr, out=out)
        if res is not None and res is not out:      # a user classifier may return, not write
            np.copyto(out, res, casting="unsafe")
        if self.walls_explain_nlos and self.db.walls is not None:   # counted pairs: LOS
            np.maximum(out, self.db.walls.counted(idx, tmp), out=out)
        if self._hc_branch:         # the hard call, 1 LOS / 0 NLOS (NaN: NLOS, as "drop" drops it)
            np.greater_equal(out, F32(0.5), out=out)

    @property
    def _loglik_mode(self) -> str:
        """The mode ``db_likelihood.loglik`` runs: hc with ``hc_nlos="branch"`` is the mixture on
        the hard calls ``_p_los`` gives, every other mode itself."""
        return "mix" if self._hc_branch else self.mode

    def _distances(self, points: list[NDArray[np.float32]], k: int,
                   out: NDArray[np.float32], tmp: NDArray[np.float32]) -> NDArray[np.float32]:
        """``out[j, n] = |pos_n - points_j|``; ``points[a]`` is ``(k, 1)`` or ``(k, N)``."""
        o, t = out[:k], tmp[:k]
        for a in range(self.dim):
            d = o if a == 0 else t                   # the first axis straight into out: no copy
            np.subtract(points[a], self._pos32[a], out=d)
            np.square(d, out=d)
            if a > 0:
                o += t
        np.sqrt(o, out=o)
        return o
