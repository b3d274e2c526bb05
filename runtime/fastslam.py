"""FastSLAM 1.0 for a roughly known AP map: per particle, one range-only EKF per AP.

    fs = FastSLAM(aps=prior_positions, ap_std=3.0, n_particles=3000, mode="sc",
                  classifier=clf, measurement_std=5.0, initial_position=start, seed=0)
    fs.predict(delta); fs.update(rssi); mean, cov = fs.estimate()
    ap_means, ap_covs = fs.ap_estimates()          # (M, dim), (M, dim, dim)

Per heard AP j and particle n, with AP mean m and covariance P (the EKF):

    h = |m - x|,  H = (m - x)^T / h,  S = H P H^T + r
    weight  *= the mode's likelihood of the innovation dr - h with variance S
    K = P H^T / S,  m += K (dr - h),  P -= K S K^T

where r = sigma^2 (nc), the same for LOS pairs and no update for NLOS (hc),
and sigma^2 / p_LOS for sc and mix (a reading suspected of NLOS moves the map
less). Covariances are stored packed (the dim (dim+1)/2 distinct entries) in
float32, which keeps 3000 particles x 45 APs in 3D well under 24 MiB.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from deeplocnet.runtime import _checks
from deeplocnet.runtime._base import F32, FilterBase
from deeplocnet.runtime.measurement import pair_loglik
from numpy.typing import ArrayLike, NDArray

# smallest AP-particle range used for the Jacobian (the direction is undefined at 0)
MIN_RANGE_M = 0.1
# floor for covariance diagonals: the rank-1 downdate can round below zero in float32
MIN_VARIANCE_M2 = 1e-4
# lowest p_LOS used to inflate r in sc/mix (caps the inflation at 20x)
MIN_P_LOS = 0.05


def packed_index(dim: int) -> list[list[int]]:
    """``idx[a][b]``: where entry (a, b) of a symmetric dim x dim matrix is stored."""
    idx = [[0] * dim for _ in range(dim)]
    k = 0
    for a in range(dim):
        for b in range(a, dim):
            idx[a][b] = idx[b][a] = k
            k += 1
    return idx


class FastSLAM(FilterBase):
    __doc__ = __doc__
    _n_pair_buffers = 6

    def __init__(self, aps: ArrayLike, *, ap_std: ArrayLike = 1.0, **kwargs: Any) -> None:
        super().__init__(aps, **kwargs)
        d, m, n = self.dim, self.n_aps, self.n_particles
        self._pk = packed_index(d)
        n_packed = d * (d + 1) // 2
        std = _checks.per_item("ap_std", ap_std, m)
        self._mu = np.empty((d, m, n), dtype=F32)
        self._mu[...] = self.aps.T[:, :, None]
        self._cov = np.zeros((n_packed, m, n), dtype=F32)
        for a in range(d):
            self._cov[self._pk[a][a]] = (std**2)[:, None]
        # work: the heard APs' maps, packed in the first k rows; also the
        # resampling target (resampling runs after the update is done with them)
        self._mu_w = np.empty_like(self._mu)
        self._cov_w = np.empty_like(self._cov)
        self._dir = np.empty((d, m, n), dtype=F32)      # H, one row per axis
        self._ph = np.empty((d, m, n), dtype=F32)       # P H^T
        self._initial_std = std

    def _arrays(self) -> list[NDArray[Any]]:
        return [*super()._arrays(), self._mu, self._cov, self._mu_w, self._cov_w,
                self._dir, self._ph]

    def ap_estimates(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Weighted AP means ``(M, dim)`` and covariances ``(M, dim, dim)`` over particles."""
        d, w = self.dim, self.w
        mu = self._mu.astype(np.float64)
        mean = (mu @ w).T                                   # (M, dim)
        centred = mu - mean.T[:, :, None]
        cov = np.einsum("amn,bmn,n->mab", centred, centred, w)
        for a in range(d):
            for b in range(d):
                cov[:, a, b] += self._cov[self._pk[a][b]].astype(np.float64) @ w
        return mean, cov

    def _measure(self, idx: NDArray[np.intp], dr64: NDArray[np.float64]) -> None:
        k, d, pk = idx.size, self.dim, self._pk
        mu = np.take(self._mu, idx, axis=1, out=self._mu_w[:, :k], mode="clip")
        cov = np.take(self._cov, idx, axis=1, out=self._cov_w[:, :k], mode="clip")
        h_buf, ll_buf, s_buf, nu_buf, r_buf, u_buf = self._pair
        h = self._distances(mu, k, h_buf, nu_buf)
        np.maximum(h, F32(MIN_RANGE_M), out=h)
        H, ph = self._dir[:, :k], self._ph[:, :k]
        for a in range(d):
            np.subtract(mu[a], self._pos[a], out=H[a])
            H[a] /= h
        for a in range(d):                                  # P H^T
            np.multiply(cov[pk[a][0]], H[0], out=ph[a])
            for b in range(1, d):
                ph[a] += cov[pk[a][b]] * H[b]
        s = s_buf[:k]
        np.multiply(ph[0], H[0], out=s)
        for a in range(1, d):
            s += ph[a] * H[a]                               # H P H^T
        dr = dr64.astype(F32)[:, None]
        var = (self.measurement_std[idx] ** 2).astype(F32)[:, None]
        s += var                                            # S
        # importance weight: the mode's likelihood with the predicted variance S,
        # plus -log(S / sigma^2) / 2 so particles whose map is uncertain are not favoured
        ll = pair_loglik(self.measurement, h, dr, s, ll_buf[:k],
                         [r_buf[:k], nu_buf[:k], u_buf[:k]], self.rng)
        p = r_buf[:k]                                       # p_LOS, left by pair_loglik
        t = nu_buf[:k]
        np.divide(s, var, out=t)
        np.log(t, out=t)
        t *= F32(-0.5)
        ll += t
        np.add.reduce(ll, axis=0, dtype=np.float64, out=self._ll)
        # EKF update with r = sigma^2 / g, g = 1 (nc), LOS mask (hc), p_LOS (sc, mix)
        gain = p
        if self.mode == "nc":
            gain.fill(1.0)
        elif self.mode == "hc":
            np.greater_equal(p, F32(0.5), out=gain)
        else:
            np.maximum(p, F32(MIN_P_LOS), out=gain)
        # 1 / S_r with S_r = HPH^T + sigma^2 / g; where g == 0 the update is skipped
        s -= var
        np.divide(var, np.maximum(gain, F32(1e-12), out=t), out=t)
        s += t
        np.reciprocal(s, out=s)
        np.greater(gain, F32(0.0), out=t)
        s *= t                                              # 0 where hc dropped the pair
        nu = t
        np.subtract(dr, h, out=nu)                          # innovation
        nu *= s                                             # (dr - h) / S_r
        for a in range(d):
            mu[a] += ph[a] * nu                             # m += P H^T (dr - h) / S_r
        for a in range(d):                                  # P -= (P H^T)(P H^T)^T / S_r
            for b in range(a, d):
                cov[pk[a][b]] -= ph[a] * ph[b] * s
            np.maximum(cov[pk[a][a]], F32(MIN_VARIANCE_M2), out=cov[pk[a][a]])
        self._mu[:, idx] = mu
        self._cov[:, idx] = cov

    def _gather(self, idx: NDArray[np.intp]) -> None:
        super()._gather(idx)
        np.take(self._mu, idx, axis=2, out=self._mu_w, mode="clip")
        np.take(self._cov, idx, axis=2, out=self._cov_w, mode="clip")
        self._mu, self._mu_w = self._mu_w, self._mu
        self._cov, self._cov_w = self._cov_w, self._cov

    def _reinit_particles(self, chosen: NDArray[np.intp], fresh: NDArray[np.float64]) -> None:
        super()._reinit_particles(chosen, fresh)
        self._mu[:, :, chosen] = self.aps.T[:, :, None]
        self._cov[:, :, chosen] = 0.0
        for a in range(self.dim):
            self._cov[self._pk[a][a]][:, chosen] = (self._initial_std**2)[:, None]
