"""The training checkpoint (``model.pt``) and the ``model.npz`` it becomes.

    ckpt = make_checkpoint(arch="D", layers=..., state_dict=net.state_dict(), ...)
    save_checkpoint(ckpt, "model.pt")
    ckpt = load_checkpoint("model.pt")            # torch.load(weights_only=True)
    model_meta(ckpt)                              # what model.npz's meta will hold

Checkpoint keys (docs/FORMATS.md): ``format`` ("deeplocnet-checkpoint-1"),
``arch``, ``layers``, ``state_dict`` (``nn.Sequential`` of Linear/ReLU, no
softmax), ``input_transform``, ``input_offset``, ``input_scale``,
``temperature``, ``training_data`` ({description, sha256, units}),
``metrics``, ``version``; plus ``parameters``, ``paper_units`` and
``training`` (the hyper-parameters), which readers may ignore, and the
optional ``nlos_range`` (the NLOS range model, ``train/nlos_range.py``),
which the exporters copy into the model's meta.

``model.npz`` and ``lut.npz`` are written by ``deeplocnet.export``
(``write_model_npz``, ``write_lut``). The temperature is folded into the last
layer by :func:`fold_temperature` alone (softmax(z / T) is the softmax of the
last layer with ``W`` and ``b`` divided by T): the exporter
(``export/source.py``) and ``checkpoint_arrays`` (numpy inference here, through
the runtime's ``MLPClassifier``) both call it, so the weights a check runs are
the bytes ``model.npz`` holds.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
from numpy.typing import NDArray

from deeplocnet import __version__
from deeplocnet.runtime.classifier import SCHEMA  # the schema the runtime reads, defined once
from deeplocnet.train.models import PAPER_UNIT_COUNTS, parameter_count

FORMAT = "deeplocnet-checkpoint-1"
REQUIRED_KEYS = ("format", "arch", "layers", "state_dict", "input_transform", "input_offset",
             "input_scale", "temperature", "training_data", "metrics", "version")


def make_checkpoint(*, arch: str, layers: list[int], state_dict: dict[str, Any],
                    transform_meta: dict[str, Any], temperature: float,
                    training_data: dict[str, str], metrics: dict[str, Any],
                    training: dict[str, Any]) -> dict[str, Any]:
    """Assemble the checkpoint dict (tensors copied off the module)."""
    if not temperature > 0:
        raise ValueError(f"temperature == {temperature}, must be > 0")
    for key in ("description", "sha256", "units"):
        if key not in training_data:
            raise ValueError(f"training_data lacks {key!r}")
    return {
        "format": FORMAT, "arch": arch, "layers": [int(u) for u in layers],
        "state_dict": {k: v.detach().clone() for k, v in state_dict.items()},
        **transform_meta, "temperature": float(temperature),
        "training_data": dict(training_data), "metrics": metrics,
        "parameters": parameter_count(layers), "paper_units": PAPER_UNIT_COUNTS.get(arch),
        "training": training, "version": __version__,
    }


def save_checkpoint(ckpt: dict[str, Any], path: str) -> None:
    """``torch.save`` to a temporary file, then rename (no half-written checkpoints)."""
    import torch

    tmp = f"{path}.tmp"
    torch.save(ckpt, tmp)
    os.replace(tmp, path)


def load_checkpoint(path: str) -> dict[str, Any]:
    """Load with ``weights_only=True`` and check the format and required keys."""
    import torch

    if not os.path.exists(path):
        raise ValueError(f"{path}: no such file")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - any unreadable file is a user error
        raise ValueError(f"{path}: not a readable checkpoint ({exc})") from None
    if not isinstance(ckpt, dict) or ckpt.get("format") != FORMAT:
        raise ValueError(f"{path}: not a {FORMAT} file")
    missing = [k for k in REQUIRED_KEYS if k not in ckpt]
    if missing:
        raise ValueError(f"{path}: checkpoint lacks {', '.join(missing)}")
    return ckpt


def build_network(ckpt: dict[str, Any]) -> Any:
    """The ``nn.Sequential`` of a checkpoint, weights loaded, in eval mode."""
    from deeplocnet.train.models import build_mlp

    net = build_mlp(list(ckpt["layers"]))
    net.load_state_dict(ckpt["state_dict"])
    return net.eval()


def fold_temperature(weight: NDArray[Any], bias: NDArray[Any], temperature: float
                     ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """The last layer's ``(W / T, b / T)`` as float32: softmax(z / T) == softmax(x W/T + b/T).

    The one temperature fold (the exporter and the checks here both call it).
    The division is done in float64 and rounded to float32 once, so each folded
    weight is the float32 nearest to the exact quotient of the trained float32
    weight by T; dividing in float32 by ``float32(T)`` rounds T first and then
    the quotient, and some of the folded weights (3 % to 25 % in the tests'
    trained networks, about 10 % in the issue's count) land one unit in the
    last place away. float64 is also what wrote the shipped
    ``runtime/models/default_model.npz`` (and the LUT and ONNX made from it),
    so those files stay what a re-export of their checkpoint gives.
    """
    t = float(temperature)
    w = (np.asarray(weight, dtype=np.float32).astype(np.float64) / t).astype(np.float32)
    b = (np.asarray(bias, dtype=np.float32).astype(np.float64) / t).astype(np.float32)
    return w, b


def checkpoint_arrays(ckpt: dict[str, Any], *, fold: bool = True
                      ) -> tuple[list[NDArray[np.float32]], list[NDArray[np.float32]]]:
    """Weights as ``(in, out)`` float32 and biases, temperature folded into the last layer."""
    sd = ckpt["state_dict"]
    names = sorted({k.rsplit(".", 1)[0] for k in sd}, key=lambda s: int(s))
    # C order, as model.npz stores them (the exporter writes np.ascontiguousarray)
    weights = [np.ascontiguousarray(sd[f"{n}.weight"].detach().cpu().numpy().T, dtype=np.float32)
               for n in names]
    biases = [np.ascontiguousarray(sd[f"{n}.bias"].detach().cpu().numpy(), dtype=np.float32) for n in names]
    if fold:
        weights[-1], biases[-1] = fold_temperature(weights[-1], biases[-1], float(ckpt["temperature"]))
    layers = [weights[0].shape[0]] + [w.shape[1] for w in weights]
    if layers != list(ckpt["layers"]):
        raise ValueError(f"state_dict layers {layers} != checkpoint layers {ckpt['layers']}")
    return weights, biases


def model_meta(ckpt: dict[str, Any]) -> dict[str, Any]:
    """The ``meta`` JSON object of model.npz (schema ``SCHEMA``) for this checkpoint."""
    return {
        "schema": SCHEMA, "kind": "mlp", "arch": ckpt["arch"], "layers": list(ckpt["layers"]),
        "parameters": parameter_count(list(ckpt["layers"])),
        "paper_units": ckpt.get("paper_units"),
        "units": ckpt["training_data"].get("units", "m"),
        "input_transform": ckpt["input_transform"],
        "input_offset": [float(v) for v in ckpt["input_offset"]],
        "input_scale": [float(v) for v in ckpt["input_scale"]],
        "temperature": float(ckpt["temperature"]),
        "training_data": {"description": ckpt["training_data"]["description"],
                          "sha256": ckpt["training_data"]["sha256"]},
        "metrics": ckpt["metrics"], "version": ckpt.get("version", __version__),
        # optional: the NLOS range model fitted beside the network (train/nlos_range.py)
        **({"nlos_range": ckpt["nlos_range"]} if ckpt.get("nlos_range") is not None else {}),
    }
