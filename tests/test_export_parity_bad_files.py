"""Every parity check of ``export-model`` rejects a bad file made for it.

Issue 18: the checks had only ever run on good files, so an ONNX compared with itself,
an ignored error bound, an unchecked opset floor, an ignored runtime reader of
``model.npz`` and an ignored stated LUT error all passed the suite. Each test below
hands one check one file that is wrong in one way (and the good file, which must pass,
so the test cannot pass by rejecting everything).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np
import onnx
import pytest
from numpy.typing import NDArray
from onnx import numpy_helper, version_converter

from deeplocnet.export import parity, write_lut, write_model_npz
from deeplocnet.export.onnx_export import onnx_predict, write_onnx
from deeplocnet.export.source import ExportModel, load_source
from deeplocnet.export.testing import random_checkpoint

LAYERS = [2, 16, 8, 2]
N_X = 20_000           # parity inputs: enough to see a 1e-4 error, fast


def nudged(model: ExportModel, delta: float) -> ExportModel:
    """The same network with the last layer's biases moved by +-delta: p_LOS moves by at most
    delta / 2 (the logit difference moves by 2 delta, and dp/dz <= 1/4)."""
    biases = [b.copy() for b in model.biases]
    biases[-1] = biases[-1] + np.array([delta, -delta], dtype=np.float32)
    return dataclasses.replace(model, biases=biases)


def edited_onnx(src: Path, dst: Path, edit: Any) -> None:
    """Copy an ONNX file with ``edit(name, array) -> array`` applied to each Gemm's initializers
    (no new export through torch: a few ms instead of seconds)."""
    proto = onnx.load(src)
    gemm = {name for n in proto.graph.node if n.op_type == "Gemm" for name in n.input[1:]}
    for init in proto.graph.initializer:
        if init.name in gemm:
            init.CopyFrom(numpy_helper.from_array(edit(init.name, numpy_helper.to_array(init)), init.name))
    onnx.save_model(proto, dst)


def last_bias(proto_path: Path) -> str:
    proto = onnx.load(proto_path)
    return [n for n in proto.graph.node if n.op_type == "Gemm"][-1].input[2]


def rewrite_npz(src: Path, dst: Path, **changes: Any) -> None:
    """Copy an npz, replacing entries (``meta`` given as a dict is merged into the JSON)."""
    with np.load(src, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays["meta"]))
    meta.update(changes.pop("meta", {}))
    arrays["meta"] = np.array(json.dumps(meta))
    arrays.update(changes)
    with open(dst, "wb") as f:
        np.savez_compressed(f, **arrays)


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    out = tmp_path_factory.mktemp("bad")
    model = load_source(random_checkpoint(LAYERS, seed=5, sharpness=2.0, temperature=1.7))
    write_model_npz(model, out / "model.npz")
    write_onnx(model, out / "model.onnx")
    lut_meta = write_lut(model, out / "lut.npz", grid=(129, 257), axis_transform="log1p")
    x = parity.domain_inputs(N_X)
    return {"out": out, "model": model, "x": x, "lut_meta": lut_meta,
            "ref": parity.reference_probs(model, x)}


# -- model.onnx ------------------------------------------------------------------------

def test_good_onnx_passes(files: dict[str, Any]) -> None:
    row = parity.check_onnx(files["out"] / "model.onnx", files["ref"], files["x"])
    assert row.ok and row.max_error is not None and row.max_error <= 1e-5, row


def test_onnx_of_another_network_is_rejected(files: dict[str, Any], tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    edited_onnx(files["out"] / "model.onnx", tmp_path / "model.onnx",
                lambda _, a: (a + rng.normal(0, 1.0, a.shape)).astype(a.dtype))
    row = parity.check_onnx(tmp_path / "model.onnx", files["ref"], files["x"])
    assert not row.ok and row.max_error is not None and row.max_error > 0.05


def test_onnx_wrong_only_away_from_the_first_input_is_rejected(files: dict[str, Any],
                                                              tmp_path: Path) -> None:
    """A hidden unit that is off at the first input but on at others gets a wrong outgoing
    weight: the file is exact at ``x[0]`` (so a check of a batch of one alone passes it) and
    wrong elsewhere, so only a comparison of the whole batch with torch rejects it."""
    model, x = files["model"], files["x"]
    proto = onnx.load(files["out"] / "model.onnx")
    inits = {i.name: numpy_helper.to_array(i) for i in proto.graph.initializer}
    gemms = [n for n in proto.graph.node if n.op_type == "Gemm"]
    np.testing.assert_array_equal(inits[gemms[0].input[1]].T, model.weights[0])  # same unit order
    u = (np.log1p(np.maximum(x.astype(np.float64), 0.0)) - model.input_offset) / model.input_scale
    active = (u @ model.weights[0] + model.biases[0]) > 0
    share = active.mean(axis=0)
    j = int(np.flatnonzero(~active[0] & (share > 0.1))[0])           # off at x[0], on at > 10 %
    second = gemms[1].input[1]

    def edit(name: str, a: NDArray[Any]) -> NDArray[Any]:
        if name != second:
            return a
        b = a.copy()
        b[:, j] += 3.0                                                 # transB: (out, in)
        return b

    edited_onnx(files["out"] / "model.onnx", tmp_path / "model.onnx", edit)
    got = onnx_predict(tmp_path / "model.onnx", x)
    assert np.abs(got[:1] - files["ref"][:1]).max() <= 1e-6 < np.abs(got - files["ref"]).max()
    row = parity.check_onnx(tmp_path / "model.onnx", files["ref"], x)
    assert not row.ok and row.max_error is not None and row.max_error > 1e-3


def test_onnx_just_over_the_bound_is_rejected(files: dict[str, Any], tmp_path: Path) -> None:
    bias = last_bias(files["out"] / "model.onnx")   # the temperature is folded in: as nudged()
    edited_onnx(files["out"] / "model.onnx", tmp_path / "model.onnx",
                lambda k, a: a + np.array([4e-4, -4e-4], a.dtype) if k == bias else a)
    row = parity.check_onnx(tmp_path / "model.onnx", files["ref"], files["x"])
    assert row.max_error is not None and 2e-5 < row.max_error < 3e-4   # close, but not 1e-5
    assert not row.ok
    assert parity.check_onnx(tmp_path / "model.onnx", files["ref"], files["x"], bound=1e-3).ok


def test_onnx_below_the_opset_floor_is_rejected(files: dict[str, Any], tmp_path: Path) -> None:
    proto = version_converter.convert_version(onnx.load(files["out"] / "model.onnx"), 16)
    onnx.checker.check_model(proto, full_check=True)      # a valid file, computing the right thing
    onnx.save_model(proto, tmp_path / "model.onnx")
    row = parity.check_onnx(tmp_path / "model.onnx", files["ref"], files["x"])
    assert row.max_error is not None and row.max_error <= 1e-5
    assert not row.ok and "opset 16 < 17" in row.note


def test_onnx_without_metadata_is_rejected(files: dict[str, Any], tmp_path: Path) -> None:
    proto = onnx.load(files["out"] / "model.onnx")
    del proto.metadata_props[:]
    onnx.save_model(proto, tmp_path / "model.onnx")
    row = parity.check_onnx(tmp_path / "model.onnx", files["ref"], files["x"])
    assert not row.ok and "metadata" in row.note


def test_onnx_with_a_fixed_batch_is_rejected(files: dict[str, Any], tmp_path: Path) -> None:
    proto = onnx.load(files["out"] / "model.onnx")
    for v in list(proto.graph.input) + list(proto.graph.output):
        v.type.tensor_type.shape.dim[0].dim_value = N_X
    onnx.save_model(proto, tmp_path / "model.onnx")
    x, ref = files["x"], files["ref"]
    row = parity.check_onnx(tmp_path / "model.onnx", ref, x)
    assert not row.ok and "[batch, 2]" in row.note
    # without the signature check (as for .ort files) the batch of one still finds it
    row = parity.check_onnx(tmp_path / "model.onnx", ref, x, full=False)
    assert not row.ok and "batch of 1" in row.note


# -- model.npz -------------------------------------------------------------------------

def test_good_npz_passes(files: dict[str, Any]) -> None:
    assert parity.check_npz(files["out"] / "model.npz", files["ref"], files["x"]).ok
    assert parity.check_parameters(files["out"] / "model.npz").ok


def test_npz_just_over_the_bound_is_rejected(files: dict[str, Any], tmp_path: Path) -> None:
    write_model_npz(nudged(files["model"], 4e-4), tmp_path / "model.npz")
    row = parity.check_npz(tmp_path / "model.npz", files["ref"], files["x"])
    assert row.max_error is not None and 2e-5 < row.max_error < 3e-4
    assert not row.ok


def test_npz_the_runtime_reader_refuses_is_rejected(files: dict[str, Any], tmp_path: Path) -> None:
    """``parameters: 202.0``: the export's reader (int()) and check_parameters accept it, the
    runtime's reader does not (it wants an int); the row must fail and say why, not raise."""
    bad = tmp_path / "model.npz"
    rewrite_npz(files["out"] / "model.npz", bad, meta={"parameters": 202.0})
    row = parity.check_npz(bad, files["ref"], files["x"])
    assert not row.ok and "runtime" in row.note and "parameters" in row.note


def test_npz_with_a_false_parameter_count_is_rejected(files: dict[str, Any], tmp_path: Path) -> None:
    bad = tmp_path / "model.npz"
    rewrite_npz(files["out"] / "model.npz", bad, meta={"parameters": 203})
    assert not parity.check_parameters(bad).ok


# -- lut.npz ---------------------------------------------------------------------------

def test_good_lut_passes(files: dict[str, Any]) -> None:
    row = parity.check_lut(files["out"] / "lut.npz", files["model"], n_random=20_000)
    assert row.ok, row
    assert row.max_error == pytest.approx(files["lut_meta"]["max_error"], rel=0.1)


def test_lut_whose_stated_error_is_false_is_rejected(files: dict[str, Any], tmp_path: Path) -> None:
    true_error = files["lut_meta"]["max_error"]
    assert true_error > 5e-4                       # so a claim of 1e-5 is a lie by far
    bad = tmp_path / "lut.npz"
    rewrite_npz(files["out"] / "lut.npz", bad, meta={"max_error": 1e-5})
    row = parity.check_lut(bad, files["model"], n_random=20_000)
    assert not row.ok and "stated" in row.note


def test_lut_just_over_its_tolerance_with_an_honest_claim_is_rejected(files: dict[str, Any],
                                                                      tmp_path: Path) -> None:
    """Stated error and tolerance both under the bound, the stated error within the slack of
    what is measured: only the measured error itself shows the file is over its bound."""
    err = files["lut_meta"]["max_error"]
    bad = tmp_path / "lut.npz"
    rewrite_npz(files["out"] / "lut.npz", bad, meta={"tolerance": 0.95 * err, "max_error": 0.9 * err})
    row = parity.check_lut(bad, files["model"], n_random=20_000)
    assert row.max_error is not None and row.max_error > row.bound
    assert "false" not in row.note and not row.ok


def test_lut_over_its_tolerance_is_rejected(files: dict[str, Any], tmp_path: Path) -> None:
    meta = write_lut(files["model"], tmp_path / "lut.npz", grid=17, strict=False)
    assert meta["max_error"] > meta["tolerance"]   # stated honestly, but over the bound
    assert not parity.check_lut(tmp_path / "lut.npz", files["model"], n_random=20_000).ok


def test_lut_that_states_a_loose_tolerance_is_held_to_the_callers(files: dict[str, Any],
                                                                  tmp_path: Path) -> None:
    """A coarse table claiming ``tolerance: 0.1`` passes against its own claim, not against
    the bound the caller asks for (export-model's --lut-tol)."""
    write_lut(files["model"], tmp_path / "lut.npz", grid=17, strict=False, tolerance=0.1)
    assert parity.check_lut(tmp_path / "lut.npz", files["model"], n_random=20_000).ok
    row = parity.check_lut(tmp_path / "lut.npz", files["model"], n_random=20_000, tolerance=2e-3)
    assert not row.ok and row.bound == 2e-3


def test_lut_with_a_damaged_table_is_rejected(files: dict[str, Any], tmp_path: Path) -> None:
    with np.load(files["out"] / "lut.npz", allow_pickle=False) as z:
        table = z["p_los"].copy()
    table[40, 100] = table[40, 100] // 2 + 10_000         # one node off by some 0.1 or more
    bad = tmp_path / "lut.npz"
    rewrite_npz(files["out"] / "lut.npz", bad, p_los=table)
    assert not parity.check_lut(bad, files["model"], n_random=20_000).ok


def test_lut_the_runtime_reader_refuses_is_rejected(files: dict[str, Any], tmp_path: Path) -> None:
    bad = tmp_path / "lut.npz"
    rewrite_npz(files["out"] / "lut.npz", bad, meta={"schema": 2})
    row = parity.check_lut(bad, files["model"], n_random=20_000)
    assert not row.ok and "runtime" in row.note and "schema" in row.note
