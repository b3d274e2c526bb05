"""Particle filter for a known AP map (the paper's PF), fixed size, log-domain.

    pf = ParticleFilter(aps, n_particles=3000, mode="sc", classifier=clf,
                        measurement_std=5.0, motion_std=0.4,
                        initial_position=start, seed=0)
    pf.predict([dx, dy]); pf.update(rssi); mean, cov = pf.estimate()

``aps`` ``(M, dim)`` metres; ``update`` takes ``(M,)`` dBm with NaN for APs
not heard. Modes: nc, hc, sc (the paper) and mix (see measurement.py).
Without ``initial_position`` the particles start uniform over ``bounds``
(default: the APs' box padded by ``sensing_range``): global localisation.
"""

from __future__ import annotations

import numpy as np
from deeplocnet.runtime._base import F32, FilterBase
from deeplocnet.runtime.measurement import pair_loglik
from numpy.typing import NDArray


class ParticleFilter(FilterBase):
    __doc__ = __doc__

    def _measure(self, idx: NDArray[np.intp], dr: NDArray[np.float64]) -> None:
        k = idx.size
        de_buf, ll_buf, *work = self._pair
        ap = self.aps[idx].T[:, :, None].astype(F32)          # (dim, k, 1)
        de = self._distances(ap, k, de_buf, work[0])
        var = (self.measurement_std[idx] ** 2).astype(F32)[:, None]
        ll = pair_loglik(self.measurement, de, dr.astype(F32)[:, None], var,
                         ll_buf[:k], [w[:k] for w in work], self.rng)
        np.add.reduce(ll, axis=0, dtype=np.float64, out=self._ll)
