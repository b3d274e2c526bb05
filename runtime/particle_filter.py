"""Particle filter for a known AP map (the paper's PF), fixed size, log-domain.

    pf = ParticleFilter(aps, n_particles=3000, mode="sc", classifier=clf,
                        measurement_std=5.0, motion_std=0.4,
                        initial_position=start, seed=0)
    pf.predict([dx, dy]); pf.update(rssi); mean, cov = pf.estimate()
    pf.reset(initial_position=None)     # start again (uniform over the bounds)

``aps`` ``(M, dim)`` metres; ``update`` takes ``(M,)`` dBm with NaN for APs
not heard. Modes: nc, hc, sc (the paper) and mix (see measurement.py).
Without ``initial_position`` the particles start uniform over ``bounds``
(default: the APs' box padded by ``sensing_range``): global localisation.
See ``_base`` for the choices the paper leaves open (range gate, invalid
readings, recovery).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from deeplocnet.runtime._base import F32, PARAMETERS_DOC, FilterBase
from deeplocnet.runtime.measurement import pair_loglik


class ParticleFilter(FilterBase):
    __doc__ = (
        "Particle filter over a known AP map: ``predict(delta)``, ``update(rssi_dbm)``, "
        "``estimate() -> (mean, cov)``.\n" + PARAMETERS_DOC
    )

    def _measure(self, idx: NDArray[np.intp], dr: NDArray[np.float32]) -> None:
        k = idx.size
        de_buf, ll_buf, *work = self._pair
        ap = self.aps[idx].T.astype(F32)                      # (dim, k)
        de = self._distances([ap[a][:, None] for a in range(self.dim)], k, de_buf, work[0])
        var = self._var32[idx][:, None]                       # (k, 1)
        ll = pair_loglik(self.measurement, de, dr, var, ll_buf[:k], [w[:k] for w in work], self.rng)
        np.add.reduce(ll, axis=0, out=self._ll32)
