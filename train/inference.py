"""numpy inference for trained classifiers, from any of the three files.

    clf = load_predictor("model.pt")        # or model.npz, lut.npz
    p = clf.predict_proba(de, dr)           # (n, 2) [p_LOS, p_NLOS], de/dr raw metres
    clf.meta["arch"], clf.meta["parameters"]

A checkpoint is run through :class:`NumpyMLP` with its temperature folded
into the last layer, exactly as ``model.npz`` stores it, so the numbers match
what the phone computes. ``.npz`` files (model or LUT) go through the
runtime's ``Classifier``: the code that ships is the code measured.
"""

from __future__ import annotations

import os
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deeplocnet.train.transform import InputTransform


class Predictor(Protocol):
    meta: dict[str, Any]

    def predict_proba(self, de: ArrayLike, dr: ArrayLike) -> NDArray[np.float64]: ...


def _two_class(logit_los_minus_nlos: NDArray[np.float64]) -> NDArray[np.float64]:
    # softmax over two logits == sigmoid of their difference; written stably
    p_los = 0.5 * (1.0 + np.tanh(0.5 * logit_los_minus_nlos))
    return np.stack([p_los, 1.0 - p_los], axis=1)


class NumpyMLP:
    """Linear/ReLU stack with softmax, weights ``(in, out)`` float32 as in model.npz."""

    def __init__(self, *, weights: list[NDArray[np.float32]], biases: list[NDArray[np.float32]],
                 transform: InputTransform, meta: dict[str, Any]) -> None:
        if len(weights) != len(biases) or not weights:
            raise ValueError(f"{len(weights)} weight matrices and {len(biases)} bias vectors")
        for i, (w, b) in enumerate(zip(weights, biases, strict=True)):
            if w.ndim != 2 or b.shape != (w.shape[1],):
                raise ValueError(f"layer {i}: W {w.shape} and b {b.shape} do not fit")
        self.weights = [np.ascontiguousarray(w, dtype=np.float32) for w in weights]
        self.biases = [np.ascontiguousarray(b, dtype=np.float32) for b in biases]
        self.transform = transform
        self.meta = meta

    @classmethod
    def from_checkpoint(cls, ckpt: dict[str, Any]) -> NumpyMLP:
        from deeplocnet.train.checkpoint import checkpoint_arrays, model_meta

        w, b = checkpoint_arrays(ckpt, fold_temperature=True)
        return cls(weights=w, biases=b, transform=InputTransform.from_meta(ckpt), meta=model_meta(ckpt))

    def logits(self, de: ArrayLike, dr: ArrayLike, *, chunk: int = 65536) -> NDArray[np.float32]:
        x = self.transform.apply(de, dr)
        out = np.empty((x.shape[0], self.weights[-1].shape[1]), dtype=np.float32)
        last = len(self.weights) - 1
        for s in range(0, x.shape[0], chunk):
            h = x[s:s + chunk]
            for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
                h = h @ w + b
                if i < last:
                    np.maximum(h, 0.0, out=h)
            out[s:s + chunk] = h
        return out

    def predict_proba(self, de: ArrayLike, dr: ArrayLike) -> NDArray[np.float64]:
        z = self.logits(de, dr).astype(np.float64)
        return _two_class(z[:, 0] - z[:, 1])


class _RuntimeAdapter:
    """The runtime's Classifier with the file's meta attached."""

    def __init__(self, clf: Any, meta: dict[str, Any]) -> None:
        self.clf, self.meta = clf, meta

    def predict_proba(self, de: ArrayLike, dr: ArrayLike) -> NDArray[np.float64]:
        return np.asarray(self.clf.predict_proba(np.asarray(de, np.float64),
                                                 np.asarray(dr, np.float64)), dtype=np.float64)


def load_predictor(path: str) -> Predictor:
    """A predictor for ``model.pt``, ``model.npz`` or ``lut.npz`` (npz told apart by meta.kind)."""
    if not os.path.exists(path):
        raise ValueError(f"{path}: no such file")
    if path.endswith(".pt"):
        from deeplocnet.train.checkpoint import load_checkpoint

        return NumpyMLP.from_checkpoint(load_checkpoint(path))
    from deeplocnet.runtime.classifier import Classifier

    clf = Classifier.load(path)
    return _RuntimeAdapter(clf, dict(clf.meta))
