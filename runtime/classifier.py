"""LOS/NLOS classifier inference from ``model.npz`` (MLP) or ``lut.npz`` (table).

    clf = Classifier.load("lut.npz")          # or "model.npz", or load_default()
    probs = clf.predict_proba(de, dr)         # (n, 2): [p_LOS, p_NLOS]
    clf.p_los(de, dr, out=buf)                # p_LOS only, any shape, no allocation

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

F32 = np.float32
SCHEMA = 1
_TRANSFORMS = ("none", "log1p")


class Classifier:
    """Base class: ``p_los`` is the one thing subclasses implement."""

    meta: dict[str, Any]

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
        """The shipped trained model, in its lookup-table form."""
        ref = resources.files("deeplocnet.runtime").joinpath("models/default_lut.npz")
        with resources.as_file(ref) as p:
            if not p.is_file():
                raise FileNotFoundError(
                    f"no default model is shipped at {p}; build one with "
                    "'deeplocnet build-default-model' or pass Classifier.load(path)"
                )
            return Classifier.load(p)

    def p_los(
        self, de: NDArray[np.floating[Any]], dr: NDArray[np.floating[Any]],
        out: NDArray[np.float32] | None = None,
    ) -> NDArray[np.float32]:
        raise NotImplementedError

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
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except ValueError as exc:  # object arrays need pickle: refuse them
        raise ValueError(f"{path}: refused, holds pickled objects ({exc})") from None
    except (zipfile.BadZipFile, EOFError, OSError) as exc:
        raise ValueError(f"{path}: not a readable .npz file (truncated or foreign: {exc})") from None
    if "meta" not in arrays:
        raise ValueError(f"{path}: no 'meta' entry, not a deeplocnet model file")
    try:
        meta = json.loads(str(arrays.pop("meta")))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: meta is not valid JSON ({exc})") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{path}: meta is not a JSON object")
    if meta.get("schema") != SCHEMA:
        raise ValueError(f"{path}: meta schema == {meta.get('schema')!r}, this runtime reads {SCHEMA}")
    return arrays, meta


def _transform(name: str, x: NDArray[np.float32]) -> NDArray[np.float32]:
    if name == "log1p":
        np.log1p(np.maximum(x, 0.0, out=x), out=x)
    return x


class MLPClassifier(Classifier):
    """Dense ReLU network with a softmax head, evaluated in float32 numpy."""

    def __init__(self, arrays: dict[str, NDArray[Any]], meta: dict[str, Any], path: str = "") -> None:
        n_layers = sum(1 for k in arrays if k.startswith("W"))
        if n_layers == 0:
            raise ValueError(f"{path}: no weight arrays W0.. in an mlp file")
        self.weights: list[NDArray[np.float32]] = []
        self.biases: list[NDArray[np.float32]] = []
        fan_in = 2
        for i in range(n_layers):
            if f"W{i}" not in arrays or f"b{i}" not in arrays:
                raise ValueError(f"{path}: layer {i} is missing W{i} or b{i}")
            w, b = arrays[f"W{i}"], arrays[f"b{i}"]
            if w.ndim != 2 or w.shape[0] != fan_in or b.shape != (w.shape[1],):
                raise ValueError(
                    f"{path}: layer {i} shapes W{w.shape} b{b.shape} do not chain from {fan_in} inputs"
                )
            if not (np.all(np.isfinite(w)) and np.all(np.isfinite(b))):
                raise ValueError(f"{path}: layer {i} holds non-finite weights")
            self.weights.append(w.astype(F32))
            self.biases.append(b.astype(F32))
            fan_in = w.shape[1]
        if fan_in != 2:
            raise ValueError(f"{path}: last layer has {fan_in} outputs, must be 2 (LOS, NLOS)")
        n_params = sum(w.size + b.size for w, b in zip(self.weights, self.biases, strict=True))
        if "parameters" in meta and int(meta["parameters"]) != n_params:
            raise ValueError(
                f"{path}: meta parameters == {meta['parameters']}, arrays hold {n_params}"
            )
        self.transform = str(meta.get("input_transform", "none"))
        if self.transform not in _TRANSFORMS:
            raise ValueError(f"{path}: input_transform == {self.transform!r}, must be one of {_TRANSFORMS}")
        self.offset = np.asarray(meta.get("input_offset", [0.0, 0.0]), dtype=F32).reshape(2)
        self.scale = np.asarray(meta.get("input_scale", [1.0, 1.0]), dtype=F32).reshape(2)
        if not np.all(self.scale > 0):
            raise ValueError(f"{path}: input_scale == {self.scale.tolist()}, must be > 0")
        self.meta = meta
        self.n_parameters = n_params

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
    """p_LOS by bilinear interpolation on a grid uniform in the transformed axis."""

    def __init__(self, arrays: dict[str, NDArray[Any]], meta: dict[str, Any], path: str = "") -> None:
        for k in ("de_axis", "dr_axis", "p_los"):
            if k not in arrays:
                raise ValueError(f"{path}: lut file is missing {k}")
        de_axis = arrays["de_axis"].astype(np.float64)
        dr_axis = arrays["dr_axis"].astype(np.float64)
        table = arrays["p_los"]
        if de_axis.ndim != 1 or dr_axis.ndim != 1 or min(de_axis.size, dr_axis.size) < 2:
            raise ValueError(f"{path}: axes must be 1-D with at least 2 nodes")
        if table.shape != (de_axis.size, dr_axis.size):
            raise ValueError(
                f"{path}: p_los shape {table.shape} != (len(de_axis), len(dr_axis)) "
                f"= ({de_axis.size}, {dr_axis.size})"
            )
        if not np.all(np.isfinite(table)) or table.min() < 0 or table.max() > 1:
            raise ValueError(f"{path}: p_los holds values outside [0, 1]")
        self.transform = str(meta.get("axis_transform", "none"))
        if self.transform not in _TRANSFORMS:
            raise ValueError(f"{path}: axis_transform == {self.transform!r}, must be one of {_TRANSFORMS}")
        self.meta = meta
        self.table = np.ascontiguousarray(table, dtype=F32)
        self.de_axis, self.dr_axis = de_axis, dr_axis
        # cell lookup by arithmetic: u = (T(d) - T(d0)) / h, checked uniform here
        self._axes = []
        for name, axis in (("de_axis", de_axis), ("dr_axis", dr_axis)):
            t = np.log1p(axis) if self.transform == "log1p" else axis
            step = np.diff(t)
            if np.any(step <= 0) or np.ptp(step) > 1e-6 * max(1.0, abs(float(step.mean()))):
                raise ValueError(f"{path}: {name} is not uniform in the {self.transform} coordinate")
            self._axes.append((F32(t[0]), F32(1.0 / step.mean()), axis.size))
        self._capacity = 0
        self._fbuf: list[NDArray[np.float32]] = []
        self._ibuf: list[NDArray[np.intp]] = []

    def _workspace(self, shape: tuple[int, ...]) -> tuple[list[NDArray[np.float32]], list[NDArray[np.intp]]]:
        # one flat buffer per role, grown only when a larger input arrives, so a
        # filter calling with (k, N) for varying k allocates once
        size = int(np.prod(shape))
        if size > self._capacity:
            self._fbuf = [np.empty(size, dtype=F32) for _ in range(4)]
            self._ibuf = [np.empty(size, dtype=np.intp) for _ in range(2)]
            self._capacity = size
        return ([b[:size].reshape(shape) for b in self._fbuf],
                [b[:size].reshape(shape) for b in self._ibuf])

    def _coord(self, d: NDArray[Any], axis: int, u: NDArray[np.float32], i: NDArray[np.intp]) -> None:
        t0, inv_h, n = self._axes[axis]
        np.maximum(d, 0.0, out=u)
        if self.transform == "log1p":
            np.log1p(u, out=u)
        u -= t0
        u *= inv_h
        np.clip(u, 0.0, n - 1, out=u)   # clamp outside the domain
        i[...] = u                       # u >= 0, so truncation is floor
        np.minimum(i, n - 2, out=i)      # the last node belongs to the last cell
        u -= i

    def p_los(
        self, de: NDArray[np.floating[Any]], dr: NDArray[np.floating[Any]],
        out: NDArray[np.float32] | None = None,
    ) -> NDArray[np.float32]:
        de = np.asarray(de)
        dr = np.asarray(dr)
        shape = np.broadcast_shapes(de.shape, dr.shape)
        (fu, fv, a, b), (iu, iv) = self._workspace(shape)
        self._coord(de, 0, fu, iu)
        self._coord(dr, 1, fv, iv)
        n_dr = self.table.shape[1]
        iu *= n_dr
        iu += iv                          # flat index of the lower-left node
        flat = self.table.ravel()
        np.take(flat, iu, out=a)          # p00
        iu += 1
        np.take(flat, iu, out=b)          # p01
        b -= a
        b *= fv
        a += b                            # row lo interpolated along dr
        iu += n_dr
        np.take(flat, iu, out=b)          # p11
        iu -= 1
        if out is None:
            out = np.empty(shape, dtype=F32)
        np.take(flat, iu, out=out)        # p10
        b -= out
        b *= fv
        out += b                          # row hi interpolated along dr
        out -= a
        out *= fu
        out += a
        return out
