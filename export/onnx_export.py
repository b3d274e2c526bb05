"""``model.onnx``: the folded network with its input transform, for ONNX Runtime.

    meta = write_onnx(model, "model.onnx", opset=18)
    probs = onnx_predict("model.onnx", x)      # x: (n, 2) float32 raw (de, dr)

Graph: input ``input`` float32 ``[batch, 2]``, output ``probs`` float32
``[batch, 2]`` (= ``[p_LOS, p_NLOS]``), ``batch`` dynamic, an explicit opset
(>= 17). Exported with torch's ``torch.export``-based exporter
(``dynamo=True``, needs ``onnxscript``), which works offline; the legacy
TorchScript exporter is deprecated in torch 2.13. Each ``meta`` key is
mirrored in ``metadata_props`` (strings as they are, the rest as JSON) and
the whole object is under ``deeplocnet_meta``. The file must pass
``onnx.checker.check_model(..., full_check=True)``.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import warnings
from collections.abc import Iterator
from typing import Any

import numpy as np
import onnx
from numpy.typing import NDArray

from deeplocnet.export._io import atomic_path, jsonable
from deeplocnet.export.source import ExportModel, load_source
from deeplocnet.export.torch_model import folded_module

DEFAULT_OPSET = 18
MIN_OPSET = 17
INPUT_NAME = "input"
OUTPUT_NAME = "probs"


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """Silence the exporter's chatter (torchvision notices, deprecations of internals)."""
    logger = logging.getLogger("torch.onnx")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield
    finally:
        logger.setLevel(level)


def to_onnx_proto(model: ExportModel, *, opset: int = DEFAULT_OPSET) -> onnx.ModelProto:
    """Export :func:`folded_module` to an in-memory ``ModelProto`` with metadata."""
    import torch

    if opset < MIN_OPSET:
        raise ValueError(f"opset == {opset}, must be >= {MIN_OPSET}")
    module = folded_module(model)
    batch = torch.export.Dim("batch", min=1)
    with _quiet():
        program = torch.onnx.export(
            module,
            (torch.zeros(3, 2),),
            dynamo=True,
            opset_version=opset,
            input_names=[INPUT_NAME],
            output_names=[OUTPUT_NAME],
            dynamic_shapes=({0: batch},),
            optimize=True,
            verbose=False,
            report=False,
        )
    if program is None:  # pragma: no cover - dynamo=True always returns a program
        raise RuntimeError("torch.onnx.export returned no program")
    proto = program.model_proto
    _rename_batch(proto)
    meta = jsonable(dict(model.meta, parameters=model.parameters))
    del proto.metadata_props[:]
    for key, value in sorted(meta.items()):
        entry = proto.metadata_props.add()
        entry.key, entry.value = key, value if isinstance(value, str) else json.dumps(value)
    entry = proto.metadata_props.add()
    entry.key, entry.value = "deeplocnet_meta", json.dumps(meta, sort_keys=True)
    proto.producer_name = "deeplocnet-export"
    proto.doc_string = (
        "DeepLocNet LOS/NLOS classifier: input (de, dr) metres raw, output probs [p_LOS, p_NLOS]"
    )
    return proto


def _rename_batch(proto: onnx.ModelProto) -> None:
    """Name the dynamic dimension ``batch`` on input and output (whatever torch called it)."""
    for value in list(proto.graph.input) + list(proto.graph.output):
        dim = value.type.tensor_type.shape.dim[0]
        if not dim.HasField("dim_value"):
            dim.dim_param = "batch"


def write_onnx(
    source: ExportModel | dict[str, Any] | str | os.PathLike[str],
    path: str | os.PathLike[str],
    *,
    opset: int = DEFAULT_OPSET,
) -> dict[str, Any]:
    """Export, check (full), and write ``model.onnx`` atomically; return the meta mirrored."""
    model = load_source(source)
    proto = to_onnx_proto(model, opset=opset)
    onnx.checker.check_model(proto, full_check=True)
    with atomic_path(path) as tmp:
        onnx.save_model(proto, tmp)
    return {p.key: p.value for p in proto.metadata_props}


def check_onnx_file(path: str | os.PathLike[str]) -> onnx.ModelProto:
    """Load ``path`` and run the full checker; return the model."""
    proto = onnx.load(os.fspath(path))
    onnx.checker.check_model(proto, full_check=True)
    return proto


def session(path: str | os.PathLike[str], *, ort_format: bool = False) -> Any:
    """An onnxruntime CPU session on ``path`` (``ort_format``: an ``.ort`` flatbuffer)."""
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.log_severity_level = 3
    if ort_format:  # otherwise ORT picks the format from the file's extension
        opts.add_session_config_entry("session.load_model_format", "ORT")
    return ort.InferenceSession(os.fspath(path), opts, providers=["CPUExecutionProvider"])


def onnx_predict(
    path_or_session: Any,
    x: NDArray[np.floating[Any]],
    batch: int = 65_536,
    ort_format: bool = False,
) -> NDArray[np.float32]:
    """``(n, 2)`` probabilities from onnxruntime for ``(n, 2)`` raw inputs."""
    if hasattr(path_or_session, "run"):
        sess = path_or_session
    else:
        sess = session(path_or_session, ort_format=ort_format)
    x32 = np.ascontiguousarray(x, dtype=np.float32)
    out = np.empty((x32.shape[0], 2), dtype=np.float32)
    for s in range(0, x32.shape[0], batch):
        out[s : s + batch] = sess.run([OUTPUT_NAME], {INPUT_NAME: x32[s : s + batch]})[0]
    return out
