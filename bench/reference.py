"""Baselines kept beside the benchmarks: what the runtime is measured against.

    ref = ReferenceFilter(aps, n_particles=3000, mode="sc", classifier=clf, slam=False, seed=0,
                          initial_position=start)
    ref.predict(delta); ref.update(rssi)

``ReferenceFilter`` is the plain-numpy way to write the same filters
(PF, or FastSLAM with ``slam=True``): straightforward vectorisation over
``(N, k)`` pairs in float64, ``(N, M, dim)`` AP means and full ``(N, M, dim,
dim)`` covariances, ``einsum`` for the EKF, fresh arrays every step, fancy
indexing to resample. No tuning, on purpose: it is the "obvious" version.
It computes the same model as the runtime (nc / hc / sc, NOTES errata 3-5).

``paper_pair_call`` is one step of the paper's design as Algorithm 1 reads:
network D called once per particle-AP pair. It is far too slow to run whole;
the benchmark times a sample of calls and extrapolates (and says so).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray


class ReferenceFilter:
    """Plain-numpy PF / FastSLAM with the same measurement model as the runtime."""

    def __init__(
        self, aps: ArrayLike, *, n_particles: int, mode: str, classifier: Any = None, slam: bool = False,
        measurement_std: float = 5.0, motion_std: float = 0.4, ap_std: float = 3.0,
        sensing_range: float = 15.0, initial_position: ArrayLike, initial_std: float = 1.0,
        seed: int = 0,
    ) -> None:
        from deeplocnet.runtime import RangingModel

        self.aps = np.asarray(aps, dtype=np.float64)
        m, d = self.aps.shape
        self.n, self.mode, self.clf, self.slam = n_particles, mode, classifier, slam
        self.sigma, self.motion_std, self.R = measurement_std, motion_std, sensing_range
        self.rng = np.random.default_rng(seed)
        self.ranging = RangingModel()
        start = np.asarray(initial_position, dtype=np.float64)
        self.x = start + initial_std * self.rng.standard_normal((n_particles, d))
        self.logw = np.zeros(n_particles)
        if slam:
            self.mu = np.tile(self.aps, (n_particles, 1, 1))                     # (N, M, d)
            self.P = np.tile(np.eye(d) * ap_std**2, (n_particles, m, 1, 1))      # (N, M, d, d)

    @property
    def nbytes(self) -> int:
        arrays = [self.x, self.logw] + ([self.mu, self.P] if self.slam else [])
        return sum(int(a.nbytes) for a in arrays)

    def predict(self, delta: ArrayLike) -> None:
        self.x = self.x + np.asarray(delta) + self.rng.normal(0.0, self.motion_std, self.x.shape)

    def update(self, rssi: ArrayLike) -> None:
        r = np.asarray(rssi, dtype=np.float64)
        heard = np.flatnonzero(~np.isnan(r))
        dr = self.ranging.distance(r[heard])[None, :]                           # (1, k)
        if self.slam:
            diff = self.mu[:, heard] - self.x[:, None, :]                        # (N, k, d)
            h = np.maximum(np.linalg.norm(diff, axis=2), 0.1)
            H = diff / h[..., None]
            P = self.P[:, heard]
            PH = np.einsum("nkab,nkb->nka", P, H)
            S = np.einsum("nka,nka->nk", H, PH) + self.sigma**2
            de, var = h, S
        else:
            de = np.linalg.norm(self.x[:, None, :] - self.aps[heard][None], axis=2)
            var = np.full(de.shape, self.sigma**2)
        p = np.ones(de.shape)
        if self.mode != "nc":
            probs = self.clf.predict_proba(de.ravel(), np.broadcast_to(dr, de.shape).ravel())
            p = probs[:, 0].reshape(de.shape).astype(np.float64)
        dz = np.abs(dr - de)
        if self.mode == "sc":
            dn = self.R + 3.0 * self.rng.standard_normal(de.shape)
            dz = p * dz + (1 - p) * np.abs(dr - dn)
        ll = -0.5 * dz**2 / var
        if self.mode == "hc":
            ll = np.where(p >= 0.5, ll, 0.0)
        if self.slam:
            ll = ll - 0.5 * np.log(var / self.sigma**2)
            gain = {"nc": np.ones(de.shape), "hc": (p >= 0.5) * 1.0, "sc": np.maximum(p, 0.05)}[self.mode]
            Sr = S - self.sigma**2 + self.sigma**2 / np.maximum(gain, 1e-12)
            K = np.where(gain[..., None] > 0, PH / Sr[..., None], 0.0)
            self.mu[:, heard] = self.mu[:, heard] + K * (dr - h)[..., None]
            self.P[:, heard] = P - np.einsum("nka,nkb->nkab", K, PH)
        self.logw = self.logw + ll.sum(axis=1)
        self._normalise_and_resample()

    def _normalise_and_resample(self) -> None:
        w = np.exp(self.logw - self.logw.max())
        w = w / w.sum()
        if 1.0 / np.sum(w**2) < 0.5 * self.n:
            cdf = np.cumsum(w)
            cdf[-1] = 1.0
            idx = np.searchsorted(cdf, (np.arange(self.n) + self.rng.random()) / self.n)
            self.x = self.x[idx]
            if self.slam:
                self.mu, self.P = self.mu[idx], self.P[idx]
            self.logw = np.zeros(self.n)
        else:
            self.logw = np.log(w)

    def estimate(self) -> NDArray[np.float64]:
        w = np.exp(self.logw - self.logw.max())
        return np.asarray((w / w.sum()) @ self.x)


def paper_pair_call(mlp: Any, de: float, dr: float) -> float:
    """One network-D evaluation for one particle-AP pair (Algorithm 1, line by line)."""
    return float(mlp.p_los(np.array([de], np.float32), np.array([dr], np.float32))[0])
