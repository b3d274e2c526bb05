"""Weights: log-domain weighing, the evidence, tempering, resampling and ancestry.

WeighingMixin keeps ``w`` the normalised ``logw`` (max 0) and ``log_evidence`` the sum of
each change's log sum_i w_i l_i; a resampling is an index gather into the spare buffers.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from deeplocnet.runtime._state import FilterState
from deeplocnet.runtime.weights import normalise, systematic_indices

# tempering: bisection steps for beta (2^-12 resolution) and the start's default length
TEMPER_STEPS = 12
DEFAULT_TEMPER_SCANS = 5


class WeighingMixin(FilterState):
    """FilterBase's weights, evidence, tempering and resampling (the state: runtime/_state.py)."""

    def _temper_start(self) -> int:
        """Scans to temper after a start without a position."""
        if self._temper_auto:
            return DEFAULT_TEMPER_SCANS if self.floor_map is not None else 0
        return self.temper_scans

    def _temper(self) -> None:
        """Scale ``self._ll`` by the largest beta in (0, 1] keeping ESS >= temper_ess x the prior's."""
        ll, x, wt = self._ll, self._noise[0], self._noise[1]     # _noise: scratch outside predict
        np.nan_to_num(ll, copy=False, nan=-np.inf, posinf=-np.inf)
        target = self.temper_ess * self._ess_of(self.logw, x, wt)

        def ess(beta: float) -> float:
            np.multiply(ll, beta, out=x)
            np.add(x, self.logw, out=x)
            return self._ess_of(x, x, wt)

        beta = 1.0
        if ess(1.0) < target:
            lo, hi = 0.0, 1.0
            for _ in range(TEMPER_STEPS):
                mid = 0.5 * (lo + hi)
                if ess(mid) >= target:
                    lo = mid
                else:
                    hi = mid
            beta = lo if lo > 0.0 else hi / 2 ** TEMPER_STEPS   # never 0: 0 x -inf is NaN
        self.temper_beta = beta
        ll *= beta

    @staticmethod
    def _ess_of(logw: NDArray[np.float64], x: NDArray[np.float64], wt: NDArray[np.float64]) -> float:
        """ESS of log-weights ``logw`` (``x`` and ``wt`` scratch; ``x`` may be ``logw``)."""
        top = float(np.max(logw))
        if not math.isfinite(top):
            return 0.0
        np.subtract(logw, top, out=x)
        np.exp(x, out=wt)
        total = float(wt.sum())
        return total * total / float(np.dot(wt, wt))

    def _resample(self) -> None:
        self.n_resamples += 1
        systematic_indices(self.w, self.rng.random(), self._resample_ws, self._idx)
        self._gather(self._idx)
        self.logw.fill(0.0)
        self.w.fill(1.0 / self.n_particles)

    def _weigh(self, ll: NDArray[np.float64]) -> None:
        """``logw += ll``, normalised, with the scan's evidence added to ``log_evidence``."""
        self.logw += ll
        self._renormalise()

    def _renormalise(self) -> None:
        """``logw`` changed since ``w`` was normalised: normalise it, and add the change's
        evidence (``w`` still holds the former weights, whose log-sum-exp is ``-log(max w)``)."""
        before = -math.log(float(self.w.max()))          # log sum exp(logw): its max is 0
        top = float(self.logw.max())
        self.ess = normalise(self.logw, self.w, top)
        self._add_evidence(before, top)

    def _settle(self, resample: bool = False) -> None:
        """After a weighting: the recovery if every weight is lost, else a resampling on low
        ESS (or at once, ``resample``)."""
        if self.ess == 0.0:
            self._recover()
        elif resample or self.ess < self.resample_threshold * self.n_particles:
            self._resample()

    def _add_evidence(self, before: float, top: float) -> None:
        # log sum_i w_i l_i = (top + log sum exp(logw - top)) - log sum exp(logw_before), and the
        # normalised weights' max is 1 / sum exp(logw - top), so no extra buffer is needed
        if self.ess == 0.0 or not math.isfinite(top):
            self.log_evidence = -math.inf
        else:
            self.log_evidence += top - math.log(float(self.w.max())) - before

    def mark_ancestry(self) -> None:
        """Start tracing ancestry here: ``ancestry[i]`` becomes ``i`` for every particle."""
        self._ancestry[...] = self._resample_ws.rank
        self._ancestry -= 1

    @property
    def ancestry(self) -> NDArray[np.intp]:
        """For each particle, the index it had at the last :meth:`mark_ancestry` (or start),
        through every resampling since: what an offline smoother needs to trace particle
        histories back (a re-scattered particle keeps its slot's ancestor). Read-only view."""
        view = self._ancestry.view()
        view.flags.writeable = False
        return view

    def _gather(self, idx: NDArray[np.intp]) -> None:
        self._ancestry.take(idx, out=self._anc_next, mode="clip")
        self._ancestry, self._anc_next = self._anc_next, self._ancestry
        self._pos.take(idx, axis=1, out=self._pos_next, mode="clip")
        self._pos, self._pos_next = self._pos_next, self._pos
        self._sync32()
        if self._pose is not None:
            self._pose.gather(idx)
        if self._wall_loss is not None:
            self._wall_loss.gather(idx)
