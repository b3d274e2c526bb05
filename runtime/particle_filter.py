"""Particle filter for a known AP map (the paper's PF), fixed size, log-domain.

    pf = ParticleFilter(aps, n_particles=3000, mode="sc", classifier=clf,
                        measurement_std=5.0, motion_std=0.4,
                        initial_position=start, seed=0)
    pf.predict([dx, dy]); pf.update(rssi); mean, cov = pf.estimate()
    pf.reset(initial_position=None)     # start again (uniform over the bounds)

``aps`` ``(M, dim)`` metres; ``update`` takes ``(M,)`` dBm with NaN for APs
not heard. Modes: nc, hc, sc (the paper) and mix (see measurement.py).
Real buildings (issue 13): ``pose=True`` (runtime/pose.py; ``predict_odometry``,
``predict_step``, ``estimate_heading``), ``floor_map=FloorMap(...)`` with
``wall_penalty``, ``likelihood="db"`` (runtime/db_likelihood.py; with it ``hc_nlos="branch"``
weighs hc's NLOS calls by the NLOS branch instead of dropping them, as FastSLAM does)::

    pf = ParticleFilter(apmap.positions, mode="mix", classifier=clf, likelihood="db",
                        ref_dbm=apmap.ref_dbm, path_loss_exponent=apmap.exponent,
                        db_std=apmap.residual_std_db, pose=True, floor_map=fm, seed=0)
    pf.predict_odometry(forward, left, dtheta); pf.update(rssi); pf.estimate_heading()

Without ``initial_position`` the particles start uniform over ``bounds``
(default: the APs' box padded by ``sensing_range``): global localisation.
See ``_base`` for the choices the paper leaves open (range gate, invalid
readings, recovery).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from deeplocnet.runtime import db_likelihood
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

    def _measure_db(self, idx: NDArray[np.intp], r: NDArray[np.float64]) -> None:
        db = self.db
        assert db is not None
        k = idx.size
        de_buf, e_buf, p_buf, t_buf, u_buf = (b[:k] for b in self._pair)
        ap = self.aps[idx].T.astype(F32)                      # (dim, k)
        de = self._distances([ap[a][:, None] for a in range(self.dim)], k, de_buf, t_buf)
        e = db_likelihood.residual(db, idx, r, de, e_buf)
        inv_var = (F32(1.0) / db.var[idx])[:, None]           # (k, 1)
        inv_varn = np.full((k, 1), 1.0 / db.nlos_var, dtype=F32)
        if self.mode != "nc":
            self._p_los(de, e, idx, r, inv_var, p_buf, u_buf)
        # de's buffer is free from here: the per-pair log-likelihoods go there
        db_likelihood.loglik(db, self._loglik_mode, e, p_buf, inv_var, inv_varn, None, de_buf, t_buf, u_buf,
                             self._nwork, self._ll32, uniform=db.var_uniform)
