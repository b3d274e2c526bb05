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
less; p_LOS is floored at 0.05, so r grows at most 20x). The importance weight
uses S with r = sigma^2 and includes the Gaussian's ``-log S / 2`` (relative to
sigma^2), so a particle is not rewarded for an uncertain map; pairs that hc
(or the optional range gate) drops neither weigh nor update the map. S is
floored at sigma^2 (float32 round-off in the rank-1 downdate of P must not
make it smaller); after the downdate the diagonal is floored and every
off-diagonal clipped to ``sqrt(P_aa P_bb)`` (float32 cancellation must not
leave P indefinite), and AP means are kept inside the walking bounds widened
to the prior map's 5-sigma box. (The first version added the ``-log S / 2`` term also for
pairs hc had dropped, and a second time in mix, whose LOS density already
carries it; tests/test_runtime_measurement.py now checks weights and maps
against a per-particle loop.)

``hc_nlos="branch"`` (PARAMETERS_DOC; dB likelihood, mode hc; default ``"drop"``): a pair the
classifier calls NLOS is weighed by the model's NLOS branch, ``log N(z + L; 0, HPH^T +
nlos_var)``, instead of giving 0 (sc's mixture with p_LOS replaced by the hard call), and
still does not update the map. Why: a dropped pair's 0 is more than a kept pair's log-density
at any residual, so "drop" favours particles from which many pairs look NLOS (on the realistic
preset's tuning layouts FS-HC 2.63 -> 2.23 m with the branch; docs/RESULTS.md, "Realistic
preset").

The per-AP EKF state is float32: means and covariances stored packed (the
dim (dim+1)/2 distinct entries; tests/test_runtime_fastslam_state.py checks
an update against a float64 loop). The range update works through the
heard APs in chunks of at most ``CHUNK_PAIRS`` pairs (``rows`` AP rows: the
work buffers, the pair buffers and the classifier's scratch are sized for
one chunk, not for all M), and resampling gathers one (M, N) component at a
time through a single spare buffer, so 3000 particles x 45 APs in 3D hold
about 11 MiB, the classifier's scratch included (the classifier's table on
top: bench ``memory.fs.sc.3d.n3000.m45``). The dB update (``likelihood="db"``)
is not chunked: the scan's device offset couples its APs.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deeplocnet.runtime import _checks, db_likelihood
from deeplocnet.runtime._base import F32, PARAMETERS_DOC, FilterBase
from deeplocnet.runtime.measurement import pair_loglik

# smallest AP-particle range used for the Jacobian (the direction is undefined at 0)
MIN_RANGE_M = 0.1
# floor for covariance diagonals: the rank-1 downdate can round below zero in float32
MIN_AP_VARIANCE_M2 = 1e-4
# lowest p_LOS used to inflate r in sc/mix (caps the inflation at 20x)
MIN_P_LOS = 0.05
# (AP, particle) pairs per chunk of the range update: 16 AP rows at 3000 particles, 1.1 MiB of
# work buffers a chunk; a step costs about what it did in one piece (bench.candidates fs.chunk
# rows: 1.04x at 3000 x 20 2D, two chunks; 0.99x at 3000 x 45 3D, three; one loaded run)
CHUNK_PAIRS = 49_152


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
    __doc__ = (
        "FastSLAM 1.0 over a prior AP map: ``predict``, ``update``, ``estimate``, "
        "``ap_estimates() -> (means, covs)``.\n" + PARAMETERS_DOC +
        "    ap_std : prior std of each AP's position in metres, a scalar or ``(M,)``.\n"
        "Attribute ``refine_map`` (bool, default True): when False, ``update`` weighs each\n"
        "particle on its map's means taken as exact (S = sigma^2: a ParticleFilter's weights\n"
        "on that map) and leaves the maps unchanged; set it True again to refine them.\n"
    )
    refine_map: bool
    _n_pair_buffers = 6

    def __init__(self, aps: ArrayLike, *, ap_std: ArrayLike = 1.0, **options: Any) -> None:
        """``options``: every keyword of :class:`ParticleFilter` (PARAMETERS_DOC), keyword-only."""
        _checks.per_item("ap_std", ap_std, _checks.points("aps", aps).shape[0],
                         _checks.MAX_STD_M)                              # before any allocation
        super().__init__(aps, **options)
        d, m, n = self.dim, self.n_aps, self.n_particles
        self._pk = packed_index(d)
        n_packed = d * (d + 1) // 2
        std = _checks.per_item("ap_std", ap_std, m, _checks.MAX_STD_M)
        self._mu = np.empty((d, m, n), dtype=F32)
        self._mu[...] = self.aps.T[:, :, None]
        self._cov = np.zeros((n_packed, m, n), dtype=F32)
        for a in range(d):
            self._cov[self._pk[a][a]] = (std**2)[:, None]
        rows = self._pair_rows(m, n)                    # as _base sized the pair buffers
        # work: one chunk of heard APs' maps, packed in the first k rows
        self._mu_w = np.empty((d, rows, n), dtype=F32)
        self._cov_w = np.empty((n_packed, rows, n), dtype=F32)
        self._dir = np.empty((d, rows, n), dtype=F32)   # H, one row per axis
        self._ph = np.empty((d, rows, n), dtype=F32)    # P H^T
        self._spare = np.empty((m, n), dtype=F32)       # resampling target, one component at a time
        self._ll_part = np.empty(n if rows < m else 0, dtype=F32)   # a later chunk's log-likelihood
        self._initial_std = std
        self.refine_map = True                          # see the class docstring
        # AP means stay inside the walking bounds and the prior map's 5-sigma box: with extreme
        # settings (a 10 km prior std and a 1 cm ranging std, say) the linearised update of an
        # ill-conditioned P can throw a mean arbitrarily far, and float32 squares overflow at 1e19
        pad = 5.0 * float(std.max())
        self._map_lo = np.minimum(self.bounds[0], self.aps.min(axis=0) - pad).astype(F32)
        self._map_hi = np.maximum(self.bounds[1], self.aps.max(axis=0) + pad).astype(F32)

    def _arrays(self) -> list[NDArray[Any]]:
        return [*super()._arrays(), self._mu, self._cov, self._mu_w, self._cov_w, self._dir,
                self._ph, self._spare, self._ll_part, self._initial_std, self._map_lo, self._map_hi]

    def _pair_rows(self, m: int, n: int) -> int:
        if self.db is not None:       # the dB update couples a scan's APs (its offset): one piece
            return super()._pair_rows(m, n)
        return max(1, min(m, CHUNK_PAIRS // n))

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

    def particle_maps(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Every particle's AP map: means ``(N, M, dim)`` and covariances ``(N, M, dim, dim)`` (copies)."""
        d, pk = self.dim, self._pk
        means = np.ascontiguousarray(self._mu.transpose(2, 1, 0), dtype=np.float64)
        covs = np.empty((self.n_particles, self.n_aps, d, d))
        for a in range(d):
            for b in range(d):
                covs[:, :, a, b] = self._cov[pk[a][b]].T
        return means, covs

    def _reset_maps(self) -> None:
        self._mu[...] = self.aps.T[:, :, None]
        self._cov.fill(0.0)
        for a in range(self.dim):
            self._cov[self._pk[a][a]] = (self._initial_std**2)[:, None]

    def _gather_cov(self, idx: NDArray[np.intp], cov: NDArray[np.float32]) -> None:
        """The heard APs' packed covariances into the work rows ``cov``; zeros while
        ``refine_map`` is off (each particle's map means taken as exact, as a ParticleFilter)."""
        if not self.refine_map:
            cov.fill(0.0)
            return
        for c in range(len(self._cov)):
            np.take(self._cov[c], idx, axis=0, out=cov[c], mode="clip")

    def _ekf_write(self, idx: NDArray[np.intp], mu: NDArray[np.float32], cov: NDArray[np.float32],
                   ph: NDArray[np.float32], nu: NDArray[np.float32], inv_s: NDArray[np.float32],
                   tmp: NDArray[np.float32]) -> None:
        """The EKF step both likelihoods share, in place on the heard APs' work rows:
        ``m += P H^T nu`` (``nu`` already divided by S_r, 0 for dropped pairs), kept in the map
        box; ``P -= (P H^T)(P H^T)^T / S_r`` with the diagonal floored; ``|P_ab| <= sqrt(P_aa
        P_bb)`` (Cauchy-Schwarz, which a covariance obeys: float32 cancellation in the downdate,
        with a prior variance many orders above sigma^2, can otherwise leave P indefinite and
        the next updates amplify it without bound); then the means and packed covariances are
        written back into the state."""
        d, pk = self.dim, self._pk
        for a in range(d):
            np.multiply(ph[a], nu, out=tmp)
            mu[a] += tmp
            np.clip(mu[a], self._map_lo[a], self._map_hi[a], out=mu[a])
        for a in range(d):
            for b in range(a, d):
                np.multiply(ph[a], ph[b], out=tmp)
                tmp *= inv_s
                cov[pk[a][b]] -= tmp
            np.maximum(cov[pk[a][a]], F32(MIN_AP_VARIANCE_M2), out=cov[pk[a][a]])
        for a in range(d):
            for b in range(a + 1, d):
                np.multiply(cov[pk[a][a]], cov[pk[b][b]], out=tmp)
                np.sqrt(tmp, out=tmp)
                np.minimum(cov[pk[a][b]], tmp, out=cov[pk[a][b]])
                np.negative(tmp, out=tmp)
                np.maximum(cov[pk[a][b]], tmp, out=cov[pk[a][b]])
        for a in range(d):
            self._mu[a][idx] = mu[a]
        for c in range(len(self._cov)):
            self._cov[c][idx] = cov[c]

    def _measure(self, idx: NDArray[np.intp], dr: NDArray[np.float32]) -> None:
        rows, k = self._mu_w.shape[1], idx.size
        if k <= rows:
            self._measure_rows(idx, dr, self._ll32)
            return
        n_chunks = -(-k // rows)
        size = -(-k // n_chunks)                            # balanced: 45 APs in 16-row chunks: 3 x 15
        for c0 in range(0, k, size):
            part = slice(c0, c0 + size)
            # the chunks' pair draws (sc) come from the generator in the same order as in one piece
            self._measure_rows(idx[part], dr[part], self._ll32 if c0 == 0 else self._ll_part)
            if c0:
                self._ll32 += self._ll_part

    def _measure_rows(self, idx: NDArray[np.intp], dr: NDArray[np.float32], ll_out: NDArray[np.float32],
                      ) -> None:
        """One chunk of heard APs (at most the work buffers' rows): ``ll_out`` <- its log-likelihood."""
        k, d, pk = idx.size, self.dim, self._pk
        # the heard APs' maps, gathered row by row into contiguous work rows
        mu = self._mu_w[:, :k]
        cov = self._cov_w[:, :k]
        for a in range(d):
            np.take(self._mu[a], idx, axis=0, out=mu[a], mode="clip")
        self._gather_cov(idx, cov)
        h_buf, ll_buf, s_buf, nu_buf, r_buf, u_buf = self._pair
        tmp = ll_buf[:k]                                    # scratch until pair_loglik
        h = self._distances([mu[a] for a in range(d)], k, h_buf, nu_buf)
        np.maximum(h, F32(MIN_RANGE_M), out=h)
        H, ph = self._dir[:, :k], self._ph[:, :k]
        for a in range(d):
            np.subtract(mu[a], self._pos32[a], out=H[a])
            H[a] /= h
        for a in range(d):                                  # P H^T
            np.multiply(cov[pk[a][0]], H[0], out=ph[a])
            for b in range(1, d):
                np.multiply(cov[pk[a][b]], H[b], out=tmp)
                ph[a] += tmp
        s = s_buf[:k]
        np.multiply(ph[0], H[0], out=s)
        for a in range(1, d):
            np.multiply(ph[a], H[a], out=tmp)
            s += tmp                                        # H P H^T
        np.maximum(s, F32(0.0), out=s)                      # >= 0 in exact arithmetic
        var = self._var32[idx][:, None]                     # (k, 1), floored
        s += var                                            # S
        # importance weight: the mode's likelihood with variance S, normalised
        # relative to sigma^2 (pair_loglik's var_ref); dropped pairs give 0
        ll = pair_loglik(self.measurement, h, dr, s, ll_buf[:k],
                         [r_buf[:k], nu_buf[:k], u_buf[:k]], self.rng, var_ref=var)
        np.add.reduce(ll, axis=0, out=ll_out)
        if not self.refine_map:
            return
        tmp = ll_buf[:k]                                    # free again
        p, mask, u = r_buf[:k], nu_buf[:k], u_buf[:k]       # p_LOS and the kept-pair mask
        # EKF update with r = sigma^2 / g: g = 1 (nc), LOS mask (hc), p_LOS (sc, mix), 0 if dropped
        gain = p
        if self.mode in ("nc", "hc"):
            np.copyto(gain, mask)
        else:
            # a user classifier's NaN p_LOS must not reach the map: that pair is dropped from the
            # update (its weight is NaN, so -inf, already); p_LOS is clipped to [MIN_P_LOS, 1]
            np.equal(p, p, out=tmp)                         # 0 where p_LOS is NaN
            mask *= tmp
            np.fmax(p, F32(MIN_P_LOS), out=gain)            # fmax: NaN -> MIN_P_LOS, masked out above
            np.fmin(gain, F32(1.0), out=gain)
            gain *= mask
        # 1 / S_r with S_r = HPH^T + sigma^2 / g; where g == 0 the update is skipped
        s -= var
        np.maximum(gain, F32(1e-12), out=u)
        np.divide(var, u, out=u)
        s += u
        np.reciprocal(s, out=s)
        s *= mask                                           # 0 where the pair was dropped
        nu = u
        np.subtract(dr, h, out=nu)                          # innovation
        nu *= s                                             # (dr - h) / S_r
        self._ekf_write(idx, mu, cov, ph, nu, s, tmp)

    def _measure_db(self, idx: NDArray[np.intp], r: NDArray[np.float64]) -> None:
        """The dB likelihood with the EKF in dB: h = ref - 10 n log10 max(|m - x|, d_min),
        H = dh/dm = -10 n / ln 10 (m - x) / |m - x|^2 (0 inside the clamp, where h is flat),
        S = H P H^T + var, the innovation the offset-corrected residual z (plus the expected
        NLOS loss (1 - p) L in sc/mix), r = var / g as the range modes."""
        db = self.db
        assert db is not None
        k, d, pk = idx.size, self.dim, self._pk
        mu = self._mu_w[:, :k]
        cov = self._cov_w[:, :k]
        for a in range(d):
            np.take(self._mu[a], idx, axis=0, out=mu[a], mode="clip")
        self._gather_cov(idx, cov)
        h_buf, e_buf, p_buf, out, t, u = (b[:k] for b in self._pair)
        h = self._distances([mu[a] for a in range(d)], k, h_buf, u)
        e = db_likelihood.residual(db, idx, r, h, e_buf)
        # kappa = -10 n / (ln 10 max(h, d_min)^2), 0 where h < d_min
        np.maximum(h, F32(db.min_distance_m), out=out)
        np.square(out, out=out)
        np.reciprocal(out, out=out)
        out *= (-db.cn[idx])[:, None]
        np.greater_equal(h, F32(db.min_distance_m), out=u)
        out *= u
        H, ph = self._dir[:, :k], self._ph[:, :k]
        for a in range(d):
            np.subtract(mu[a], self._pos32[a], out=H[a])
            H[a] *= out
        for a in range(d):                                  # P H^T
            np.multiply(cov[pk[a][0]], H[0], out=ph[a])
            for b in range(1, d):
                np.multiply(cov[pk[a][b]], H[b], out=u)
                ph[a] += u
        hph = t
        np.multiply(ph[0], H[0], out=hph)
        for a in range(1, d):
            np.multiply(ph[a], H[a], out=u)
            hph += u
        np.maximum(hph, F32(0.0), out=hph)                  # >= 0 in exact arithmetic
        var = db.var[idx][:, None]                          # (k, 1), floored
        inv_s, inv_sn = H[0], H[1]                          # H is spent: its rows hold 1/S, 1/S_nlos
        np.add(hph, var, out=inv_s)
        np.reciprocal(inv_s, out=inv_s)
        np.add(hph, F32(db.nlos_var), out=inv_sn)
        np.reciprocal(inv_sn, out=inv_sn)
        if self.mode != "nc":
            self._p_los(h, e, idx, r, inv_s, p_buf, u)
        db_likelihood.loglik(db, self._loglik_mode, e, p_buf, inv_s, inv_sn, var, out,
                             t, u, self._nwork, self._ll32)
        if not self.refine_map:
            return
        if self._hc_branch:                                 # hc's kept-pair mask: the LOS calls
            np.greater_equal(p_buf, F32(0.5), out=t)        # (mix clipped p to 1e-6, 1 - 1e-6)
        nu, p, mask = e, p_buf, t                           # e is now z, the corrected residual
        if self.mode in ("nc", "hc"):
            gain = u
            np.copyto(gain, mask)
        else:
            np.subtract(F32(1.0), p, out=u)                 # p was clipped to [1e-6, 1 - 1e-6]
            u *= F32(db.nlos_loss_db)
            nu += u                                         # E[z | the mixture] = -(1 - p) L
            np.equal(nu, nu, out=mask)                      # 0 where a NaN p_LOS reached nu
            gain = u
            np.fmax(p, F32(MIN_P_LOS), out=gain)            # fmax: NaN -> MIN_P_LOS, masked out
            np.fmin(gain, F32(1.0), out=gain)
            gain *= mask
            if not np.isfinite(np.add.reduce(nu, axis=None)):
                np.nan_to_num(nu, copy=False, nan=0.0)      # rare: a user classifier's NaN
        # 1 / S_r with S_r = HPH^T + var / g; where g == 0 the update is skipped
        inv_sr = out
        np.reciprocal(inv_s, out=inv_sr)
        inv_sr -= var                                       # HPH^T again
        np.maximum(gain, F32(1e-12), out=gain)
        np.divide(var, gain, out=gain)
        inv_sr += gain
        np.reciprocal(inv_sr, out=inv_sr)
        inv_sr *= mask
        nu *= inv_sr
        tmp = u
        self._ekf_write(idx, mu, cov, ph, nu, inv_sr, tmp)

    def _gather(self, idx: NDArray[np.intp]) -> None:
        super()._gather(idx)
        # one (M, N) component at a time through the spare: not a second copy of the maps
        for state in (self._mu, self._cov):
            for c in range(state.shape[0]):
                np.take(state[c], idx, axis=1, out=self._spare, mode="clip")
                np.copyto(state[c], self._spare)

    def _reinit_particles(self, chosen: NDArray[np.intp], fresh: NDArray[np.float64]) -> None:
        super()._reinit_particles(chosen, fresh)
        self._mu[:, :, chosen] = self.aps.T[:, :, None]
        self._cov[:, :, chosen] = 0.0
        for a in range(self.dim):
            self._cov[self._pk[a][a]][:, chosen] = (self._initial_std**2)[:, None]
