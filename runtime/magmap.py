"""A floor's magnetic-field magnitude map and its per-particle evidence, numpy only.

    mm = MagMap.from_samples(xy, magnitude_ut, cell_m=0.5, bandwidth_m=2.0)  # sites/magmap.py: from traces
    save_magmap(mm, "magmap.npz"); mm = load_magmap("magmap.npz")
    t_end, y = window_magnitude(t_s, xyz_ut, window_s=1.0)     # a phone's calibrated magnetometer
    ev = MagEvidence(mm, n_particles=N, std_ut=5.0, offset_std_ut=10.0)
    flt.mark_ancestry()
    flt.weigh(ev.log_likelihood(flt.particles[:, :2], y[k]))  # (N,) nats; ev's state advanced
    ev.follow(flt.ancestry)                                    # after the filter's resampling, if any

The map (``MagMap``): a grid of ``cell_m`` cells over the survey's positions (``pad`` m beyond
them), each cell holding a Nadaraya-Watson estimate of the field's magnitude (uT) from the
survey samples with a Gaussian kernel of ``bandwidth_m`` (bin sums, then a separable blur),
shrunk to the survey's mean by one sample's worth of prior weight (``mean = (sum + mu) / (count
+ 1)``), and ``weight = count / (count + 1)`` in [0, 1): how much survey is near the cell. The
magnitude is used because it does not depend on how the phone is held; its heading-dependent
calibration error and the per-device offset are left to the evidence's noise and offset term.

The evidence (``MagEvidence``): each window's mean magnitude ``y`` against the map at each
particle, Gaussian, with a per-particle offset ``b`` (a phone's magnetometer calibration differs
from the survey's by several uT) marginalised under a Gaussian prior of ``offset_std_ut``:
per particle the offset's posterior after the previous windows (``s = sum (y - m) / std^2``,
``n`` windows: precision ``p = 1 / offset_std^2 + n / std^2``, mean ``s / p``) gives the
predictive ``y - m(x) ~ N(s / p, std^2 + (1 - weight(x)) var_field + 1 / p)``, the field's
variance over the survey ``var_field`` standing in for the map where no survey passed. The state
``(s, n)`` is per particle, so after the filter resamples it follows the particles through
their ``ancestry`` (:meth:`MagEvidence.follow`). The constant ``-0.5 ln 2 pi`` is left out.

The file (docs/FORMATS.md, "Magnetic map"; schema 1): an ``.npz`` with ``mean`` and ``weight``
float32 ``(H, W)`` (row = x index, column = y index: ``mean[i, j]`` is the cell whose lower-left
corner is ``origin + (i, j) * cell_m``), ``origin`` float64 ``(2,)`` m, ``cell_m`` float64
``()``, ``field_mean`` / ``field_var`` float64 ``()`` (uT, uT^2), and ``meta`` (a 0-d JSON
string, ``{"schema": 1, "kind": "deeplocnet-magmap", "bandwidth_m": ..., "n_samples": ...,
"source": ...}``). :func:`load_magmap` refuses anything else with a ``ValueError`` naming the
file and the field.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deeplocnet.runtime._npz import read_archive, read_meta

__all__ = ["KIND", "MAX_CELLS", "SCHEMA", "MagEvidence", "MagMap", "load_magmap", "save_magmap",
           "window_magnitude"]

SCHEMA = 1
KIND = "deeplocnet-magmap"
# at most 5e7 cells (a 3.5 km square at 0.5 m): two float32 grids, 400 MB; a mall floor at
# 0.5 m is about 2e5
MAX_CELLS = 5 * 10**7
_MAX_BYTES = 8 * MAX_CELLS + 2**20
_F64 = NDArray[np.float64]


@dataclass
class MagMap:
    """The magnitude map (module docstring): ``mean`` / ``weight`` ``(H, W)``, ``origin`` ``(2,)``
    m, ``cell_m`` m, the survey's ``field_mean`` (uT) and ``field_var`` (uT^2), ``meta``."""

    mean: NDArray[np.float32]
    weight: NDArray[np.float32]
    origin: _F64
    cell_m: float
    field_mean: float
    field_var: float
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.mean = np.ascontiguousarray(self.mean, dtype=np.float32)
        self.weight = np.ascontiguousarray(self.weight, dtype=np.float32)
        self.origin = np.asarray(self.origin, dtype=np.float64).reshape(-1)
        if self.mean.ndim != 2 or min(self.mean.shape) < 1:
            raise ValueError(f"mean has shape {self.mean.shape}, must be (H, W) with H, W >= 1")
        if self.weight.shape != self.mean.shape:
            raise ValueError(f"weight has shape {self.weight.shape}, must be mean's {self.mean.shape}")
        if self.mean.size > MAX_CELLS:
            raise ValueError(f"mean has {self.mean.size} cells, must have at most {MAX_CELLS}")
        if not np.isfinite(self.mean).all():
            raise ValueError("mean has non-finite values, must be finite (uT)")
        if not (np.isfinite(self.weight).all() and (self.weight >= 0).all() and (self.weight <= 1).all()):
            raise ValueError("weight has values outside [0, 1]")
        if self.origin.shape != (2,) or not np.isfinite(self.origin).all():
            raise ValueError(f"origin == {self.origin!r}, must be 2 finite metres")
        for name in ("cell_m", "field_var"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} == {v!r}, must be finite and > 0")
            setattr(self, name, v)
        self.field_mean = float(self.field_mean)
        if not math.isfinite(self.field_mean):
            raise ValueError(f"field_mean == {self.field_mean!r}, must be finite")

    @classmethod
    def from_samples(cls, xy: ArrayLike, magnitude_ut: ArrayLike, *, cell_m: float = 0.5,
                     bandwidth_m: float = 2.0, pad_m: float | None = None,
                     meta: dict[str, Any] | None = None) -> MagMap:
        """The map from survey samples: positions ``xy`` ``(S, 2)`` m and magnitudes ``(S,)``
        uT (module docstring). ``pad_m`` (default three bandwidths) widens the grid beyond the
        samples. ``ValueError`` on fewer than 2 samples, mismatched shapes or bad values."""
        p = np.asarray(xy, dtype=np.float64)
        v = np.asarray(magnitude_ut, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 2:
            raise ValueError(f"xy has shape {p.shape}, must be (S, 2)")
        if v.shape != (p.shape[0],):
            raise ValueError(f"magnitude_ut has shape {v.shape}, must be ({p.shape[0]},)")
        if p.shape[0] < 2:
            raise ValueError(f"xy has {p.shape[0]} samples, must have at least 2")
        if not (np.isfinite(p).all() and np.isfinite(v).all()):
            raise ValueError("xy and magnitude_ut must be finite")
        for name, val in (("cell_m", cell_m), ("bandwidth_m", bandwidth_m)):
            if not (math.isfinite(val) and val > 0):
                raise ValueError(f"{name} == {val!r}, must be finite and > 0")
        pad = 3.0 * bandwidth_m if pad_m is None else float(pad_m)
        if not (math.isfinite(pad) and pad >= 0):
            raise ValueError(f"pad_m == {pad_m!r}, must be finite and >= 0")
        lo = p.min(axis=0) - pad
        shape = np.floor((p.max(axis=0) + pad - lo) / cell_m).astype(np.int64) + 1
        if int(shape[0]) * int(shape[1]) > MAX_CELLS:
            raise ValueError(f"the grid would have {int(shape[0]) * int(shape[1])} cells, must have at "
                             f"most {MAX_CELLS}: raise cell_m")
        ij = np.minimum(np.floor((p - lo) / cell_m).astype(np.int64), shape - 1)
        flat = ij[:, 0] * shape[1] + ij[:, 1]
        n_cells = int(shape[0] * shape[1])
        # float64 sums: a cell can hold thousands of samples
        s = np.bincount(flat, weights=v, minlength=n_cells).reshape(shape)
        c = np.bincount(flat, minlength=n_cells).astype(np.float64).reshape(shape)
        r = int(math.ceil(3.0 * bandwidth_m / cell_m))
        k = np.exp(-0.5 * (np.arange(-r, r + 1) * cell_m / bandwidth_m) ** 2)
        sb, cb = _blur(s, k), _blur(c, k)
        mu = float(v.mean())
        var = max(float(v.var()), 1e-6)
        m = dict(meta or {})
        m.update(bandwidth_m=float(bandwidth_m), n_samples=int(v.size))
        return cls(mean=((sb + mu) / (cb + 1.0)).astype(np.float32),
                   weight=(cb / (cb + 1.0)).astype(np.float32), origin=lo, cell_m=float(cell_m),
                   field_mean=mu, field_var=var, meta=m)

    @property
    def shape(self) -> tuple[int, int]:
        return (int(self.mean.shape[0]), int(self.mean.shape[1]))

    def at(self, xy: ArrayLike) -> tuple[_F64, _F64]:
        """``(mean, weight)`` at positions ``xy`` ``(N, 2)`` m (the cell they fall in; outside the
        grid: the field's mean, weight 0)."""
        p = np.asarray(xy, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 2:
            raise ValueError(f"xy has shape {p.shape}, must be (N, 2)")
        ij = np.floor((p - self.origin) / self.cell_m)
        h, w = self.shape
        inside = (ij[:, 0] >= 0) & (ij[:, 0] < h) & (ij[:, 1] >= 0) & (ij[:, 1] < w)
        i = np.where(inside, ij[:, 0], 0).astype(np.intp)
        j = np.where(inside, ij[:, 1], 0).astype(np.intp)
        mean = np.where(inside, self.mean[i, j], self.field_mean).astype(np.float64)
        weight = np.where(inside, self.weight[i, j], 0.0).astype(np.float64)
        return mean, weight


def _blur(a: _F64, k: _F64) -> _F64:
    """Separable 2-D convolution of ``a`` with the 1-D kernel ``k`` ('same' size, zeros outside)."""
    r = (k.size - 1) // 2
    out = np.zeros_like(a)
    for d in range(-r, r + 1):     # along axis 0
        lo, hi = max(0, d), a.shape[0] + min(0, d)
        if hi > lo:
            out[lo - d:hi - d] += k[d + r] * a[lo:hi]
    res = np.zeros_like(a)
    for d in range(-r, r + 1):     # along axis 1
        lo, hi = max(0, d), a.shape[1] + min(0, d)
        if hi > lo:
            res[:, lo - d:hi - d] += k[d + r] * out[:, lo:hi]
    return res


def window_magnitude(t_s: ArrayLike, xyz_ut: ArrayLike, *, window_s: float = 1.0
                     ) -> tuple[_F64, _F64]:
    """Mean field magnitude over consecutive windows of ``window_s`` from the first sample:
    times ``(n,)`` s and calibrated readings ``(n, 3)`` uT -> window end times ``(W,)`` and means
    ``(W,)`` (windows without samples dropped; a sample at a window's end time belongs to it)."""
    t = np.asarray(t_s, dtype=np.float64)
    b = np.asarray(xyz_ut, dtype=np.float64)
    if t.ndim != 1 or b.shape != (t.size, 3):
        raise ValueError(f"t_s has shape {t.shape} and xyz_ut {b.shape}, must be (n,) and (n, 3)")
    if not (math.isfinite(window_s) and window_s > 0):
        raise ValueError(f"window_s == {window_s!r}, must be finite and > 0")
    ok = np.isfinite(t) & np.isfinite(b).all(axis=1)
    t, b = t[ok], b[ok]
    if t.size == 0:
        return np.zeros(0), np.zeros(0)
    order = np.argsort(t, kind="stable")
    t, mag = t[order], np.sqrt((b[order] ** 2).sum(axis=1))
    n_win = int(math.floor((t[-1] - t[0]) / window_s)) + 1
    ends = t[0] + window_s * np.arange(1, n_win + 1)
    # window k holds the samples in (end_k - window_s, end_k]; the first also its start sample
    k = np.clip(np.ceil((t - t[0]) / window_s).astype(np.int64) - 1, 0, n_win - 1)
    s = np.bincount(k, weights=mag, minlength=n_win)
    c = np.bincount(k, minlength=n_win)
    keep = c > 0
    return ends[keep], s[keep] / c[keep]


class MagEvidence:
    """Per-particle magnetic evidence with the offset marginalised (module docstring). Buffers
    are sized once for ``n_particles``."""

    def __init__(self, magmap: MagMap, *, n_particles: int, std_ut: float = 5.0,
                 offset_std_ut: float = 10.0) -> None:
        if not isinstance(magmap, MagMap):
            raise ValueError(f"magmap == {magmap!r}, must be a MagMap")
        if isinstance(n_particles, bool) or not isinstance(n_particles, (int, np.integer)) or n_particles < 1:
            raise ValueError(f"n_particles == {n_particles!r}, must be an int > 0")
        for name, val in (("std_ut", std_ut), ("offset_std_ut", offset_std_ut)):
            if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0):
                raise ValueError(f"{name} == {val!r}, must be finite and > 0")
        self.magmap = magmap
        self.n_particles = int(n_particles)
        self.var = float(std_ut) ** 2
        self.prior_prec = 1.0 / float(offset_std_ut) ** 2
        self.s = np.zeros(self.n_particles)   # sum of (y - map) / std^2 per particle
        self.n = np.zeros(self.n_particles)   # windows seen per particle
        self._tmp = np.empty(self.n_particles)
        self.n_windows = 0

    def reset(self) -> None:
        """Forget the offset (a new walk)."""
        self.s.fill(0.0)
        self.n.fill(0.0)
        self.n_windows = 0

    def log_likelihood(self, xy: ArrayLike, y_ut: float) -> _F64:
        """``(N,)`` log-likelihood of the window magnitude ``y_ut`` at the particles ``xy``
        ``(N, 2)``, then the offset state takes the window in (in ``xy``'s order)."""
        y = float(y_ut)
        if not math.isfinite(y):
            raise ValueError(f"y_ut == {y_ut!r}, must be finite (uT)")
        p = np.asarray(xy, dtype=np.float64)
        if p.shape != (self.n_particles, 2):
            raise ValueError(f"xy has shape {p.shape}, must be ({self.n_particles}, 2)")
        m, w = self.magmap.at(p)
        r = np.subtract(y, m, out=m)                        # y - map, per particle
        prec = self.prior_prec + self.n / self.var          # the offset's posterior precision
        var = (1.0 - w) * self.magmap.field_var + self.var + 1.0 / prec
        d = np.subtract(r, self.s / prec, out=self._tmp)
        ll: _F64 = -0.5 * (d * d / var + np.log(var))
        self.s += r / self.var
        self.n += 1.0
        self.n_windows += 1
        return ll

    def follow(self, index: ArrayLike) -> None:
        """Reorder the per-particle state by ``index`` ``(N,)`` (the filter's ``ancestry`` since
        its last ``mark_ancestry``: which particle each one descends from)."""
        idx = np.asarray(index)
        if idx.shape != (self.n_particles,) or idx.dtype.kind not in "iu":
            raise ValueError(f"index has shape {idx.shape} and dtype {idx.dtype}, must be "
                             f"({self.n_particles},) integers")
        if idx.size and (int(idx.min()) < 0 or int(idx.max()) >= self.n_particles):
            raise ValueError(f"index has values outside [0, {self.n_particles})")
        np.take(self.s, idx, out=self._tmp)
        self.s, self._tmp = self._tmp, self.s               # swap buffers, nothing allocated
        np.take(self.n, idx, out=self._tmp)
        self.n, self._tmp = self._tmp, self.n


def save_magmap(mm: MagMap, path: str | os.PathLike[str], *, source: str = "") -> None:
    """Write ``mm`` to ``path`` (the module's format, DEFLATE entries); ``source``: free text."""
    if not isinstance(mm, MagMap):
        raise ValueError(f"mm == {mm!r}, must be a MagMap")
    if not isinstance(source, str):
        raise ValueError(f"source == {source!r}, must be a string")
    meta = dict(mm.meta)
    meta.update(schema=SCHEMA, kind=KIND)
    if source:
        meta["source"] = source
    with open(path, "wb") as fh:
        np.savez_compressed(fh, mean=mm.mean, weight=mm.weight, origin=mm.origin,
                            cell_m=np.float64(mm.cell_m), field_mean=np.float64(mm.field_mean),
                            field_var=np.float64(mm.field_var), meta=np.array(json.dumps(meta)))


_FIELDS: dict[str, tuple[str, tuple[int, ...] | None]] = {
    "mean": ("f", None), "weight": ("f", None), "origin": ("f", (2,)), "cell_m": ("f", ()),
    "field_mean": ("f", ()), "field_var": ("f", ()), "meta": ("U", ())}


def load_magmap(path: str | os.PathLike[str]) -> MagMap:
    """Read a magnetic map file (module docstring); ``ValueError`` naming the file and field."""
    name = os.fspath(path)
    if not os.path.exists(name):
        raise FileNotFoundError(f"{name}: no such file")
    arrays = read_archive(name, _MAX_BYTES, "a magnetic map file")
    for key, (kind, shape) in _FIELDS.items():
        if key not in arrays:
            raise ValueError(f"{name}: field {key!r} missing")
        a = arrays[key]
        if a.dtype.kind != kind or (shape is not None and a.shape != shape):
            want = f"kind {kind!r}" + (f" and shape {shape}" if shape is not None else "")
            raise ValueError(f"{name}: field {key!r} has dtype {a.dtype} and shape {a.shape}, "
                             f"must be {want}")
    meta = read_meta(name, arrays["meta"], "deeplocnet magnetic map file")
    if meta.get("kind") != KIND or meta.get("schema") != SCHEMA:
        raise ValueError(f"{name}: field 'meta' must say kind {KIND!r} and schema {SCHEMA}")
    try:
        return MagMap(mean=arrays["mean"], weight=arrays["weight"], origin=arrays["origin"],
                      cell_m=float(arrays["cell_m"]), field_mean=float(arrays["field_mean"]),
                      field_var=float(arrays["field_var"]), meta=meta)
    except ValueError as exc:
        raise ValueError(f"{name}: {exc}") from None
