"""Mobile extras: int8 weights (dynamic quantisation) and the ORT flatbuffer format.

    quantize_int8("model.onnx", "model_int8.onnx")       # MatMulInteger, 8-bit weights
    to_ort("model.onnx", "model.ort")                     # for onnxruntime-mobile
    compare(fp32_probs, int8_probs)                       # max |dp|, decisions flipped

Chaquopy (Python on Android) has no onnxruntime package, so the
Python-on-Android path uses ``model.npz`` / ``lut.npz`` with numpy; these
files are for apps that link ONNX Runtime (Java/Kotlin/C++) themselves.
"""

from __future__ import annotations

import logging
import os
import shutil
import subprocess
import sys
import tempfile
from typing import Any

import numpy as np
from numpy.typing import NDArray


def quantize_int8(onnx_path: str | os.PathLike[str], out_path: str | os.PathLike[str]) -> None:
    """``onnxruntime.quantization.quantize_dynamic``, 8-bit (uint8) per-channel weights; keeps metadata."""
    import onnx
    from onnxruntime.quantization import QuantType, quantize_dynamic

    root = logging.getLogger()
    level = root.level
    root.setLevel(logging.ERROR)  # it logs a pre-processing hint on the root logger
    try:
        # uint8 weights (U8U8), per-channel scales. Not QInt8: onnxruntime's U8S8
        # MatMulInteger kernel on x86-64 with AVX2 but no VNNI (VPMADDUBSW) adds pairs of
        # u8*s8 products into int16 with saturation, and per-channel scales push weights to
        # +-127, so the same file flipped 3.5 % of network D's decisions there (max |dp|
        # 0.98) against 0.14 % in exact integer arithmetic (VNNI, ARM). U8U8 has no such
        # path: 0.15 % flipped, max |dp| 0.094 on D on both kinds of CPU, same size.
        # reduce_range (7-bit weights), onnxruntime's other remedy, costs accuracy everywhere.
        quantize_dynamic(
            os.fspath(onnx_path), os.fspath(out_path), weight_type=QuantType.QUInt8, per_channel=True
        )
    finally:
        root.setLevel(level)
    src, dst = onnx.load(os.fspath(onnx_path)), onnx.load(os.fspath(out_path))
    have = {p.key for p in dst.metadata_props}
    for p in src.metadata_props:
        if p.key not in have:
            dst.metadata_props.add(key=p.key, value=p.value)
    dst.metadata_props.add(key="quantization", value="dynamic 8-bit weights (QUInt8, per channel)")
    onnx.save_model(dst, os.fspath(out_path))


def to_ort(onnx_path: str | os.PathLike[str], out_path: str | os.PathLike[str]) -> str:
    """Convert with ``python -m onnxruntime.tools.convert_onnx_models_to_ort``; return its log tail.

    The converter names its output after the input; it runs in a temp folder
    and only the ``.ort`` file is moved to ``out_path``.
    """
    with tempfile.TemporaryDirectory() as work:
        src = os.path.join(work, "model.onnx")
        shutil.copyfile(onnx_path, src)
        cmd = [
            sys.executable,
            "-m",
            "onnxruntime.tools.convert_onnx_models_to_ort",
            src,
            "--output_dir",
            work,
            "--optimization_style",
            "Fixed",
        ]
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        produced = os.path.join(work, "model.ort")
        if proc.returncode != 0 or not os.path.isfile(produced):
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["no output"]
            raise ValueError(f"ORT conversion of {onnx_path} failed: {tail[0][:200]}")
        shutil.move(produced, os.fspath(out_path))
        return proc.stdout.strip().splitlines()[-1] if proc.stdout.strip() else ""


def compare(ref: NDArray[np.float32], got: NDArray[np.float32]) -> dict[str, Any]:
    """Accuracy change of a compressed model: max |dp_LOS| and the share of flipped decisions."""
    dp = np.abs(got[:, 0].astype(np.float64) - ref[:, 0])
    flipped = np.mean((got[:, 0] >= 0.5) != (ref[:, 0] >= 0.5))
    return {"max_abs_dp": float(dp.max()), "mean_abs_dp": float(dp.mean()), "flipped": float(flipped)}
