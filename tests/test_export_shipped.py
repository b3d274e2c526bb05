"""Parity on the shipped default model (runtime/models/default_model.npz and its LUT).

Skipped until the training side ships them. The network is rebuilt in torch
from the .npz (only the npz is shipped) and compared with onnxruntime, the
numpy forward, the runtime reader, and the shipped LUT against its bound.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from deeplocnet.export import parity
from deeplocnet.export.onnx_export import write_onnx
from deeplocnet.export.source import default_model_path, load_source

pytestmark = pytest.mark.slow  # network D: about half a minute on two cores

MODEL = default_model_path()
LUT = MODEL.with_name("default_lut.npz")


@pytest.fixture(scope="module")
def shipped():
    if not MODEL.is_file():
        pytest.skip(f"no default model shipped yet ({MODEL})")
    model = load_source(MODEL)
    x = parity.domain_inputs()
    return model, x, parity.reference_probs(model, x)


def test_shipped_npz_parameters_and_numpy_parity(shipped) -> None:
    model, x, ref = shipped
    assert parity.check_parameters(MODEL).ok
    row = parity.check_npz(MODEL, ref, x)
    assert row.ok, row.as_dict()
    meta = model.meta
    assert meta["schema"] == 1 and meta["parameters"] == model.parameters
    assert meta["input_transform"] in ("none", "log1p") and meta["training_data"]["sha256"]


def test_shipped_onnx_parity(shipped, tmp_path) -> None:
    model, x, ref = shipped
    write_onnx(model, tmp_path / "model.onnx")
    row = parity.check_onnx(tmp_path / "model.onnx", ref, x)
    assert row.ok, row.as_dict()


def test_shipped_lut_within_its_bound(shipped) -> None:
    if not LUT.is_file():
        pytest.skip(f"no default LUT shipped yet ({LUT})")
    model, _, _ = shipped
    with np.load(LUT, allow_pickle=False) as z:
        meta = json.loads(str(z["meta"]))
    assert meta["max_error"] <= 2e-3
    assert meta["source"]["parameters"] == model.parameters  # made from this model
    row = parity.check_lut(LUT, model, max_centres=100_000)
    assert row.ok, row.as_dict()
