"""WiFi fingerprints: WKNN positions and the unknown start's position density, numpy only.

    fps = Fingerprints.load("fingerprints.npz")          # written by ``deeplocnet calibrate --fingerprints``
    q = fps.query({"aa:bb:cc:dd:ee:ff": -61.0, ...})       # (1, V) dBm over the file's BSSIDs
    xy = fps.locate(q)                                     # (1, 2) m, the WKNN fix
    dens = StartDensity(fps, q, area_m2=free_area)         # the unknown start's evidence
    flt.weigh(dens.log_density(0, flt.particles[:, :2]))

A fingerprint is one survey scan (dBm per BSSID, NaN = not heard) at the position the
surveyor was at. A query is compared with every fingerprint by the Euclidean distance in dBm
over the vocabulary, a BSSID not heard counting as ``missing_dbm`` on either side; the ``k``
nearest are averaged with inverse-distance weights. :class:`StartDensity` turns each scan's
``FP_NEIGHBOURS`` nearest into a position density (a Gaussian of ``FP_STD_M`` around each,
``FP_OUTLIER`` of the mass spread uniformly), which weighs a cloud spread over the whole floor
(runtime/phone.py's unknown start; the constants chosen on site1/F1 folds 0-1 there).

The file (docs/FORMATS.md "Fingerprints"): ``vocab`` (ASCII BSSIDs), ``positions`` float32
``(F, 2)``, ``heard_bits`` (a bit per BSSID and fingerprint, BSSID-major), ``rssi_dbm`` int8
(whole dBm, so exact), ``k``, ``missing_dbm``, ``survey_traces``, optionally ``rest_sq_db2``:
per fingerprint what the BSSIDs left out of the file add to the squared distance from a query
that hears none of them (loaded as one more column, :data:`REST_COLUMN`, that no query hears).
Memory: the fingerprints are held dense, ``F x V x 8`` bytes (``nbytes``).
"""

from __future__ import annotations

import io
import math
import os
import zipfile
from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deeplocnet.runtime._npz import read_archive
from deeplocnet.runtime.floormap import FloorMap

EPS_DB = 1e-6           # dB, in the inverse-distance weights: an exact match must not divide by zero
FP_NEIGHBOURS = 10      # nearest survey fingerprints per scan in the start density
FP_STD_M = 3.0          # m: each neighbour's kernel
FP_OUTLIER = 0.1        # share of the density spread over the free area (no neighbour is near)
FP_SCANS = 10           # placeable scans weighed by it after an unknown start
FP_LATER_POWER = 0.4    # the density's power after the first: consecutive scans' neighbours err alike
REST_COLUMN = "(other bssids)"  # the column standing for the BSSIDs a file left out
MAX_FILE_BYTES = 256 * 2**20    # declared uncompressed size a fingerprint file may hold
MIN_HEARD = 3           # a scan hearing fewer of the vocabulary's BSSIDs is not placed
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)   # fixed member times: the same fingerprints, the same bytes
_FIELDS = ("vocab", "positions", "heard_bits", "rssi_dbm", "k", "missing_dbm")


class Fingerprints:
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
        if not math.isfinite(float(missing_dbm)):
            raise ValueError(f"missing_dbm == {missing_dbm!r}, must be finite")
        self.k = int(k)
        self.missing_dbm = float(missing_dbm)
        self.vocab = [b.lower() for b in vocab]
        self._column = {b: i for i, b in enumerate(self.vocab)}
        self.positions = pos
        # float64 in the distance: |a|^2 + |b|^2 - 2ab cancels badly in float32 at -100 dBm fill
        self.fingerprints = np.where(np.isnan(fp), self.missing_dbm, fp)
        self._sq = np.einsum("fv,fv->f", self.fingerprints, self.fingerprints)

    @property
    def nbytes(self) -> int:
        return int(self.fingerprints.nbytes + self.positions.nbytes + self._sq.nbytes)

    def query(self, readings: Mapping[str, float]) -> NDArray[np.float64]:
        """``{bssid: dBm}`` as a ``(1, V)`` query row (NaN where not heard); BSSIDs outside the
        vocabulary and non-finite levels are left out."""
        q = np.full((1, len(self.vocab)), np.nan)
        for bssid, dbm in readings.items():
            j = self._column.get(str(bssid).lower())
            if j is not None and math.isfinite(float(dbm)):
                q[0, j] = float(dbm)
        return q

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

    def save(self, path: str | os.PathLike[str], survey_ids: Sequence[str] = (),
             keep: set[str] | None = None) -> None:
        """The sparse ``.npz`` of the module docstring, the same bytes for the same fingerprints.

        With ``keep``, only those BSSIDs' columns, and per fingerprint ``rest_sq_db2``: the sum of
        ``(reading - missing_dbm)^2`` over the other columns (whole dBm: an exact integer), which
        is what they add to the distance from any query that hears none of them."""
        if REST_COLUMN in self.vocab:
            raise ValueError(f"these fingerprints already stand in {REST_COLUMN!r} for left-out BSSIDs: "
                             "save the ones they were loaded from")
        cut = np.array([keep is not None and b not in keep for b in self.vocab], dtype=bool)
        fp = self.fingerprints[:, ~cut]
        vocab = [b for b, c in zip(self.vocab, cut.tolist(), strict=True) if not c]
        odd = [b for b in vocab if not b.isascii()]
        if odd:
            raise ValueError(f"BSSID {odd[0]!r} is not ASCII: a fingerprint file holds ASCII BSSIDs")
        heard = (fp != self.missing_dbm).T   # BSSID-major: each BSSID's fingerprints in a run
        vals = self.fingerprints[self.fingerprints != self.missing_dbm]
        if np.any(vals != np.round(vals)) or vals.min(initial=0) < -128 or vals.max(initial=-128) > 127:
            raise ValueError("fingerprint readings are not whole dBm in [-128, 127]: int8 would change them")
        rest = {}
        if keep is not None:
            sq = ((self.fingerprints[:, cut] - self.missing_dbm) ** 2).sum(axis=1)
            if sq.max(initial=0) > np.iinfo(np.uint32).max:
                raise ValueError("rest_sq_db2 does not fit uint32")
            rest["rest_sq_db2"] = sq.astype(np.uint32)
        arrays = {
            "vocab": np.array([b.encode("ascii") for b in vocab], dtype=bytes),
            "positions": self.positions.astype(np.float32),
            "heard_bits": np.packbits(heard),
            "rssi_dbm": fp.T[heard].astype(np.int8),
            "k": np.array(self.k, dtype=np.int32),
            "missing_dbm": np.array(self.missing_dbm, dtype=np.float64),
            "survey_traces": np.array([i.encode("ascii") for i in survey_ids], dtype=bytes),
            **rest,
        }
        with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=9) as zf:
            for name, a in arrays.items():
                buf = io.BytesIO()
                np.lib.format.write_array(buf, a, allow_pickle=False)
                info = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_TIME)
                info.compress_type = zipfile.ZIP_DEFLATED
                zf.writestr(info, buf.getvalue(), compresslevel=9)

    @classmethod
    def load(cls, path: str | os.PathLike[str], k: int | None = None,
             max_cells: int | None = None) -> Fingerprints:
        """The fingerprints of a file :meth:`save` wrote (``k``: override the file's; ``max_cells``:
        refuse, before anything dense is allocated, more than that many fingerprints x BSSIDs). A file
        with ``rest_sq_db2`` gets one more column, :data:`REST_COLUMN`, at ``missing_dbm +
        sqrt(rest)``: a query never hears it, so it adds ``rest`` to the squared distance, as
        the columns it stands for would for a query hearing none of them. A missing, damaged or
        inconsistent file raises ``ValueError`` naming the file and the field."""
        path = os.fspath(path)
        if not os.path.isfile(path):
            raise ValueError(f"{path}: no such file")
        z = read_archive(path, MAX_FILE_BYTES, "a fingerprint file")
        for name in _FIELDS:
            if name not in z:
                raise ValueError(f"{path}: field {name!r} is missing (not a fingerprint file)")
        vocab_a, pos_a = z["vocab"], z["positions"]
        if vocab_a.dtype.kind != "S" or vocab_a.ndim != 1:
            raise ValueError(f"{path}: field 'vocab' has {vocab_a.dtype} {vocab_a.shape}, "
                             "must be 1-d ASCII bytes")
        if pos_a.dtype.kind != "f" or pos_a.ndim != 2 or pos_a.shape[1:] != (2,) or pos_a.shape[0] == 0:
            raise ValueError(f"{path}: field 'positions' has {pos_a.dtype} {pos_a.shape}, "
                             "must be float (F, 2), F >= 1")
        for name, kind in (("heard_bits", "u"), ("rssi_dbm", "i")):
            if z[name].dtype.kind != kind or z[name].ndim != 1:
                raise ValueError(f"{path}: field {name!r} has {z[name].dtype} {z[name].shape}, must be 1-d "
                                 f"{'uint8' if kind == 'u' else 'int8'}")
        try:
            vocab = [b.decode("ascii") for b in vocab_a.tolist()]
            kk = int(z["k"]) if k is None else k
            missing = float(z["missing_dbm"])
        except (UnicodeDecodeError, TypeError, ValueError) as exc:
            raise ValueError(f"{path}: field 'vocab', 'k' or 'missing_dbm' is unreadable ({exc})") from None
        pos = pos_a.astype(np.float64)
        bits, val = z["heard_bits"], z["rssi_dbm"]
        rest = z["rest_sq_db2"].astype(np.float64) if "rest_sq_db2" in z else None
        n = len(vocab) * pos.shape[0]
        if max_cells is not None and n > max_cells:
            raise ValueError(f"{path}: {pos.shape[0]} fingerprints x {len(vocab)} BSSIDs is {n} readings "
                             f"held dense, at most {max_cells} (memory)")
        if bits.size != (n + 7) // 8:
            raise ValueError(f"{path}: field 'heard_bits' has {bits.size} bytes, must be {(n + 7) // 8} "
                             f"({len(vocab)} BSSIDs x {pos.shape[0]} fingerprints)")
        heard = np.unpackbits(bits, count=n).astype(bool)
        if int(heard.sum()) != val.size:
            raise ValueError(f"{path}: field 'rssi_dbm' has {val.size} readings, "
                             f"heard_bits marks {int(heard.sum())}")
        if rest is not None and rest.shape != (pos.shape[0],):
            raise ValueError(f"{path}: field 'rest_sq_db2' has shape {rest.shape}, must be ({pos.shape[0]},)")
        fp_t = np.full((len(vocab), pos.shape[0]), np.nan)
        fp_t[heard.reshape(fp_t.shape)] = val
        fp = fp_t.T
        if rest is not None:
            fp = np.column_stack([fp, missing + np.sqrt(rest)])
            vocab.append(REST_COLUMN)
        try:
            return cls(fp, pos, vocab, k=kk, missing_dbm=missing)
        except ValueError as exc:
            raise ValueError(f"{path}: {exc}") from None


def start_area_m2(floor_map: FloorMap | None, bounds: ArrayLike) -> float:
    """m^2 an unknown start spreads over: the floor map's free cells, else the ``(2, dim)``
    bounds' box (its first two axes)."""
    if floor_map is not None:
        return float(floor_map.n_free) * float(floor_map.resolution) ** 2
    lo, hi = np.asarray(bounds, dtype=np.float64)
    return float(np.prod(hi[:2] - lo[:2]))


class StartDensity:
    """Per scan, a position density from the fingerprints: the ``FP_NEIGHBOURS`` nearest
    (WKNN's distance and inverse-distance weights), a Gaussian of ``FP_STD_M`` around each,
    and ``FP_OUTLIER`` of the mass uniform over ``area_m2``.

    ``queries`` ``(S, V)``: the scans over ``fps.vocab`` (NaN = not heard); a scan hearing
    fewer than ``MIN_HEARD`` of them is not ``placeable``."""

    def __init__(self, fps: Fingerprints, queries: ArrayLike, area_m2: float) -> None:
        if not (math.isfinite(area_m2) and area_m2 > 0):
            raise ValueError(f"area_m2 == {area_m2!r}, must be finite and > 0")
        q = np.asarray(queries, dtype=np.float64)
        self.placeable: NDArray[np.bool_] = (
            (np.isfinite(q).sum(axis=1) >= MIN_HEARD) if q.size else np.zeros(0, dtype=bool))
        self.pos: NDArray[np.float64] = np.zeros((0, 1, 2))
        self.w: NDArray[np.float64] = np.zeros((0, 1))
        if self.placeable.any():
            self.pos, self.w, _ = fps.neighbours(q, FP_NEIGHBOURS)
        self.floor = FP_OUTLIER / area_m2

    def log_density(self, scan: int, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        """``(N,)`` log density at ``xy`` ``(N, 2)`` given scan ``scan`` (a placeable one)."""
        d2 = ((xy[:, None, :] - self.pos[scan][None, :, :]) ** 2).sum(axis=2)
        kern = np.exp(-0.5 * d2 / FP_STD_M**2) @ self.w[scan] / (2.0 * np.pi * FP_STD_M**2)
        out: NDArray[np.float64] = np.log((1.0 - FP_OUTLIER) * kern + self.floor)
        return out
