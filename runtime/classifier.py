"""LOS/NLOS classifier inference from ``model.npz`` (MLP) or ``lut.npz`` (table).

    clf = Classifier.load("lut.npz")          # or "model.npz", or load_default()
    probs = clf.predict_proba(de, dr)         # (n, 2): [p_LOS, p_NLOS]
    clf.p_los(de, dr, out=buf)                # p_LOS only, any shape, no allocation
    clf.nlos_range                            # the learned NLOS range model, or None

Inputs are raw metres; each file carries its own input transform (see
docs/FORMATS.md). The LUT form costs a handful of passes over the inputs
whatever the network's size, which is what the filters use per step.

Files are read with ``allow_pickle=False``; a pickled, truncated or
inconsistent file raises ``ValueError`` naming the file and the problem.
"""

from __future__ import annotations

import json
import os
import zipfile
from importlib import resources
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deeplocnet.runtime.nlos_range import NLOSRange, from_classifier_meta

F32 = np.float32
SCHEMA = 1
P_STEPS = 65535  # a uint16 p_los table stores round(p * P_STEPS)
TRANSFORMS = ("none", "log1p")  # input / axis transforms: the one list (train and export read it)


class Classifier:
    """Base class: ``p_los`` is the one thing subclasses implement."""

    meta: dict[str, Any]
    # the NLOS range model fitted with the network (meta "nlos_range"; runtime/nlos_range.py),
    # None when the file has none (files written before it existed, hand-made tables)
    nlos_range: NLOSRange | None = None

    @staticmethod
    def load(path: str | os.PathLike[str]) -> Classifier:
        """Open ``model.npz`` or ``lut.npz``; the kind is read from the file's ``meta``."""
        path = os.fspath(path)
        arrays, meta = _read_npz(path)
        kind = meta.get("kind", "mlp" if "W0" in arrays else "lut")
        if kind == "mlp":
            return MLPClassifier(arrays, meta, path)
        if kind == "lut":
            return LUTClassifier(arrays, meta, path)
        raise ValueError(f"{path}: meta kind == {kind!r}, must be 'mlp' or 'lut'")

    @staticmethod
    def load_default() -> Classifier:
        """The shipped trained model, in its lookup-table form.

        Raises ``FileNotFoundError`` (an ``OSError``) while none is shipped.
        """
        ref = resources.files("deeplocnet.runtime").joinpath("models/default_lut.npz")
        with resources.as_file(ref) as p:
            if not p.is_file():
                raise FileNotFoundError(
                    f"no default model is shipped at {p}; build one with "
                    "'deeplocnet build-default-model' or pass Classifier.load(path)"
                )
            clf = Classifier.load(p)
        if not isinstance(clf, LUTClassifier):
            raise ValueError(f"{p}: the shipped default must be a lut file, found a {type(clf).__name__}")
        return clf

    def p_los(
        self, de: NDArray[np.floating[Any]], dr: NDArray[np.floating[Any]],
        out: NDArray[np.float32] | None = None,
    ) -> NDArray[np.float32]:
        """p_LOS for broadcastable ``de``, ``dr`` (metres); written into ``out`` if given."""
        raise NotImplementedError

    def reserve(self, size: int, rows: int = 0) -> None:
        """Size scratch for calls of up to ``size`` pairs in ``rows`` AP rows (the filters call this)."""

    @property
    def nbytes(self) -> int:
        """Bytes held: parameters or table, plus reserved scratch."""
        return 0

    def predict_proba(self, de: ArrayLike, dr: ArrayLike) -> NDArray[np.float32]:
        """``(n, 2)`` float32 ``[p_LOS, p_NLOS]`` for 1-D (or broadcastable) inputs."""
        de_a, dr_a = np.broadcast_arrays(
            np.asarray(de, dtype=F32).ravel(), np.asarray(dr, dtype=F32).ravel()
        )
        p = self.p_los(np.ascontiguousarray(de_a), np.ascontiguousarray(dr_a))
        return np.stack([p, F32(1.0) - p], axis=1)


def _read_npz(path: str) -> tuple[dict[str, NDArray[Any]], dict[str, Any]]:
    if not os.path.isfile(path):
        raise ValueError(f"{path}: no such file")
    if not zipfile.is_zipfile(path):
        # np.load would happily return a bare .npy array or refuse a pickle with
        # a message that does not name the file; say what is wrong instead
        with open(path, "rb") as fh:
            head = fh.read(6)
        what = "a bare .npy array" if head == b"\x93NUMPY" else "truncated or not an .npz archive"
        raise ValueError(f"{path}: not a readable .npz file ({what})")
    arrays: dict[str, NDArray[Any]] = {}
    k = "?"
    try:
        with np.load(path, allow_pickle=False) as z:
            for k in z.files:
                arrays[k] = z[k]
    except ValueError as exc:
        if "pickle" in str(exc):  # object arrays need pickle: refuse them
            raise ValueError(f"{path}: refused, entry {k!r} holds pickled objects") from None
        raise ValueError(f"{path}: entry {k!r} is damaged ({exc})") from None
    except Exception as exc:  # zipfile and zlib fail in many ways on damaged bytes; all mean the same
        raise ValueError(
            f"{path}: not a readable .npz file (truncated or damaged: {type(exc).__name__}: {exc})"
        ) from None
    for name, value in arrays.items():
        if not isinstance(value, np.ndarray):  # a member whose name lost its .npy: raw bytes
            raise ValueError(f"{path}: entry {name!r} is not an array (damaged archive?)")
    if "meta" not in arrays:
        raise ValueError(f"{path}: no 'meta' entry, not a deeplocnet model file")
    meta_arr = arrays.pop("meta")
    if meta_arr.shape != () or meta_arr.dtype.kind != "U":
        raise ValueError(f"{path}: meta must be a 0-d unicode string, got {meta_arr.dtype} {meta_arr.shape}")
    try:
        meta = json.loads(str(meta_arr))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: meta is not valid JSON ({exc})") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{path}: meta is not a JSON object")
    if meta.get("schema") != SCHEMA:
        raise ValueError(f"{path}: meta schema == {meta.get('schema')!r}, this runtime reads {SCHEMA}")
    return arrays, meta


def _float_array(path: str, name: str, a: NDArray[Any]) -> NDArray[Any]:
    """``a`` if it holds real floating-point numbers, all finite; else ValueError."""
    if a.dtype.kind != "f":
        raise ValueError(f"{path}: {name} has dtype {a.dtype}, must be floating point")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{path}: {name} holds non-finite values")
    return a


def _meta_pair(path: str, meta: dict[str, Any], key: str, default: list[float]) -> NDArray[np.float32]:
    try:
        v = np.asarray(meta.get(key, default), dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{path}: meta {key} == {meta.get(key)!r}, must be two numbers") from None
    if v.shape != (2,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{path}: meta {key} == {meta.get(key)!r}, must be two finite numbers")
    return v.astype(F32)


def _transform(name: str, x: NDArray[np.float32]) -> NDArray[np.float32]:
    if name == "log1p":
        np.log1p(np.fmax(x, 0.0, out=x), out=x)  # fmax: negatives (and NaN) clamp to 0
    return x


class MLPClassifier(Classifier):
    """Dense ReLU network with a softmax head, evaluated in float32 numpy.

    Allocates per call (activations grow with the network): fine for
    evaluation, too slow for a filter step; filters should use the LUT form.
    """

    def __init__(self, arrays: dict[str, NDArray[Any]], meta: dict[str, Any], path: str = "") -> None:
        names = sorted(k for k in arrays if k[:1] in ("W", "b") and k[1:].isdigit())
        n_layers = sum(1 for k in names if k[0] == "W")
        if n_layers == 0:
            raise ValueError(f"{path}: no weight arrays W0.. in an mlp file")
        self.weights: list[NDArray[np.float32]] = []
        self.biases: list[NDArray[np.float32]] = []
        fan_in = 2
        for i in range(n_layers):
            if f"W{i}" not in arrays or f"b{i}" not in arrays:
                raise ValueError(f"{path}: layer {i} is missing W{i} or b{i}")
            w = _float_array(path, f"W{i}", arrays[f"W{i}"])
            b = _float_array(path, f"b{i}", arrays[f"b{i}"])
            if w.ndim != 2 or w.shape[0] != fan_in or b.shape != (w.shape[1],):
                raise ValueError(
                    f"{path}: layer {i} shapes W{w.shape} b{b.shape} do not chain from {fan_in} inputs"
                )
            self.weights.append(w.astype(F32))
            self.biases.append(b.astype(F32))
            fan_in = w.shape[1]
        if len(names) != 2 * n_layers:
            raise ValueError(f"{path}: layer arrays {names} are not W0..W{n_layers - 1}, b0..b{n_layers - 1}")
        if fan_in != 2:
            raise ValueError(f"{path}: last layer has {fan_in} outputs, must be 2 (LOS, NLOS)")
        n_params = sum(w.size + b.size for w, b in zip(self.weights, self.biases, strict=True))
        if "parameters" in meta:
            declared = meta["parameters"]
            if isinstance(declared, bool) or not isinstance(declared, int) or declared != n_params:
                raise ValueError(f"{path}: meta parameters == {declared!r}, arrays hold {n_params}")
        self.transform = str(meta.get("input_transform", "none"))
        if self.transform not in TRANSFORMS:
            raise ValueError(f"{path}: input_transform == {self.transform!r}, must be one of {TRANSFORMS}")
        self.offset = _meta_pair(path, meta, "input_offset", [0.0, 0.0])
        self.scale = _meta_pair(path, meta, "input_scale", [1.0, 1.0])
        if not np.all(self.scale > 0):
            raise ValueError(f"{path}: input_scale == {self.scale.tolist()}, must be > 0")
        self.meta = meta
        self.nlos_range = from_classifier_meta(meta, path)
        self.n_parameters = n_params

    @property
    def nbytes(self) -> int:
        return sum(int(w.nbytes + b.nbytes) for w, b in zip(self.weights, self.biases, strict=True))

    def logits(self, x: NDArray[np.float32]) -> NDArray[np.float32]:
        """Raw network outputs for ``(n, 2)`` raw ``(de, dr)``."""
        h = _transform(self.transform, np.array(x, dtype=F32))
        h -= self.offset
        h /= self.scale
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            h = h @ w
            h += b
            if i < last:
                np.maximum(h, 0.0, out=h)
        return h

    def p_los(
        self, de: NDArray[np.floating[Any]], dr: NDArray[np.floating[Any]],
        out: NDArray[np.float32] | None = None,
    ) -> NDArray[np.float32]:
        de_b, dr_b = np.broadcast_arrays(np.asarray(de, dtype=F32), np.asarray(dr, dtype=F32))
        x = np.stack([de_b.ravel(), dr_b.ravel()], axis=1)
        z = self.logits(x)
        # two-class softmax == sigmoid of the logit difference; clip keeps exp finite
        diff = np.clip(z[:, 1] - z[:, 0], -60.0, 60.0)
        p: NDArray[np.float32] = (1.0 / (1.0 + np.exp(diff))).astype(F32).reshape(de_b.shape)
        if out is None:
            return p
        out[...] = p
        return out


class LUTClassifier(Classifier):
    """p_LOS by bilinear interpolation on a grid uniform in the transformed axis.

    Inputs outside the grid clamp to its edge (negative or NaN distances
    count as 0). Work buffers are reused for calls up to the size given to
    :meth:`reserve` (the filters reserve (M, N) when built); larger calls
    use temporaries, so the held memory never grows behind the caller's back.
    Not thread-safe: one classifier per thread, or share it between filters
    stepped from one thread.
    """

    def __init__(self, arrays: dict[str, NDArray[Any]], meta: dict[str, Any], path: str = "") -> None:
        for k in ("de_axis", "dr_axis", "p_los"):
            if k not in arrays:
                raise ValueError(f"{path}: lut file is missing {k}")
        de_axis = _float_array(path, "de_axis", arrays["de_axis"]).astype(np.float64)
        dr_axis = _float_array(path, "dr_axis", arrays["dr_axis"]).astype(np.float64)
        if de_axis.ndim != 1 or dr_axis.ndim != 1 or min(de_axis.size, dr_axis.size) < 2:
            raise ValueError(f"{path}: axes must be 1-D with at least 2 nodes, got shapes "
                             f"{de_axis.shape} and {dr_axis.shape}")
        raw = arrays["p_los"]
        # held dr-major, (n_dr, n_de) contiguous: the filters' path gathers two table lines per AP,
        # contiguous here, n_dr floats apart in the file's order (the whole call 1.7-2.6x faster:
        # bench.candidates, dr_major rows); the transposed copy is made once, the only one kept
        if raw.dtype.kind == "u" and raw.dtype.itemsize == 2:  # quantised (docs/FORMATS.md)
            by_dr = np.ascontiguousarray(raw.T, dtype=F32)
            by_dr /= F32(P_STEPS)       # once here; the per-step path sees float32
        elif raw.dtype.kind == "f":
            by_dr = np.ascontiguousarray(_float_array(path, "p_los", raw).T, dtype=F32)
        else:
            raise ValueError(f"{path}: p_los has dtype {raw.dtype}, must be uint16 or floating point")
        table = by_dr.T                 # (n_de, n_dr), as stored
        if table.shape != (de_axis.size, dr_axis.size):
            raise ValueError(
                f"{path}: p_los shape {table.shape} != (len(de_axis), len(dr_axis)) "
                f"= ({de_axis.size}, {dr_axis.size})"
            )
        if table.size >= 2**24:  # flat node indices are formed exactly in float32
            raise ValueError(f"{path}: p_los has {table.size} nodes, at most 2**24 - 1 supported")
        if table.min() < 0 or table.max() > 1:
            raise ValueError(f"{path}: p_los holds values outside [0, 1]")
        self.transform = str(meta.get("axis_transform", "none"))
        if self.transform not in TRANSFORMS:
            raise ValueError(f"{path}: axis_transform == {self.transform!r}, must be one of {TRANSFORMS}")
        self.meta = meta
        self.nlos_range = from_classifier_meta(meta, path)
        self._by_dr = by_dr
        self.table = table                  # (n_de, n_dr) view for readers; no second copy
        self._flat = self._by_dr.ravel()    # node (i_de, i_dr) at i_dr * n_de + i_de
        self.de_axis, self.dr_axis = de_axis, dr_axis
        # cell lookup by arithmetic: u = (T(d) - T(d0)) / h, checked uniform here
        self._axes: list[tuple[np.float32, np.float32, int]] = []
        for name, axis in (("de_axis", de_axis), ("dr_axis", dr_axis)):
            if axis[0] < 0:
                raise ValueError(f"{path}: {name} starts at {axis[0]}, must start at >= 0 m")
            t = np.log1p(axis) if self.transform == "log1p" else axis
            step = np.diff(t)
            if np.any(step <= 0) or np.ptp(step) > 1e-6 * max(1.0, abs(float(step.mean()))):
                raise ValueError(f"{path}: {name} is not uniform in the {self.transform} coordinate")
            self._axes.append((F32(t[0]), F32(1.0 / step.mean()), int(axis.size)))
        self._capacity = 0
        self._fbuf: list[NDArray[np.float32]] = []
        self._ibuf: NDArray[np.intp] = np.empty(0, dtype=np.intp)
        # the per-AP path (see _p_los_rows): per-row buffers, sized by reserve(rows=...)
        self._rows = 0
        self._col = np.empty(0, dtype=F32)
        self._slope = np.empty(0, dtype=F32)
        self._row_offset = np.empty((0, 1), dtype=F32)

    def reserve(self, size: int, rows: int = 0) -> None:
        if size > self._capacity:
            self._fbuf = [np.empty(size, dtype=F32) for _ in range(4)]
            self._ibuf = np.empty(size, dtype=np.intp)
            self._capacity = size
        n_de = self.table.shape[0]
        if rows > self._rows and rows * n_de < 2**24:
            self._col = np.empty(rows * n_de, dtype=F32)
            self._slope = np.empty(rows * n_de, dtype=F32)
            self._row_offset = (np.arange(rows) * n_de).astype(F32)[:, None]   # exact: < 2**24
            self._rows = rows

    @property
    def nbytes(self) -> int:
        return int(self.table.nbytes + sum(b.nbytes for b in self._fbuf) + self._ibuf.nbytes
                   + self._col.nbytes + self._slope.nbytes + self._row_offset.nbytes)

    def _workspace(self, shape: tuple[int, ...]) -> tuple[list[NDArray[np.float32]], NDArray[np.intp]]:
        size = int(np.prod(shape))
        if size > self._capacity:  # beyond the reservation: temporaries, not kept
            return [np.empty(shape, dtype=F32) for _ in range(4)], np.empty(shape, dtype=np.intp)
        return [b[:size].reshape(shape) for b in self._fbuf], self._ibuf[:size].reshape(shape)

    def _coord(self, d: NDArray[Any], axis: int, u: NDArray[np.float32], lo: NDArray[np.float32]) -> None:
        """``lo`` <- index of the cell's lower node (as a float), ``u`` <- position in the cell."""
        t0, inv_h, n = self._axes[axis]
        np.fmax(d, F32(0.0), out=u)       # fmax, not maximum: NaN becomes 0 too
        if self.transform == "log1p":
            np.log1p(u, out=u)
        u -= t0
        u *= inv_h
        np.clip(u, F32(0.0), F32(n - 1), out=u)   # clamp outside the domain
        np.floor(u, out=lo)
        np.minimum(lo, F32(n - 2), out=lo)        # the last node belongs to the last cell
        u -= lo

    def p_los(
        self, de: NDArray[np.floating[Any]], dr: NDArray[np.floating[Any]],
        out: NDArray[np.float32] | None = None,
    ) -> NDArray[np.float32]:
        de = np.asarray(de)
        dr = np.asarray(dr)
        if (de.ndim == 2 and dr.shape == (de.shape[0], 1) and de.size <= self._capacity
                and de.shape[0] <= self._rows):
            return self._p_los_rows(de, dr, out)
        shape = np.broadcast_shapes(de.shape, dr.shape)
        (fu, fv, a, b), node = self._workspace(shape)
        self._coord(de, 0, fu, a)
        self._coord(dr, 1, fv, b)
        n_de = self.table.shape[0]
        b *= F32(n_de)
        b += a
        node[...] = b                     # flat index of the lower-left node (exact: < 2**24)
        flat = self._flat                 # dr-major: +1 steps along de, +n_de along dr
        # mode="clip": indices are in range by construction, and "raise" buffers `out`
        np.take(flat, node, out=a, mode="clip")          # p00
        node += n_de
        np.take(flat, node, out=b, mode="clip")          # p01
        b -= a
        b *= fv
        a += b                                           # row lo interpolated along dr
        node += 1
        np.take(flat, node, out=b, mode="clip")          # p11
        node -= n_de
        if out is None:
            out = np.empty(shape, dtype=F32)
        np.take(flat, node, out=out, mode="clip")        # p10
        b -= out
        b *= fv
        out += b                                         # row hi interpolated along dr
        out -= a
        out *= fu
        out += a
        return out

    def _row_cells(self, dr: NDArray[Any]) -> tuple[NDArray[np.float32], NDArray[np.intp]]:
        """Per row's ``dr`` ((k, 1)): position in its dr cell (k,) and the cell's lower node (k,)."""
        k = dr.shape[0]
        v, lo = np.empty(k, dtype=F32), np.empty(k, dtype=F32)   # k values: small temporaries
        self._coord(dr.reshape(k), 1, v, lo)
        return v, lo.astype(np.intp)

    def _p_los_rows(self, de: NDArray[Any], dr: NDArray[Any], out: NDArray[np.float32] | None,
                    ) -> NDArray[np.float32]:
        """The filters' case: ``de`` (k, N) against one ``dr`` per row, (k, 1).

        Bilinear interpolation is separable: interpolate the table along dr
        once per row (k x n_de values: ``col``, and its forward difference
        along de, ``slope``; two contiguous lines of the dr-major table per
        row), then each pair is one linear interpolation
        along de: ``col[i] + u * slope[i]``. Same value as the general path
        (the same operations in the same order) with two gathers per pair
        instead of four and no (k, N) work on dr.
        """
        k = de.shape[0]
        n_de = self.table.shape[0]
        v, iv = self._row_cells(dr)
        col = self._col[: k * n_de].reshape(k, n_de)       # line j: the table along de at row j's dr
        slope = self._slope[: k * n_de].reshape(k, n_de)
        np.take(self._by_dr, iv, axis=0, out=col, mode="clip")        # T[:, iv_j], contiguous
        np.take(self._by_dr, iv + 1, axis=0, out=slope, mode="clip")  # T[:, iv_j + 1]
        slope -= col
        slope *= v[:, None]
        col += slope
        # forward difference along de on the flat lines (a 2-D strided subtract would buffer
        # ~100 KiB a call inside numpy); the one difference across two lines is then zeroed
        flat_col, flat_slope = self._col[: k * n_de], self._slope[: k * n_de]
        np.subtract(flat_col[1:], flat_col[:-1], out=flat_slope[:-1])
        slope[:, -1] = 0.0
        # along de, per pair: flat index j * n_de + i into col and slope
        (fu, lo, g, _), node = self._workspace(de.shape)
        self._coord(de, 0, fu, lo)
        lo += self._row_offset[:k]
        node[...] = lo
        if out is None:
            out = np.empty(de.shape, dtype=F32)
        np.take(col.reshape(-1), node, out=out, mode="clip")
        np.take(slope.reshape(-1), node, out=g, mode="clip")
        g *= fu
        out += g
        return out
