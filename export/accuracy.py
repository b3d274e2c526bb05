"""Accuracy of each exported file on labelled pairs: what int8, fp16 and the LUT cost.

    acc = file_accuracies(model, {"model.onnx": path, "lut.npz": path}, "data.npz")
    acc["model_int8.onnx"]["change"]     # accuracy minus the torch network's

A decision is LOS when p_LOS >= 0.5. At most ``MAX_PAIRS`` pairs are used
(a seeded sample), so network D stays within seconds.
"""

from __future__ import annotations

import os

import numpy as np
from numpy.typing import NDArray

from deeplocnet.export.parity import reference_probs
from deeplocnet.export.source import ExportModel

MAX_PAIRS = 200_000


def labelled_inputs(
    path: str | os.PathLike[str], model: ExportModel, seed: int = 0
) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
    """``(x (n, 2) raw de/dr, los (n,))`` from a dataset, in the model's units."""
    from deeplocnet.sim.dataset import load_pairs

    pairs = load_pairs(path)
    units = str(model.meta.get("training_data", {}).get("units", "m"))
    if pairs.units != units:
        raise ValueError(f"{path}: units == {pairs.units!r}, the model was trained on {units!r}")
    if len(pairs) == 0:
        raise ValueError(f"{path}: no pairs")
    idx = np.arange(len(pairs))
    if idx.size > MAX_PAIRS:
        idx = np.sort(np.random.default_rng(seed).choice(idx.size, MAX_PAIRS, replace=False))
    x = np.stack([pairs.de[idx], pairs.dr[idx]], axis=1).astype(np.float32)
    return x, np.asarray(pairs.los[idx], dtype=bool)


def file_probs(name: str, path: str, x: NDArray[np.float32]) -> NDArray[np.float32]:
    """Probabilities of one exported file, read the way a phone would."""
    if name.endswith(".npz"):
        from deeplocnet.runtime.classifier import Classifier

        return Classifier.load(path).predict_proba(x[:, 0], x[:, 1])
    from deeplocnet.export.onnx_export import onnx_predict

    return onnx_predict(path, x, ort_format=name.endswith(".ort"))


def file_accuracies(
    model: ExportModel, files: dict[str, str], data: str | os.PathLike[str]
) -> dict[str, dict[str, float]]:
    """``{file: {"accuracy", "change"}}`` plus ``"torch"``, the network itself."""
    x, los = labelled_inputs(data, model)
    base = float(np.mean((reference_probs(model, x)[:, 0] >= 0.5) == los))
    out = {"torch": {"accuracy": base, "change": 0.0, "pairs": float(los.size)}}
    for name, path in files.items():
        acc = float(np.mean((file_probs(name, path, x)[:, 0] >= 0.5) == los))
        out[name] = {"accuracy": acc, "change": acc - base}
    return out
