"""numpy inference for trained classifiers, from any of the three files.

    clf = load_predictor("model.pt")        # or model.npz, lut.npz
    p = clf.predict_proba(de, dr)           # (n, 2) [p_LOS, p_NLOS], de/dr raw metres
    clf.meta["arch"], clf.meta["parameters"]
    clf = checkpoint_predictor(ckpt)        # a checkpoint dict, as the trainer returns it
    time_inference(clf)                     # median seconds of predict_proba on 60,000 pairs

Every file goes through the runtime's ``Classifier`` (``MLPClassifier`` for a
checkpoint and a model.npz, ``LUTClassifier`` for a lut.npz): the code that
ships is the code measured. A checkpoint's temperature is folded into its last
layer by ``train.checkpoint.fold_temperature``, the fold the exporter uses, so
a checkpoint here computes what its ``model.npz`` computes on the phone, to the
bit. Probabilities are the runtime's float32, returned as float64.
"""

from __future__ import annotations

import os
import time
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deeplocnet.runtime.classifier import Classifier, MLPClassifier

N_TIMING = 60_000  # pairs per timed call: 3000 particles x 20 APs


class Predictor(Protocol):
    meta: dict[str, Any]

    def predict_proba(self, de: ArrayLike, dr: ArrayLike) -> NDArray[np.float64]: ...


class RuntimePredictor:
    """The runtime's Classifier with the file's meta attached; float64 ``(n, 2)`` out."""

    def __init__(self, clf: Classifier, meta: dict[str, Any]) -> None:
        self.clf, self.meta = clf, meta

    def predict_proba(self, de: ArrayLike, dr: ArrayLike) -> NDArray[np.float64]:
        return np.asarray(self.clf.predict_proba(np.asarray(de, np.float64),
                                                 np.asarray(dr, np.float64)), dtype=np.float64)


def checkpoint_classifier(ckpt: dict[str, Any], origin: str = "<checkpoint>") -> MLPClassifier:
    """The runtime's ``MLPClassifier`` on a checkpoint's arrays (temperature folded) and meta."""
    from deeplocnet.train.checkpoint import checkpoint_arrays, model_meta

    weights, biases = checkpoint_arrays(ckpt)
    arrays: dict[str, NDArray[Any]] = {f"W{i}": w for i, w in enumerate(weights)}
    arrays.update({f"b{i}": b for i, b in enumerate(biases)})
    return MLPClassifier(arrays, model_meta(ckpt), origin)


def checkpoint_predictor(ckpt: dict[str, Any], origin: str = "<checkpoint>") -> RuntimePredictor:
    """A :class:`Predictor` for a checkpoint dict (see :func:`checkpoint_classifier`)."""
    clf = checkpoint_classifier(ckpt, origin)
    return RuntimePredictor(clf, dict(clf.meta))


def load_predictor(path: str) -> RuntimePredictor:
    """A predictor for ``model.pt``, ``model.npz`` or ``lut.npz`` (npz told apart by meta.kind)."""
    if not os.path.exists(path):
        raise ValueError(f"{path}: no such file")
    if path.endswith(".pt"):
        from deeplocnet.train.checkpoint import load_checkpoint

        return checkpoint_predictor(load_checkpoint(path), path)
    clf = Classifier.load(path)
    return RuntimePredictor(clf, dict(clf.meta))


def time_inference(predictor: Predictor, *, n: int = N_TIMING, repeats: int = 5) -> float:
    """Median seconds of one ``predict_proba`` call on ``n`` pairs (after a warm-up)."""
    rng = np.random.default_rng(0)
    de, dr = rng.uniform(0.5, 30.0, n), rng.uniform(0.5, 60.0, n)
    predictor.predict_proba(de, dr)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        predictor.predict_proba(de, dr)
        times.append(time.perf_counter() - t0)
    return float(np.median(times))
