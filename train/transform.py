"""The input transform a model carries: raw ``(de, dr)`` metres -> network input.

    t = InputTransform.fit(de, dr, kind="log1p")   # offset/scale from training data
    x = t.apply(de, dr)                            # (n, 2) float32
    t.to_meta()                                    # keys for checkpoint / model.npz

``x = (T([de, dr]) - offset) / scale`` with ``T`` identity ("none") or
``log1p``. log1p is the default: RSSI ranging error is multiplicative (a wall
scales ``dr``), so in log space the LOS/NLOS boundary is close to a line
``log dr - log de = const`` at every distance, and the huge ``dr`` of deep
NLOS (the authors' file reaches 1e7 map units) stays in a sane range.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deeplocnet.runtime.classifier import TRANSFORMS  # the runtime reads these; one list


def _forward(kind: str, de: ArrayLike, dr: ArrayLike) -> NDArray[np.float64]:
    d = np.stack([np.asarray(de, dtype=np.float64).ravel(),
                  np.asarray(dr, dtype=np.float64).ravel()], axis=1)
    return np.log1p(d) if kind == "log1p" else d


@dataclass(frozen=True)
class InputTransform:
    kind: str
    offset: tuple[float, float]
    scale: tuple[float, float]

    def __post_init__(self) -> None:
        if self.kind not in TRANSFORMS:
            raise ValueError(f"input_transform == {self.kind!r}, must be one of {TRANSFORMS}")
        if len(self.offset) != 2 or len(self.scale) != 2 or not all(s > 0 for s in self.scale):
            raise ValueError(f"input_offset {self.offset}, input_scale {self.scale}: "
                             "need two floats each, scales > 0")

    @classmethod
    def fit(cls, de: ArrayLike, dr: ArrayLike, *, kind: str = "log1p") -> InputTransform:
        """Offset = mean, scale = std of the transformed training inputs."""
        if kind not in TRANSFORMS:
            raise ValueError(f"input_transform == {kind!r}, must be one of {TRANSFORMS}")
        x = _forward(kind, de, dr)
        if x.shape[0] == 0:
            raise ValueError("cannot fit an input transform on no data")
        sd = np.maximum(x.std(axis=0), 1e-6)
        mu = x.mean(axis=0)
        return cls(kind, (float(mu[0]), float(mu[1])), (float(sd[0]), float(sd[1])))

    @classmethod
    def from_meta(cls, meta: dict[str, Any]) -> InputTransform:
        return cls(str(meta["input_transform"]),
                   tuple(float(v) for v in meta["input_offset"]),  # type: ignore[arg-type]
                   tuple(float(v) for v in meta["input_scale"]))  # type: ignore[arg-type]

    def apply(self, de: ArrayLike, dr: ArrayLike) -> NDArray[np.float32]:
        x = (_forward(self.kind, de, dr) - np.asarray(self.offset)) / np.asarray(self.scale)
        return x.astype(np.float32)

    def to_meta(self) -> dict[str, Any]:
        return {"input_transform": self.kind, "input_offset": list(self.offset),
                "input_scale": list(self.scale)}
