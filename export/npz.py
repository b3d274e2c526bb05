"""``model.npz``: the network as plain arrays, for the numpy runtime and Java.

    meta = write_model_npz(checkpoint_or_model, "model.npz")            # float32
    meta = write_model_npz(model, "model.npz", fp16_path="model_fp16.npz")
    probs = predict_proba(model, de, dr)      # (n, 2) [p_LOS, p_NLOS], float32, by the runtime

Layout (docs/FORMATS.md, schema 1): ``W0..W{L-1}`` float32 ``(in, out)``,
``b0..b{L-1}`` float32 ``(out,)``, ReLU between layers, softmax at the end,
``meta`` a 0-d unicode array holding JSON. No pickle anywhere.
"""

from __future__ import annotations

import json
import os
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deeplocnet.export._io import atomic_path, jsonable
from deeplocnet.export.source import ExportModel, load_source
from deeplocnet.runtime.classifier import MLPClassifier


def model_arrays(model: ExportModel, dtype: type[np.floating[Any]] = np.float32) -> dict[str, Any]:
    """The arrays of ``model.npz`` (``meta`` included) with weights in ``dtype``."""
    arrays: dict[str, Any] = {}
    for i, (w, b) in enumerate(zip(model.weights, model.biases, strict=True)):
        arrays[f"W{i}"] = np.ascontiguousarray(w, dtype=dtype)
        arrays[f"b{i}"] = np.ascontiguousarray(b, dtype=dtype)
    meta = dict(model.meta)
    meta["parameters"] = model.parameters  # the true count, from the arrays themselves
    if dtype is not np.float32:
        meta["weights_dtype"] = np.dtype(dtype).name
    arrays["meta"] = np.array(json.dumps(jsonable(meta), sort_keys=True))  # 0-d unicode
    return arrays


def write_model_npz(
    source: ExportModel | dict[str, Any] | str | os.PathLike[str],
    path: str | os.PathLike[str],
    *,
    fp16_path: str | os.PathLike[str] | None = None,
    compressed: bool = False,
) -> dict[str, Any]:
    """Write ``model.npz`` (and optionally the float16 copy); return the ``meta`` written.

    ``source`` is a checkpoint dict (as the trainer saves it), a path to a
    ``.pt`` / ``.npz``, or an :class:`ExportModel`. Writes are atomic.
    """
    model = load_source(source)
    arrays = model_arrays(model)
    _save(arrays, path, compressed)
    if fp16_path is not None:
        _save(model_arrays(model, np.float16), fp16_path, compressed)
    meta: dict[str, Any] = json.loads(str(arrays["meta"]))
    return meta


def _save(arrays: dict[str, Any], path: str | os.PathLike[str], compressed: bool) -> None:
    with atomic_path(path) as tmp, open(tmp, "wb") as f:  # a file object: no ".npz" appended
        (np.savez_compressed if compressed else np.savez)(f, **arrays)


def runtime_classifier(source: ExportModel | dict[str, Any] | str | os.PathLike[str]) -> MLPClassifier:
    """The runtime's ``MLPClassifier`` on exactly the arrays and meta ``model.npz`` would hold."""
    model = load_source(source)
    arrays = model_arrays(model)
    meta = json.loads(str(arrays.pop("meta")))
    return MLPClassifier(arrays, meta, model.origin)


def predict_proba(
    source: ExportModel | dict[str, Any] | str | os.PathLike[str], de: ArrayLike, dr: ArrayLike
) -> NDArray[np.float32]:
    """``(n, 2)`` float32 ``[p_LOS, p_NLOS]`` by the runtime's forward pass (the one numpy forward)."""
    return runtime_classifier(source).predict_proba(de, dr)
