"""Losing the cloud and finding it again: the recovery (every weight lost) and the kidnap test.

RecoveryMixin re-scatters a share of the particles, uniformly or at the kidnap test's
candidates (runtime/kidnap.py; the rule is in runtime/_base.py's "Kidnapped device").
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from deeplocnet.runtime import kidnap
from deeplocnet.runtime._state import FilterState
from deeplocnet.runtime.weights import normalise, systematic_indices


class RecoveryMixin(FilterState):
    """FilterBase's recovery and kidnap handling (the state: runtime/_state.py)."""

    def _kidnap_reset(self) -> None:
        if self._kidnap is not None:
            self._kidnap.reset()

    def _misfit(self, idx: NDArray[np.intp], r: NDArray[np.float64],
                dr: NDArray[np.float64] | None) -> float:
        """The kidnap test's misfit (runtime/kidnap.py) at the estimate before the scan: ``r``
        the ``(M,)`` scan, ``idx`` its usable readings, ``dr`` their ranges from the update
        (None with ``likelihood="db"``: the dB model inverted here)."""
        assert self._kidnap is not None
        if dr is None:
            assert self.db is not None
            dr = self.db.classifier_range(idx, r[idx], 0.0)[:, 0].astype(np.float64)
        return self._kidnap.misfit(self.aps, self._pos @ self.w, idx, dr)

    def _kidnap_found(self, misfit: float) -> bool:
        """The kidnap test (runtime/kidnap.py): the misfit's rise, then candidates over the
        bounds weighed by the scan, the best explaining it ``kidnap_threshold`` better, and
        the estimate more than ``kidnap.KAPPA`` of the scan's fix's spreads from that fix."""
        state = self._kidnap
        if state is None or not state.observe(misfit):
            return False
        self._uniform(state.cand)
        state.weigh_candidates(self.aps)
        return state.gain() > self.kidnap_threshold and state.offset() > kidnap.KAPPA

    def _kidnapped(self) -> None:
        """Resample (the cloud keeps its best), then re-draw ``kidnap_fraction`` of it from
        the candidates by their weights."""
        state = self._kidnap
        assert state is not None
        self.n_kidnaps += 1
        self._resample()
        normalise(state.loglik, self.w)          # w: scratch until _scatter resets it
        systematic_indices(self.w, self.rng.random(), self._resample_ws, state.pick)
        self.rng.shuffle(state.pick)             # its first n are a fair share of the draw
        self._scatter(self.kidnap_fraction, state.pick)
        state.fired()

    def _recover(self) -> None:
        """Every weight is zero: keep the cloud but re-scatter a share of it uniformly."""
        self.n_recoveries += 1
        self._scatter(self.recovery_fraction)
        self._temper_left = self._temper_start()          # a partial global start

    def _scatter(self, fraction: float, drawn: NDArray[np.intp] | None = None) -> None:
        """Re-scatter ``fraction`` of the particles, chosen at random, uniformly (or, ``drawn``,
        at the kidnap candidates ``drawn[:n]``); weights 1/N."""
        n_new = max(1, int(round(fraction * self.n_particles)))
        order = self._idx
        order[...] = self._resample_ws.rank
        order -= 1                                   # 0 .. N-1
        self.rng.shuffle(order)                      # in place
        chosen = order[:n_new]
        fresh = self._noise.reshape(-1)[: self.dim * n_new].reshape(self.dim, n_new)  # contiguous
        if drawn is None:
            self._uniform(fresh)
        else:
            assert self._kidnap is not None
            np.take(self._kidnap.cand, drawn[:n_new], axis=1, out=fresh)
            self._kidnap.spread(self.rng, fresh, self.bounds)
            if self.floor_map is not None:   # jittered into a wall: back to its (free) candidate
                walled = self.floor_map.occupied_at(fresh[0], fresh[1], np.empty(n_new, dtype=bool))
                if walled.any():
                    fresh[:, walled] = self._kidnap.cand[:, drawn[:n_new][walled]]
        self._reinit_particles(chosen, fresh)
        self._sync32()
        self.logw.fill(0.0)
        self.w.fill(1.0 / self.n_particles)
        self.ess = float(self.n_particles)
        if drawn is None:                            # a recovery: the kidnap test starts again
            self._kidnap_reset()

    def _reinit_particles(self, chosen: NDArray[np.intp], fresh: NDArray[np.float64]) -> None:
        self._pos[:, chosen] = fresh
        if self._pose is not None:
            self._pose.reinit(self.rng, chosen)
        if self._wall_loss is not None:
            self._wall_loss.reinit(self.rng, chosen)
