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

import os
import zipfile
from importlib import resources
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deeplocnet.runtime._npz import read_archive, read_meta
from deeplocnet.runtime.nlos_range import NLOSRange, from_classifier_meta

F32 = np.float32
SCHEMA = 1
P_STEPS = 65535  # a uint16 p_los table stores round(p * P_STEPS)
GENERAL_BLOCK = 32_768  # pairs per block of the LUT's general path (temporaries of 128-256 KiB)
TRANSFORMS = ("none", "log1p")  # input / axis transforms: the one list (train and export read it)
# an archive whose entries declare more than this, uncompressed, is refused before any of it is
# decompressed (a compression bomb: 767 KB on disk, 1.5 GiB out); the shipped LUT holds 3.3 MB
MAX_UNCOMPRESSED_BYTES = 256 * 2**20
# (de, dr) probe grid an MLP file is evaluated on at load: finite weights can still overflow
PROBE_M = (0.0, 0.5, 3.0, 15.0, 60.0, 250.0)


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
    arrays = read_archive(path, MAX_UNCOMPRESSED_BYTES, "a model file",
                          lambda zf, member: _read_transposed(zf, member) if member == "p_los.npy" else None)
    meta = read_meta(path, arrays.pop("meta", None), "deeplocnet model file")
    if meta.get("schema") != SCHEMA:
        raise ValueError(f"{path}: meta schema == {meta.get('schema')!r}, this runtime reads {SCHEMA}")
    return arrays, meta


def _read_transposed(zf: zipfile.ZipFile, member: str) -> NDArray[Any] | None:
    """A 2-D C-order numeric ``.npy`` member read in blocks of rows into a column-major copy,
    returned as its (rows, cols) view: the LUT's dr-major table with one copy of it in memory
    during the load, not two (read, then transposed). None if the member is anything else."""
    fmt = np.lib.format
    with zf.open(member) as fh:
        version = fmt.read_magic(fh)
        if version == (1, 0):
            shape, fortran, dtype = fmt.read_array_header_1_0(fh)
        elif version == (2, 0):
            shape, fortran, dtype = fmt.read_array_header_2_0(fh)
        else:
            return None
        if len(shape) != 2 or fortran or dtype.kind not in "uif" or min(shape) < 1:
            return None
        n, m = shape
        out = np.empty((m, n), dtype=dtype)
        step = max(1, 2**16 // m)                    # rows a block: about 128 KiB of uint16
        for r in range(0, n, step):
            k = min(step, n - r)
            buf = fh.read(k * m * dtype.itemsize)
            if len(buf) != k * m * dtype.itemsize:
                raise ValueError(f"{member} is truncated")
            out[:, r:r + k] = np.frombuffer(buf, dtype=dtype).reshape(k, m).T
    return out.T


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
        # finite weights can still overflow float32 (1e30 x 1e30): NaN everywhere at run time
        g = np.array(PROBE_M, dtype=F32)
        de_g, dr_g = np.meshgrid(g, g)
        with np.errstate(all="ignore"):
            z = self.logits(np.stack([de_g.ravel(), dr_g.ravel()], axis=1))
        if not np.all(np.isfinite(z)):
            raise ValueError(f"{path}: refused, the network's outputs overflow (inf/NaN) on a probe "
                             f"grid of (de, dr) in {list(PROBE_M)} m: weights too large for float32")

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


class _Axis:
    """One LUT axis: its nodes on a fine grid uniform in the transformed coordinate.

    ``u = (T(d) - t0) * inv_h`` is the position on the fine grid (``n_fine``
    nodes, arithmetic, no search); the table's nodes are a subset of the fine
    grid's (all of them for a uniform axis), so the fine cell ``f = floor(u)``
    names the table cell ``cell[f]`` and the position in it is
    ``(u - start[f]) * inv_w[f]``: linear in T(d) inside a table cell, as the
    format says, with the cell found by two small gathers instead of a search.
    """

    def __init__(self, path: str, name: str, nodes: NDArray[np.float64], transform: str,
                 n_fine: int | None) -> None:
        if nodes[0] < 0:
            raise ValueError(f"{path}: {name} starts at {nodes[0]}, must start at >= 0 m")
        t = np.log1p(nodes) if transform == "log1p" else nodes
        n = int(nodes.size)
        if n_fine is None:          # no fine grid declared: the nodes themselves must be uniform
            step = np.diff(t)
            if np.any(step <= 0) or np.ptp(step) > 1e-6 * max(1.0, abs(float(step.mean()))):
                raise ValueError(f"{path}: {name} is not uniform in the {transform} coordinate")
            n_fine = n
        if n_fine < n or n_fine >= 2**24:
            raise ValueError(f"{path}: meta fine_grid for {name} == {n_fine}, must be in [{n}, 2**24)")
        h = (t[-1] - t[0]) / (n_fine - 1) if t[-1] > t[0] else 0.0
        pos = (t - t[0]) / h if h > 0 else np.zeros(n)
        idx = np.rint(pos)
        if (h <= 0 or np.any(np.abs(pos - idx) > 1e-4) or np.any(np.diff(idx) <= 0)
                or idx[0] != 0 or idx[-1] != n_fine - 1):
            raise ValueError(f"{path}: {name}'s nodes are not nodes of a {n_fine}-node grid uniform "
                             f"in the {transform} coordinate (meta fine_grid)")
        self.n, self.n_fine = n, int(n_fine)
        self.t0, self.inv_h = F32(t[0]), F32(1.0 / h)
        self.uniform = n == self.n_fine
        fi = idx.astype(np.intp)                                  # fine index of each table node
        cell = np.repeat(np.arange(n - 1), np.diff(fi))           # table cell of each fine cell
        cell = np.append(cell, n - 2)                             # the last fine node: last cell
        self.cell = cell.astype(np.intp)                          # (n_fine,)
        self.start = fi[self.cell].astype(F32)                    # fine index of its lower node
        self.inv_w = (1.0 / np.diff(fi)[self.cell]).astype(F32)   # 1 / the cell's width in fine cells
        # the table's line along this axis sampled at every fine node: node i of the fine grid
        # is table node cell[i] plus frac[i] of the cell (exact: linear in T inside a cell)
        self.frac = ((np.arange(self.n_fine) - self.start) * self.inv_w).astype(F32)

    @property
    def nbytes(self) -> int:
        return 0 if self.uniform else int(self.cell.nbytes + self.start.nbytes + self.inv_w.nbytes
                                           + self.frac.nbytes)


class LUTClassifier(Classifier):
    """p_LOS by bilinear interpolation on a grid in the transformed axis coordinate.

    The axes' nodes are uniform in that coordinate, or (meta ``fine_grid``)
    a subset of the nodes of a finer uniform grid: resolution where p_LOS
    changes, coarser cells where it does not (docs/FORMATS.md). A uint16
    table stays uint16 in memory (half the float32 bytes); it is scaled by
    1/65535 in the gathers' arithmetic. Inputs outside the grid clamp to its
    edge (negative or NaN distances count as 0). Work buffers are reused for
    calls up to the size given to :meth:`reserve` (the filters reserve
    their (rows, N) when built); the general path (any other call shape)
    allocates its temporaries per call. Not thread-safe: one classifier per
    thread, or share it between filters stepped from one thread.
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
        if raw.shape != (de_axis.size, dr_axis.size):
            raise ValueError(
                f"{path}: p_los shape {raw.shape} != (len(de_axis), len(dr_axis)) "
                f"= ({de_axis.size}, {dr_axis.size})"
            )
        if raw.size >= 2**24:  # flat node indices are formed exactly in float32
            raise ValueError(f"{path}: p_los has {raw.size} nodes, at most 2**24 - 1 supported")
        # held dr-major, (n_dr, n_de) contiguous: the filters' path gathers two table lines per AP,
        # contiguous here, n_dr values apart in the file's order (bench.candidates, dr_major rows)
        if raw.dtype.kind == "u" and raw.dtype.itemsize == 2:  # quantised (docs/FORMATS.md): kept so
            by_dr = np.ascontiguousarray(raw.T)
            self.scale = F32(1.0 / P_STEPS)
        elif raw.dtype.kind == "f":
            by_dr = np.ascontiguousarray(_float_array(path, "p_los", raw).T, dtype=F32)
            if by_dr.min() < 0 or by_dr.max() > 1:
                raise ValueError(f"{path}: p_los holds values outside [0, 1]")
            self.scale = F32(1.0)
        else:
            raise ValueError(f"{path}: p_los has dtype {raw.dtype}, must be uint16 or floating point")
        del raw
        self.transform = str(meta.get("axis_transform", "none"))
        if self.transform not in TRANSFORMS:
            raise ValueError(f"{path}: axis_transform == {self.transform!r}, must be one of {TRANSFORMS}")
        fine = meta.get("fine_grid")
        if fine is not None and (not isinstance(fine, list) or len(fine) != 2
                                 or not all(isinstance(v, int) and not isinstance(v, bool) for v in fine)):
            raise ValueError(f"{path}: meta fine_grid == {fine!r}, must be two integers")
        self._ax = [_Axis(path, name, axis, self.transform, None if fine is None else fine[i])
                    for i, (name, axis) in enumerate((("de_axis", de_axis), ("dr_axis", dr_axis)))]
        self.meta = meta
        self.nlos_range = from_classifier_meta(meta, path)
        self._by_dr = by_dr
        self.stored = by_dr.T               # (n_de, n_dr) view of the held table, as stored
        self._flat = by_dr.ravel()          # node (i_de, i_dr) at i_dr * n_de + i_de
        self.de_axis, self.dr_axis = de_axis, dr_axis
        self._capacity = 0
        self._fu = np.empty(0, dtype=F32)
        self._node = np.empty(0, dtype=np.intp)
        self._node32 = np.empty(0, dtype=np.int32)
        # the per-AP path (see _p_los_rows): per-row buffers, sized by reserve(rows=...)
        self._rows = 0
        # flat, viewed (k, n) or node-major (n, k) for a call on k rows (see _p_los_rows)
        self._line = np.empty(0, dtype=F32)                # (k, n_de): along de at the row's dr
        self._dline = np.empty(0, dtype=F32)               # its difference / dr step
        self._raw = [np.empty((0, 0), dtype=by_dr.dtype)] * 2   # uint16 tables: the gathered lines
        self._col = np.empty(0, dtype=F32)                 # (n_fine_de, k): on the fine de grid
        self._slope = np.empty(0, dtype=F32)
        # (n_fine_de, k): frac of each fine node repeated along the k rows, for the k of the last
        # call (_frac_k): a same-shape multiply is ~5x faster here than the (n_fine, 1) broadcast
        self._frac_rows = np.empty(0, dtype=F32)
        self._frac_k = 0
        self._row_offset = np.empty((0, 1), dtype=F32)     # (k, 1): the row index
        # the rows path's views of these buffers for a (k, N) call, made once per shape (making
        # them, some 30 slices and reshapes, costs ~13 us a call); cleared when buffers change
        self._views: dict[tuple[int, ...], tuple[Any, ...]] = {}

    @property
    def table(self) -> NDArray[np.float32]:
        """p_LOS at the nodes, ``(n_de, n_dr)`` float32: a new array each call (the held table
        is :attr:`stored`, uint16 for a quantised file)."""
        return (self.stored * self.scale).astype(F32)

    def reserve(self, size: int, rows: int = 0) -> None:
        self._views.clear()
        if size > self._capacity:
            self._fu = np.empty(size, dtype=F32)
            self._node = np.empty(size, dtype=np.intp)
            self._node32 = np.empty(size, dtype=np.int32)
            self._capacity = size
        de = self._ax[0]
        if rows > self._rows and rows * de.n_fine < 2**24:
            self._line = np.empty(rows * de.n, dtype=F32)
            self._dline = np.empty(rows * de.n, dtype=F32)
            if self._by_dr.dtype != F32:
                self._raw = [np.empty((rows, de.n), dtype=self._by_dr.dtype) for _ in range(2)]
            if not de.uniform:
                self._col = np.empty(rows * de.n_fine, dtype=F32)
                self._slope = np.empty(rows * de.n_fine, dtype=F32)
                self._frac_rows = np.empty(rows * de.n_fine, dtype=F32)
                self._frac_k = 0
            self._row_offset = np.arange(rows).astype(F32)[:, None]
            self._rows = rows

    @property
    def nbytes(self) -> int:
        bufs = [self._by_dr, self._fu, self._node, self._node32, self._line, self._dline, *self._raw,
                self._col, self._slope, self._frac_rows, self._row_offset]
        return int(sum(b.nbytes for b in bufs) + sum(a.nbytes for a in self._ax))

    def _position(self, d: NDArray[Any], axis: int, u: NDArray[np.float32],
                  zeros: NDArray[np.float32] | None = None) -> None:
        """``u`` <- the position on the axis's fine grid, clamped to [0, n_fine - 1]. ``zeros``:
        scratch shaped like ``u`` that does not overlap ``d`` (filled with 0 here), or None."""
        ax = self._ax[axis]
        # fmax, not maximum: NaN becomes 0 too. Against an array of zeros: numpy 2.4's float32
        # fmax (like maximum, minimum) has no SIMD loop for a scalar operand here, ~6x slower.
        # Distances known >= 0 (the min is NaN if any is: the comparison fails) need neither
        log1p = self.transform == "log1p"
        nonneg = d.size > 0 and float(np.minimum.reduce(d, axis=None)) >= 0.0   # np.min: +2 us
        if zeros is not None and nonneg:
            if log1p:
                np.add(d, F32(1.0), out=u, casting="same_kind")
            else:
                np.copyto(u, d, casting="same_kind")
        elif nonneg:                      # what fmax(d, 0) into u, then + 1 in float32, gives
            np.copyto(u, d, casting="same_kind")
            if log1p:
                u += F32(1.0)
        else:
            if zeros is not None:
                zeros.fill(0.0)
            np.fmax(d, F32(0.0) if zeros is None else zeros, out=u)
            if log1p:
                u += F32(1.0)
        if log1p:
            # log(1 + d), not log1p: float32 log1p has no SIMD loop here (2.1x the whole call,
            # bench.candidates lut.log); 1 + d rounds d to 2**-24 relative, < 2e-6 in p_LOS
            np.log(u, out=u)
        if ax.t0 != 0:                    # an axis starting at 0 m: t0 is 0
            u -= ax.t0
        u *= ax.inv_h
        # (ndarray methods here and below, not np.clip / np.take: the same call without numpy's
        # Python wrapper, which costs 1.4 us (take) to 3.6 us (clip) a call here)
        u.clip(F32(0.0), F32(ax.n_fine - 1), out=u)       # clamp outside the domain

    def _fine(self, d: NDArray[Any], axis: int, u: NDArray[np.float32], lo: NDArray[np.float32]) -> None:
        """``lo`` <- the fine cell's lower node (a float), ``u`` <- position in that fine cell."""
        self._position(d, axis, u, None if np.may_share_memory(lo, d) else lo)
        np.floor(u, out=lo)
        # the last node: the last cell (clip, not minimum: the same, and faster, see _position)
        lo.clip(F32(0.0), F32(self._ax[axis].n_fine - 2), out=lo)
        u -= lo

    def _cells(self, d: NDArray[Any], axis: int) -> tuple[NDArray[np.float32], NDArray[np.intp]]:
        """Table cell (intp) and position in it (float32) for any-shaped ``d``: allocates."""
        ax = self._ax[axis]
        d = np.asarray(d)
        u = np.empty(d.shape, dtype=F32)
        if ax.uniform:
            lo = np.empty(d.shape, dtype=F32)
            self._fine(d, axis, u, lo)
            return u, lo.astype(np.int32).astype(np.intp)   # through int32: see _p_los_rows
        self._position(d, axis, u)
        fi = u.astype(np.int32).astype(np.intp)           # floor: u >= 0
        # fi is in [0, n_fine - 1] ("wrap" is "clip" here, and cheaper); the last fine node
        # (u = n_fine - 1) names the last table cell as fine cell n_fine - 2 does, with the
        # same start and width: position 1 in it, no clamp needed
        u -= ax.start.take(fi, mode="wrap")               # the table cell's lower node, fine units
        u *= ax.inv_w.take(fi, mode="wrap")
        return u, ax.cell.take(fi, mode="wrap")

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
        de_f = np.ascontiguousarray(np.broadcast_to(de, shape)).reshape(-1)   # views when they can be
        dr_f = np.ascontiguousarray(np.broadcast_to(dr, shape)).reshape(-1)
        if out is None:
            out = np.empty(shape, dtype=F32)
        direct = out.flags.c_contiguous and out.dtype == F32
        flat_out = out.reshape(-1) if direct else np.empty(de_f.size, dtype=F32)
        # blocks of GENERAL_BLOCK pairs: the temporaries stay small (heap, cache), not fresh
        # page-faulted (n,) arrays each call
        for s0 in range(0, de_f.size, GENERAL_BLOCK):
            part = slice(s0, s0 + GENERAL_BLOCK)
            self._bilinear(de_f[part], dr_f[part], flat_out[part])
        if not direct:
            out[...] = flat_out.reshape(shape)
        return out

    def _bilinear(self, de: NDArray[Any], dr: NDArray[Any], out: NDArray[np.float32]) -> None:
        """The general path on one block of flat pairs, written into ``out``."""
        fu, i = self._cells(de, 0)
        fv, j = self._cells(dr, 1)
        n_de = self._ax[0].n
        node = j * n_de + i                               # flat index of the lower-left node
        flat = self._flat                                 # dr-major: +1 along de, +n_de along dr
        # cells are <= n - 2 on both axes, so every node below is in range: "wrap" is "clip" here
        a = np.take(flat, node, mode="wrap").astype(F32)  # p00
        node += n_de
        b = np.take(flat, node, mode="wrap").astype(F32)  # p01
        b -= a
        b *= fv
        a += b                                            # row lo interpolated along dr
        node += 1
        b = np.take(flat, node, mode="wrap").astype(F32)  # p11
        node -= n_de
        np.copyto(out, np.take(flat, node, mode="wrap"), casting="unsafe")  # p10
        b -= out
        b *= fv
        out += b                                          # row hi interpolated along dr
        out -= a
        out *= fu
        out += a
        if self.scale != 1:
            out *= self.scale

    def _row_views(self, shape: tuple[int, ...]) -> tuple[Any, ...]:
        """The views :meth:`_p_los_rows` works in for a ``(k, N)`` call, made and kept."""
        k, size = shape[0], shape[0] * shape[1]
        ax = self._ax[0]
        n_de = ax.n
        line = self._line[: n_de * k].reshape(k, n_de)     # row-major first: the dr step is
        dline = self._dline[: n_de * k].reshape(k, n_de)   # contiguous work
        line_t = self._dline[: n_de * k].reshape(n_de, k)  # then node-major, in dline's bytes
        diff_t = self._line[: n_de * k].reshape(n_de, k)   # and line's
        if ax.uniform:
            col, slope, frac = line_t, diff_t, None
        else:
            n_fine = ax.n_fine
            col = self._col[: n_fine * k].reshape(n_fine, k)
            slope = self._slope[: n_fine * k].reshape(n_fine, k)
            frac = self._frac_rows[: n_fine * k].reshape(n_fine, k)
        flat_l, flat_d = line_t.reshape(-1), diff_t.reshape(-1)
        flat_col, flat_slope = col.reshape(-1), slope.reshape(-1)
        views = (line, dline, self._raw[0][:k], self._raw[1][:k], line_t, diff_t, col, slope, frac,
                 flat_l[k:], flat_l[:-k], flat_d[:-k], flat_col[k:], flat_col[:-k], flat_slope[:-k],
                 flat_col, flat_slope, self._fu[:size].reshape(shape), self._node[:size].reshape(shape),
                 self._node32[:size].reshape(shape), self._row_offset[:k])
        if len(self._views) >= 64:                         # a few row counts at most, in practice
            self._views.clear()
        self._views[shape] = views
        return views

    def _p_los_rows(self, de: NDArray[Any], dr: NDArray[Any], out: NDArray[np.float32] | None,
                    ) -> NDArray[np.float32]:
        """The filters' case: ``de`` (k, N) against one ``dr`` per row, (k, 1).

        Bilinear interpolation is separable: interpolate the table along dr
        once per row (k lines of the dr-major table, two contiguous lines
        per row), resample each line onto the fine de grid if the de axis is
        not uniform (piecewise linear on a subset of the fine nodes stays the
        same function), take its forward difference along de (``slope``),
        then each pair is one linear interpolation along de:
        ``col[i] + u * slope[i]``. Two gathers per pair, whatever the table,
        and no (k, N) work on dr; the same function as the general path to
        float32 rounding (the operations differ in order).

        After the dr step the lines are copied node-major, ``(n, k)`` (node i of
        row j at ``i k + j``), so the resampling gathers whole k-value rows, not
        single values (20 rows x 2049 fine nodes: 2 x 9 us instead of 2 x 91 us,
        for a 45 us transposing copy; the same values and operations).
        """
        k = de.shape[0]
        ax = self._ax[0]
        views = self._views.get(de.shape) or self._row_views(de.shape)
        (line, dline, r0, r1, line_t, diff_t, col, slope, frac, lead_l, lag_l, lag_d, lead_c, lag_c,
         lag_s, flat_col, flat_slope, fu, node, node32, row_offset) = views
        v, iv = self._cells(dr.reshape(k), 1)              # k values: small temporaries
        if self._by_dr.dtype == F32:
            self._by_dr.take(iv, axis=0, out=line, mode="clip")            # T[:, iv_j], contiguous
            self._by_dr.take(iv + 1, axis=0, out=dline, mode="clip")       # T[:, iv_j + 1]
        else:  # uint16: gathered as stored, then cast (numpy's take does not cast)
            self._by_dr.take(iv, axis=0, out=r0, mode="clip")
            self._by_dr.take(iv + 1, axis=0, out=r1, mode="clip")
            np.copyto(line, r0)
            np.copyto(dline, r1)
        dline -= line
        dline *= v[:, None]
        line += dline                                      # the table along de at each row's dr
        # node-major from here: one transposing copy, into dline's (dead) bytes
        np.copyto(line_t, line.T)
        if not ax.uniform:
            # onto the fine de grid: col[i] = line[cell_i] + frac_i * (line[cell_i + 1] - line[cell_i]);
            # the difference along de into line's (dead) bytes (diff_t; last node: unused)
            np.subtract(lead_l, lag_l, out=lag_d)
            # cell_i <= n_de - 2 by construction: "wrap" is "clip" here, and cheaper
            line_t.take(ax.cell, axis=0, out=col, mode="wrap")
            diff_t.take(ax.cell, axis=0, out=slope, mode="wrap")
            if self._frac_k != k:                              # the same values for every row
                np.copyto(frac, ax.frac[:, None])
                self._frac_k = k
            slope *= frac
            col += slope
        if self.scale != 1:
            col *= self.scale
        # forward difference along de (contiguous: node i + 1 is k values on); the last node's is 0
        np.subtract(lead_c, lag_c, out=lag_s)
        slope[-1] = 0.0
        # along de, per pair: flat index i k + j into col and slope. The last fine node
        # (u = n_fine - 1, de at or beyond the axis's end) is its own cell at position 0: col
        # there is the line's last value and slope 0, so no clamp of i to n_fine - 2 is needed
        if out is None:
            out = np.empty(de.shape, dtype=F32)
        self._position(de, 0, fu, None if np.may_share_memory(out, de) else out)
        np.floor(fu, out=out)                              # out holds the lower node for now
        fu -= out
        out *= F32(k)                                      # exact: k n_fine < 2**24 (reserve)
        out += row_offset
        # to intp through int32 (exact below 2**24): numpy 2.4 casts float32 -> int32 with SIMD
        # and int32 -> int64 too, float32 -> int64 one value at a time (2x the two here)
        np.copyto(node32, out, casting="unsafe")
        node[...] = node32
        # mode="wrap" (cheaper than "clip"; "raise" buffers): in range by construction, u is
        # finite and clipped to [0, n_fine - 1] (NaN is 0), so floor(u) k + j < n_fine k.
        # It must stay so: numpy wraps a far index by repeated addition (a NaN's index, -2**63,
        # would take years); the hostile-distances test covers NaN, +-inf and the last node
        flat_slope.take(node, out=out, mode="wrap")
        out *= fu
        flat_col.take(node, out=fu, mode="wrap")
        out += fu                                          # col + u * slope
        return out
