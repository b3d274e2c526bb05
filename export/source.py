"""What gets exported: a checkpoint (``.pt``) or a ``model.npz``, as one object.

    model = load_source("model.pt")     # torch checkpoint (docs/FORMATS.md)
    model = load_source("model.npz")    # a model.npz (e.g. the shipped default)
    model = from_checkpoint(ckpt_dict)  # the dict the trainer is about to torch.save
    model.weights[i]  # float32 (in, out), calibration temperature folded into the last
    model.meta        # the model.npz meta (schema 1)

Validation is at the door: a missing, truncated or foreign file, or a field
with a bad value, raises ``ValueError`` naming the file and the field.
"""

from __future__ import annotations

import math
import os
import re
import zipfile
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from deeplocnet import __version__
from deeplocnet.export._io import jsonable
from deeplocnet.runtime._npz import read_archive, read_meta
from deeplocnet.runtime.classifier import MAX_UNCOMPRESSED_BYTES, SCHEMA, TRANSFORMS  # defined once
from deeplocnet.runtime.nlos_range import META_KEY as NLOS_RANGE_KEY
from deeplocnet.runtime.nlos_range import NLOSRange
from deeplocnet.train.checkpoint import FORMAT as CHECKPOINT_FORMAT
from deeplocnet.train.checkpoint import REQUIRED_KEYS as CHECKPOINT_KEYS
from deeplocnet.train.checkpoint import fold_temperature

F32 = np.float32


@dataclass
class ExportModel:
    """A validated MLP classifier: weights (temperature folded) and its npz ``meta``."""

    weights: list[NDArray[np.float32]]
    biases: list[NDArray[np.float32]]
    meta: dict[str, Any]
    origin: str = "<dict>"
    # the checkpoint as trained (unfolded, torch tensors) when the source was a .pt
    checkpoint: dict[str, Any] | None = field(default=None, repr=False)

    @property
    def layers(self) -> list[int]:
        return [int(self.weights[0].shape[0])] + [int(w.shape[1]) for w in self.weights]

    @property
    def parameters(self) -> int:
        return int(sum(w.size + b.size for w, b in zip(self.weights, self.biases, strict=True)))

    @property
    def input_transform(self) -> str:
        return str(self.meta["input_transform"])

    @property
    def input_offset(self) -> NDArray[np.float32]:
        return np.asarray(self.meta["input_offset"], dtype=F32)

    @property
    def input_scale(self) -> NDArray[np.float32]:
        return np.asarray(self.meta["input_scale"], dtype=F32)


def default_model_path() -> Path:
    """Where the shipped default lives: ``deeplocnet/runtime/models/default_model.npz``."""
    return Path(str(resources.files("deeplocnet.runtime").joinpath("models/default_model.npz")))


def load_source(source: str | os.PathLike[str] | dict[str, Any] | ExportModel) -> ExportModel:
    """An :class:`ExportModel` from a ``.pt`` path, a ``.npz`` path or a checkpoint dict."""
    if isinstance(source, ExportModel):
        return source
    if isinstance(source, dict):
        return from_checkpoint(source)
    path = os.fspath(source)
    if not os.path.exists(path):
        raise ValueError(f"{path}: no such file")
    if not os.path.isfile(path):
        raise ValueError(f"{path}: not a file")
    foreign = _foreign(path)
    if foreign is not None:
        raise ValueError(f"{path}: not a torch checkpoint or model.npz ({foreign})")
    if _is_npz(path):
        return from_npz(path)
    return from_checkpoint(_torch_load(path), origin=path)


def _foreign(path: str) -> str | None:
    """What the file looks like when it is neither a zip (``.pt``, ``.npz``) nor a legacy
    torch pickle, so the refusal says so instead of numpy's or torch's "pickled" wording."""
    with open(path, "rb") as fh:
        head = fh.read(64)
    if head.startswith(b"PK") or head[:1] == b"\x80":        # zip (torch, npz) / a pickle
        return None
    if head.startswith(b"\x93NUMPY"):
        return "a bare .npy array; export-model reads an .npz archive of W0.., b0.. and meta"
    if head.startswith(b"\x1f\x8b"):
        return "gzip-compressed data; decompress it first"
    text = head.lstrip()
    if text[:1] in (b"{", b"["):
        return "JSON text"
    if not head:
        return "an empty file"
    try:
        head.decode("utf-8")
    except UnicodeDecodeError:
        return "unrecognised binary data"
    return "text"


def _is_npz(path: str) -> bool:
    if path.endswith(".npz"):
        return True
    try:  # torch.save writes a zip too; its members are not .npy files
        with zipfile.ZipFile(path) as z:
            names = z.namelist()
    except (zipfile.BadZipFile, OSError):
        return False
    return bool(names) and all(n.endswith(".npy") for n in names)


def _torch_load(path: str) -> Any:
    try:
        import torch
    except ImportError:  # pragma: no cover - torch is in the export environment
        raise ValueError(f"{path}: reading a .pt checkpoint needs torch (pip install torch)") from None
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # truncated zip, pickle of foreign classes, not a torch file...
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ValueError(
            f"{path}: not a readable torch checkpoint (truncated or foreign: {first[:160]})"
        ) from None


def from_checkpoint(ckpt: Any, origin: str = "<dict>") -> ExportModel:
    """Validate a checkpoint dict (docs/FORMATS.md) and fold its temperature."""
    if not isinstance(ckpt, dict):
        raise ValueError(f"{origin}: holds a {type(ckpt).__name__}, not a deeplocnet checkpoint dict")
    if ckpt.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(
            f"{origin}: format == {ckpt.get('format')!r}, expected {CHECKPOINT_FORMAT!r} "
            "(not a deeplocnet checkpoint)"
        )
    missing = [k for k in CHECKPOINT_KEYS if k not in ckpt]
    if missing:
        raise ValueError(f"{origin}: checkpoint is missing {', '.join(missing)}")
    layers = _layers(ckpt["layers"], origin)
    mats, vecs = _linear_layers(ckpt["state_dict"], origin)
    got = [int(mats[0].shape[1])] + [int(m.shape[0]) for m in mats]
    if got != layers:
        raise ValueError(f"{origin}: state_dict layer sizes {got} != layers {layers}")
    temperature = _positive(ckpt["temperature"], "temperature", origin)
    weights = [np.ascontiguousarray(m.T, dtype=F32) for m in mats]
    biases = [np.asarray(v, dtype=F32) for v in vecs]
    # Fold calibration into the last layer: the one fold (train/checkpoint.py says why float64)
    weights[-1], biases[-1] = fold_temperature(weights[-1], biases[-1], temperature)
    meta = _meta(ckpt, layers, temperature, origin)
    model = ExportModel(weights, biases, meta, origin, checkpoint=ckpt)
    meta["parameters"] = model.parameters
    return model


def from_npz(path: str) -> ExportModel:
    """Read a ``model.npz`` (schema 1) back; its weights are already folded."""
    if not zipfile.is_zipfile(path):
        raise ValueError(f"{path}: not an .npz archive ({_foreign(path) or 'not a zip'})")
    # the runtime's reader: the same size, pickle and damage checks as Classifier.load
    arrays = read_archive(path, MAX_UNCOMPRESSED_BYTES, "a model file")
    meta = read_meta(path, arrays.pop("meta", None), "deeplocnet model.npz")
    if meta.get("schema") != SCHEMA:
        raise ValueError(f"{path}: meta schema == {meta.get('schema')!r}, expected {SCHEMA}")
    if meta.get("kind", "mlp") != "mlp":
        raise ValueError(f"{path}: meta kind == {meta.get('kind')!r}, expected 'mlp' (a LUT?)")
    n = sum(1 for k in arrays if re.fullmatch(r"W\d+", k))
    if n == 0:
        raise ValueError(f"{path}: no weight arrays W0..")
    weights, biases = [], []
    for i in range(n):
        if f"W{i}" not in arrays or f"b{i}" not in arrays:
            raise ValueError(f"{path}: layer {i} is missing W{i} or b{i}")
        for name, ndim in ((f"W{i}", 2), (f"b{i}", 1)):
            a = arrays[name]
            if a.dtype.kind != "f":    # int, bool, complex: the runtime refuses them, so refuse here
                raise ValueError(f"{path}: {name} has dtype {a.dtype}, must be floating point")
            if a.ndim != ndim:
                raise ValueError(f"{path}: {name} has shape {a.shape}, must have {ndim} dimensions")
        weights.append(np.asarray(arrays[f"W{i}"], dtype=F32))
        biases.append(np.asarray(arrays[f"b{i}"], dtype=F32))
    layers = _layers(meta.get("layers", [int(weights[0].shape[0])] + [w.shape[1] for w in weights]), path)
    for i, (w, b) in enumerate(zip(weights, biases, strict=True)):
        if w.shape != (layers[i], layers[i + 1]) or b.shape != (layers[i + 1],):
            raise ValueError(f"{path}: W{i}{w.shape} b{i}{b.shape} do not match layers {layers}")
    _check_input(meta, path)
    _check_nlos_range(meta, path)
    model = ExportModel(weights, biases, meta, path)
    if int(meta.get("parameters", -1)) != model.parameters:
        raise ValueError(
            f"{path}: meta parameters == {meta.get('parameters')!r}, arrays hold {model.parameters}"
        )
    return model


def _layers(value: Any, origin: str) -> list[int]:
    try:
        layers = [int(u) for u in value]
    except (TypeError, ValueError):
        raise ValueError(f"{origin}: layers == {value!r}, must be a list of unit counts") from None
    if len(layers) < 2 or layers[0] != 2 or layers[-1] != 2 or min(layers) < 1:
        raise ValueError(f"{origin}: layers == {layers}, must start with 2 inputs and end with 2")
    return layers


def _linear_layers(state: Any, origin: str) -> tuple[list[NDArray[Any]], list[NDArray[Any]]]:
    """(out, in) weights and biases of the Linear modules, in module order."""
    if not isinstance(state, dict) or not state:
        raise ValueError(f"{origin}: state_dict is not a non-empty dict of tensors")
    groups: dict[str, dict[str, NDArray[Any]]] = {}
    for key, value in state.items():
        prefix, _, leaf = str(key).rpartition(".")
        if leaf not in ("weight", "bias"):
            raise ValueError(f"{origin}: state_dict key {key!r} is not a Linear weight or bias")
        floating = getattr(value, "is_floating_point", None)
        kind = np.asarray(value).dtype.kind if not callable(floating) else ("f" if floating() else "?")
        if kind != "f":    # int or complex weights: refused (the runtime would refuse the file)
            raise ValueError(f"{origin}: state_dict {key!r} has dtype "
                             f"{getattr(value, 'dtype', '?')}, must be floating point")
        groups.setdefault(prefix, {})[leaf] = _numpy(value)

    def order(prefix: str) -> int:
        m = re.search(r"(\d+)$", prefix)
        if m is None:
            raise ValueError(f"{origin}: state_dict key {prefix!r} is not an nn.Sequential index")
        return int(m.group(1))

    mats, vecs = [], []
    for prefix in sorted(groups, key=order):
        g = groups[prefix]
        if set(g) != {"weight", "bias"} or g["weight"].ndim != 2 or g["bias"].ndim != 1:
            raise ValueError(f"{origin}: state_dict module {prefix!r} is not a Linear layer")
        if not (np.all(np.isfinite(g["weight"])) and np.all(np.isfinite(g["bias"]))):
            raise ValueError(f"{origin}: state_dict module {prefix!r} holds non-finite values")
        mats.append(g["weight"])
        vecs.append(g["bias"])
    for i in range(1, len(mats)):
        if mats[i].shape[1] != mats[i - 1].shape[0]:
            raise ValueError(f"{origin}: state_dict layer {i} does not chain from layer {i - 1}")
    return mats, vecs


def _numpy(value: Any) -> NDArray[Any]:
    if hasattr(value, "detach"):
        value = value.detach().cpu().float().numpy()
    return np.asarray(value)


def _positive(value: Any, name: str, origin: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{origin}: {name} == {value!r}, must be a number") from None
    if not (math.isfinite(x) and x > 0):
        raise ValueError(f"{origin}: {name} == {value!r}, must be finite and > 0")
    return x


def _check_input(meta: dict[str, Any], origin: str) -> None:
    if meta.get("input_transform") not in TRANSFORMS:
        raise ValueError(
            f"{origin}: input_transform == {meta.get('input_transform')!r}, must be one of {TRANSFORMS}"
        )
    for name in ("input_offset", "input_scale"):
        try:
            arr = np.asarray(meta.get(name), dtype=np.float64)
        except (TypeError, ValueError):
            arr = np.zeros(0)
        if arr.shape != (2,) or not np.all(np.isfinite(arr)):
            raise ValueError(f"{origin}: {name} == {meta.get(name)!r}, must be two finite numbers")
    if not np.all(np.asarray(meta["input_scale"], dtype=np.float64) > 0):
        raise ValueError(f"{origin}: input_scale == {meta['input_scale']!r}, must be > 0")


def _check_nlos_range(meta: dict[str, Any], origin: str) -> None:
    """An optional ``nlos_range`` must be one the runtime reads (runtime/nlos_range.py)."""
    if meta.get(NLOS_RANGE_KEY) is not None:
        NLOSRange.from_meta(meta[NLOS_RANGE_KEY], f"{origin}: {NLOS_RANGE_KEY}")


def _meta(ckpt: dict[str, Any], layers: list[int], temperature: float, origin: str) -> dict[str, Any]:
    data = ckpt["training_data"]
    if (
        not isinstance(data, dict)
        or not isinstance(data.get("description"), str)
        or not isinstance(data.get("sha256"), str)
    ):
        raise ValueError(f"{origin}: training_data == {data!r}, must hold 'description' and 'sha256' strings")
    if not isinstance(ckpt["metrics"], dict):
        raise ValueError(f"{origin}: metrics == {ckpt['metrics']!r}, must be a dict")
    meta: dict[str, Any] = {
        "schema": SCHEMA,
        "kind": "mlp",
        "arch": str(ckpt["arch"]),
        "layers": layers,
        "parameters": 0,  # set from the arrays by the caller
        "units": str(data.get("units", "m")),  # the authors' CSV trains in their map units
        "input_transform": ckpt["input_transform"],
        "input_offset": jsonable(ckpt["input_offset"]),
        "input_scale": jsonable(ckpt["input_scale"]),
        "temperature": temperature,
        "training_data": jsonable(data),
        "metrics": jsonable(ckpt["metrics"]),
        "version": __version__,
        "trained_with_version": str(ckpt["version"]),
    }
    if ckpt.get("paper_units") is not None:  # Table I's "parameters" (a unit count), for reports
        meta["paper_units"] = int(ckpt["paper_units"])
    if ckpt.get(NLOS_RANGE_KEY) is not None:  # the NLOS range model fitted with it (optional)
        meta[NLOS_RANGE_KEY] = jsonable(ckpt[NLOS_RANGE_KEY])
        _check_nlos_range(meta, origin)
    _check_input(meta, origin)
    meta["input_offset"] = [float(x) for x in meta["input_offset"]]
    meta["input_scale"] = [float(x) for x in meta["input_scale"]]
    return meta
