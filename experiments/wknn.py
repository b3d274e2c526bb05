"""WKNN fingerprinting: the baseline an AP-map filter has to beat.

    fp = WKNN.from_traces(survey_traces, k=5, missing_dbm=-100.0)
    xy = fp.locate(trace.wifi.matrix(fp.vocab))     # (S, 2), NaN rows for scans hearing nothing known

Fingerprints are the survey's scans (fresh readings only, the reader's
``matrix(vocab, fresh_only=True)``) at the phone's position at scan time
(waypoints interpolated in time; scans outside the waypoints' span dropped).
A query is compared with every fingerprint by the Euclidean distance in dBm
over the survey's whole BSSID vocabulary, a BSSID not heard counting as
``missing_dbm`` on either side; the ``k`` nearest are averaged with weights
``1 / (distance + eps)`` (inverse distance in signal space).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deeplocnet.sites.apmap_calibration import interpolate_positions

# eps in the inverse-distance weights, dB: an exact match must not divide by zero
EPS_DB = 1e-6


class WKNN:
    """Weighted k-nearest-neighbour fingerprinting over dBm vectors.

    fingerprints : ``(F, V)`` dBm, NaN = not heard; positions ``(F, 2)`` m;
    vocab : the V BSSIDs (columns). ``k`` > 0; ``missing_dbm`` fills NaN.
    """

    def __init__(self, fingerprints: ArrayLike, positions: ArrayLike, vocab: Sequence[str], *, k: int = 5,
                 missing_dbm: float = -100.0) -> None:
        fp = np.asarray(fingerprints, dtype=np.float64)
        pos = np.asarray(positions, dtype=np.float64)
        if fp.ndim != 2 or fp.shape[1] != len(vocab):
            raise ValueError(
                f"fingerprints has shape {fp.shape}, must be (F, {len(vocab)}) (one column per BSSID)")
        if pos.shape != (fp.shape[0], 2) or not np.all(np.isfinite(pos)):
            raise ValueError(f"positions has shape {pos.shape}, must be finite ({fp.shape[0]}, 2)")
        if fp.shape[0] == 0:
            raise ValueError("no fingerprints: the survey has no fresh scan between two waypoints")
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k <= 0:
            raise ValueError(f"k == {k!r}, must be an integer > 0")
        self.k = int(k)
        self.missing_dbm = float(missing_dbm)
        self.vocab = [b.lower() for b in vocab]
        self.positions = pos
        # float64 in the distance: |a|^2 + |b|^2 - 2ab cancels badly in float32 at -100 dBm fill
        self.fingerprints = np.where(np.isnan(fp), self.missing_dbm, fp)
        self._sq = np.einsum("fv,fv->f", self.fingerprints, self.fingerprints)

    @classmethod
    def from_traces(cls, traces: Sequence[Any], *, k: int = 5, missing_dbm: float = -100.0) -> WKNN:
        """Fingerprints from survey traces (``PhoneTrace``-like: ``.waypoints``, ``.wifi``)."""
        vocab = sorted({b.lower() for tr in traces for b in tr.wifi.bssids})
        rows, pos = [], []
        for tr in traces:
            if len(tr.wifi.t) == 0 or len(tr.waypoints) == 0:
                continue
            xy, ok = interpolate_positions(tr.waypoints, np.asarray(tr.wifi.t, dtype=np.float64))
            mat = tr.wifi.matrix(vocab, fresh_only=True)
            ok &= np.isfinite(mat).any(axis=1)  # a scan with only cached lines is no fingerprint
            rows.append(mat[ok])
            pos.append(xy[ok])
        if not rows:
            raise ValueError("no fingerprints: the survey has no fresh scan between two waypoints")
        return cls(np.concatenate(rows), np.concatenate(pos), vocab, k=k, missing_dbm=missing_dbm)

    def neighbours(self, queries: ArrayLike, k: int | None = None
                   ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
        """The ``k`` (default ``self.k``) nearest fingerprints of each query: their positions
        ``(Q, k, 2)``, inverse-distance weights ``(Q, k)`` summing to 1, and which queries
        heard anything known ``(Q,)`` (the others' rows are meaningless)."""
        qq = np.asarray(queries, dtype=np.float64)
        if qq.ndim == 1:
            qq = qq[None, :]
        if qq.ndim != 2 or qq.shape[1] != len(self.vocab):
            raise ValueError(f"queries has shape {qq.shape}, must be (Q, {len(self.vocab)})")
        heard: NDArray[np.bool_] = np.asarray(np.isfinite(qq).any(axis=1))
        q = np.where(np.isnan(qq), self.missing_dbm, qq)
        d2 = np.einsum("qv,qv->q", q, q)[:, None] + self._sq[None, :] - 2.0 * (q @ self.fingerprints.T)
        dist = np.sqrt(np.maximum(d2, 0.0))
        k = min(self.k if k is None else k, dist.shape[1])
        nn = np.argpartition(dist, k - 1, axis=1)[:, :k]
        w = 1.0 / (np.take_along_axis(dist, nn, axis=1) + EPS_DB)
        w /= w.sum(axis=1, keepdims=True)
        return self.positions[nn], w, heard

    def locate(self, queries: ArrayLike) -> NDArray[np.float64]:
        """``(Q, V)`` dBm (NaN = not heard) -> ``(Q, 2)`` positions; NaN rows for all-NaN queries."""
        pos, w, heard = self.neighbours(queries)
        out: NDArray[np.float64] = np.einsum("qk,qkd->qd", w, pos)
        out[~heard] = np.nan
        return out
