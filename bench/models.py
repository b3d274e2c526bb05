"""Classifier files for benchmarking: the shipped default, or a network-D stand-in.

    src = classifier_files(tmpdir)       # ClassifierFiles(model=..., lut=..., origin=...)
    mlp = Classifier.load(src.model); lut = Classifier.load(src.lut)
    sess = ort_session(src.arrays, threads=1)       # onnxruntime, spinning off
    mod = torch_module(src.arrays)                  # torch, inference only

The cost of network D does not depend on its weights, so unless the trained
default (``runtime/models/default_model.npz``) is network D the benchmark
builds network D (layers 2-10-20-50-100-200-1000-200-100-50-20-10-2) with
seeded random weights and writes it as ``model.npz`` (docs/FORMATS.md,
schema 1). The LUT is the shipped ``default_lut.npz`` when it loads, else a
256 x 256 table uniform in log1p tabulated from the network.
The numpy rows run the runtime's ``Classifier`` (the one numpy forward pass);
torch is the exporter's own module (``export.torch_model.folded_module``).
ONNX is written with ``onnx.helper`` straight from the arrays, the same graph
the exporter's (transform, normalisation, MatMul/Add/Relu, Softmax): the
exporter's ``torch.onnx.export`` takes about 9 s for network D, too slow for a
benchmark's set-up, and ``tests/test_bench_models.py`` checks both against the
runtime. torch, onnx and onnxruntime are imported only inside the functions
that need them.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from deeplocnet.runtime.classifier import SCHEMA  # the file schema, defined once

NETWORK_D = [2, 10, 20, 50, 100, 200, 1000, 200, 100, 50, 20, 10, 2]
LUT_NODES = 256
LUT_MAX_M = 200.0       # ranges beyond this clamp to the last node (RSSI ~ -86 dBm at 2.4 GHz)
INPUT_OFFSET = [2.0, 2.0]   # log1p metres: the stand-in's normalisation, roughly centred
INPUT_SCALE = [1.0, 1.0]


@dataclass(frozen=True)
class ClassifierFiles:
    model: Path                       # model.npz (MLP)
    lut: Path                         # lut.npz
    origin: str                       # where the network and the LUT came from
    arrays: dict[str, Any]            # W*, b* float32 arrays and meta (a dict), for ONNX / torch


def n_parameters(layers: list[int]) -> int:
    """True weight + bias count of a dense network (NOTES erratum 1: D has 454,202)."""
    return sum(a * b + b for a, b in zip(layers[:-1], layers[1:], strict=True))


def random_network(layers: list[int] = NETWORK_D, seed: int = 0) -> dict[str, Any]:
    """He-initialised float32 weights ``W{i}`` ``(in, out)``, ``b{i}``, and a ``meta`` dict."""
    rng = np.random.default_rng(seed)
    arrays: dict[str, Any] = {}
    for i, (a, b) in enumerate(zip(layers[:-1], layers[1:], strict=True)):
        arrays[f"W{i}"] = (rng.standard_normal((a, b)) * np.sqrt(2.0 / a)).astype(np.float32)
        arrays[f"b{i}"] = (0.01 * rng.standard_normal(b)).astype(np.float32)
    arrays["meta"] = {
        "schema": SCHEMA, "kind": "mlp", "arch": "D", "layers": list(layers),
        "parameters": n_parameters(layers), "units": "m", "input_transform": "log1p",
        "input_offset": INPUT_OFFSET, "input_scale": INPUT_SCALE, "temperature": 1.0,
        "training_data": {"description": "none: random weights for benchmarking", "sha256": ""},
        "metrics": {}, "version": "bench",
    }
    _spread_output(arrays, len(layers) - 2, rng)
    return arrays


def _spread_output(arrays: dict[str, Any], last: int, rng: np.random.Generator) -> None:
    """Rescale the last layer so p_LOS spans (0, 1) on typical inputs, centred at 0.5.

    Random weights alone put p_LOS in a narrow band (hc would then drop every
    pair, sc weigh every pair alike); the cost is the same either way, but the
    filters' behaviour (how many pairs hc keeps, how often they resample)
    should look like a trained model's. A linear change of the logit
    difference: z1 <- z0 + a (z1 - z0 - m).
    """
    from deeplocnet.runtime.classifier import MLPClassifier

    # the runtime's forward pass (the one numpy forward) on raw (de, dr) in [0, 40) m
    h = MLPClassifier({k: v for k, v in arrays.items() if k != "meta"}, arrays["meta"], "<bench>").logits(
        (rng.random((2000, 2)) * 40.0).astype(np.float32))
    d = h[:, 1] - h[:, 0]
    m, a = float(np.median(d)), 2.0 / max(float(np.std(d)), 1e-6)
    w, b = arrays[f"W{last}"], arrays[f"b{last}"]
    w[:, 1] = w[:, 0] + a * (w[:, 1] - w[:, 0])
    b[1] = b[0] + a * (b[1] - b[0]) - a * m


def write_model(arrays: dict[str, Any], path: Path) -> Path:
    """Write ``model.npz`` (schema 1); ``meta`` becomes a 0-d unicode array."""
    out = {k: v for k, v in arrays.items() if k != "meta"}
    np.savez(path, meta=np.array(json.dumps(arrays["meta"])), **out)
    return path


def write_lut(model_path: Path, path: Path, nodes: int = LUT_NODES, d_max: float = LUT_MAX_M) -> Path:
    """Tabulate p_LOS of ``model_path`` on ``nodes x nodes`` nodes uniform in log1p."""
    from deeplocnet.runtime import Classifier

    clf = Classifier.load(model_path)
    axis = np.expm1(np.linspace(0.0, np.log1p(d_max), nodes))
    axis[0] = 0.0
    de, dr = np.meshgrid(axis, axis, indexing="ij")
    p = clf.p_los(de.astype(np.float32), dr.astype(np.float32))
    meta = {"schema": SCHEMA, "kind": "lut", "axis_transform": "log1p", "max_error": None,
            "source": clf.meta}
    np.savez(path, de_axis=axis, dr_axis=axis.copy(), p_los=p.astype(np.float32),
             meta=np.array(json.dumps(meta)))
    return path


def _shipped() -> tuple[Path, Path] | None:
    try:
        root = resources.files("deeplocnet.runtime").joinpath("models")
        model = Path(str(root.joinpath("default_model.npz")))
        lut = Path(str(root.joinpath("default_lut.npz")))
    except (ModuleNotFoundError, TypeError):
        return None
    return (model, lut) if model.is_file() and lut.is_file() else None


def _loads(path: Path) -> Any:
    from deeplocnet.runtime import Classifier

    try:
        return Classifier.load(path)
    except ValueError:
        return None


def classifier_files(workdir: str | os.PathLike[str], prefer_shipped: bool = True) -> ClassifierFiles:
    """Network D (the shipped default if it is D, else random weights) and a LUT (shipped, else tabulated).

    The network rows (numpy MLP, onnxruntime, torch, the paper's design) must
    be network D whatever ships; the LUT rows and the filters use the shipped
    table when there is one, as a phone would.
    """
    from deeplocnet.runtime.classifier import MLPClassifier

    work = Path(workdir)
    shipped = _shipped() if prefer_shipped else None
    mlp = _loads(shipped[0]) if shipped else None
    lut_ok = shipped is not None and _loads(shipped[1]) is not None
    if isinstance(mlp, MLPClassifier) and list(mlp.meta.get("layers", [])) == NETWORK_D and shipped:
        arrays: dict[str, Any] = {f"W{i}": w for i, w in enumerate(mlp.weights)}
        arrays.update({f"b{i}": b for i, b in enumerate(mlp.biases)})
        arrays["meta"] = mlp.meta
        model, origin = shipped[0], "shipped default network D"
    else:
        arrays = random_network()
        model = write_model(arrays, work / "model.npz")
        origin = "network D with random weights (weights do not change the cost)"
    if lut_ok and shipped:
        return ClassifierFiles(model, shipped[1], f"{origin}; LUT: shipped default_lut.npz", arrays)
    lut = write_lut(model, work / "lut.npz")
    return ClassifierFiles(model, lut, f"{origin}; LUT: {LUT_NODES} x {LUT_NODES} tabulated from it", arrays)


def _layers_of(arrays: dict[str, Any]) -> list[tuple[NDArray[Any], NDArray[Any]]]:
    n = sum(1 for k in arrays if k.startswith("W"))
    return [(np.asarray(arrays[f"W{i}"], np.float32), np.asarray(arrays[f"b{i}"], np.float32))
            for i in range(n)]


def onnx_bytes(arrays: dict[str, Any], opset: int = 17) -> bytes:
    """The network as ONNX: ``input`` float32 [batch, 2] -> ``probs`` [batch, 2]."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    meta = arrays["meta"]
    inits = [
        numpy_helper.from_array(np.zeros(1, np.float32), "zero"),
        numpy_helper.from_array(np.ones(1, np.float32), "one"),
        numpy_helper.from_array(np.asarray(meta.get("input_offset", [0, 0]), np.float32), "offset"),
        numpy_helper.from_array(np.asarray(meta.get("input_scale", [1, 1]), np.float32), "scale"),
    ]
    nodes = []
    h = "input"
    if meta.get("input_transform", "none") == "log1p":
        nodes += [helper.make_node("Max", [h, "zero"], ["t0"]),
                  helper.make_node("Add", ["t0", "one"], ["t1"]),
                  helper.make_node("Log", ["t1"], ["t2"])]
        h = "t2"
    nodes += [helper.make_node("Sub", [h, "offset"], ["t3"]),
              helper.make_node("Div", ["t3", "scale"], ["x0"])]
    h = "x0"
    layers = _layers_of(arrays)
    for i, (w, b) in enumerate(layers):
        inits += [numpy_helper.from_array(w, f"W{i}"), numpy_helper.from_array(b, f"b{i}")]
        nodes += [helper.make_node("MatMul", [h, f"W{i}"], [f"m{i}"]),
                  helper.make_node("Add", [f"m{i}", f"b{i}"], [f"a{i}"])]
        h = f"a{i}"
        if i < len(layers) - 1:
            nodes.append(helper.make_node("Relu", [h], [f"r{i}"]))
            h = f"r{i}"
    nodes.append(helper.make_node("Softmax", [h], ["probs"], axis=1))
    graph = helper.make_graph(
        nodes, "deeplocnet_bench", [helper.make_tensor_value_info("input", TensorProto.FLOAT, ["batch", 2])],
        [helper.make_tensor_value_info("probs", TensorProto.FLOAT, ["batch", 2])], inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", opset)])
    model.ir_version = 8
    onnx.checker.check_model(model)
    return bytes(model.SerializeToString())


def ort_session(arrays: dict[str, Any], threads: int) -> Any:
    """An onnxruntime CPU session with ``threads`` intra-op threads and spinning off."""
    import onnxruntime as ort

    so = ort.SessionOptions()
    so.intra_op_num_threads = threads
    so.inter_op_num_threads = 1
    so.add_session_config_entry("session.intra_op.allow_spinning", "0")
    so.add_session_config_entry("session.inter_op.allow_spinning", "0")
    return ort.InferenceSession(onnx_bytes(arrays), so, providers=["CPUExecutionProvider"])


def torch_module(arrays: dict[str, Any]) -> Any:
    """A torch module computing ``probs`` from raw ``(batch, 2)`` float32 input.

    The exporter's module (``export.torch_model.folded_module``, the one that
    becomes model.onnx) on these arrays: the torch row times what ships.
    """
    from deeplocnet.export.source import ExportModel
    from deeplocnet.export.torch_model import folded_module

    meta = dict(arrays["meta"])
    for key, default in (("input_transform", "none"), ("input_offset", [0.0, 0.0]),
                         ("input_scale", [1.0, 1.0])):
        meta.setdefault(key, default)
    layers = _layers_of(arrays)
    return folded_module(ExportModel([w for w, _ in layers], [b for _, b in layers], meta, "<bench>"))
