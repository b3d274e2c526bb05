"""Parity of the exported files on a small random network: torch vs onnxruntime vs
numpy on 100,000 inputs, the LUT against its bound, and the runtime round trip."""

from __future__ import annotations

import json
import zipfile

import numpy as np
import onnx
import pytest

from deeplocnet.export import lut, parity, write_lut, write_model_npz
from deeplocnet.export.onnx_export import onnx_predict, write_onnx
from deeplocnet.export.source import load_source
from deeplocnet.export.testing import random_checkpoint
from deeplocnet.runtime.classifier import Classifier

LAYERS = [2, 16, 8, 2]


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    out = tmp_path_factory.mktemp("export")
    model = load_source(random_checkpoint(LAYERS, seed=5, sharpness=2.0, temperature=1.7))
    write_model_npz(model, out / "model.npz")
    write_onnx(model, out / "model.onnx")
    lut_meta = write_lut(model, out / "lut.npz")
    x = parity.domain_inputs()
    return {"out": out, "model": model, "x": x, "ref": parity.reference_probs(model, x),
            "lut_meta": lut_meta}


def test_three_implementations_agree_on_100k_inputs(exported) -> None:
    x, ref = exported["x"], exported["ref"]
    assert x.shape == (100_000, 2) and x[:, 0].max() <= 60 and x[:, 1].max() <= 1000
    ort = onnx_predict(exported["out"] / "model.onnx", x)
    npy = Classifier.load(exported["out"] / "model.npz").predict_proba(x[:, 0], x[:, 1])
    assert np.abs(ort - ref).max() <= 1e-5
    assert np.abs(npy - ref).max() <= 1e-5
    assert np.abs(ort - npy).max() <= 1e-5
    assert ref.min() < 0.05 and ref.max() > 0.95  # the net is not constant: the test bites


def test_parity_rows_pass(exported) -> None:
    out, x, ref = exported["out"], exported["x"], exported["ref"]
    rows = [
        parity.check_parameters(out / "model.npz"),
        parity.check_npz(out / "model.npz", ref, x),
        parity.check_onnx(out / "model.onnx", ref, x),
        parity.check_lut(out / "lut.npz", exported["model"]),
    ]
    assert all(r.ok for r in rows), [r.as_dict() for r in rows]
    assert rows[0].note == "meta 202 arrays 202 layers 202"


def test_parity_detects_a_wrong_file(exported, tmp_path) -> None:
    other = load_source(random_checkpoint(LAYERS, seed=6, sharpness=4.0))
    write_model_npz(other, tmp_path / "other.npz")
    row = parity.check_npz(tmp_path / "other.npz", exported["ref"], exported["x"])
    assert not row.ok and row.max_error > 1e-3


def test_onnx_signature_opset_and_metadata(exported) -> None:
    proto = onnx.load(exported["out"] / "model.onnx")
    onnx.checker.check_model(proto, full_check=True)
    assert max(o.version for o in proto.opset_import if o.domain in ("", "ai.onnx")) >= 17
    (inp,), (outp,) = proto.graph.input, proto.graph.output
    assert (inp.name, outp.name) == ("input", "probs")
    for v in (inp, outp):
        t = v.type.tensor_type
        assert t.elem_type == onnx.TensorProto.FLOAT
        assert t.shape.dim[0].dim_param == "batch" and t.shape.dim[1].dim_value == 2
    props = {p.key: p.value for p in proto.metadata_props}
    meta = exported["model"].meta
    assert json.loads(props["deeplocnet_meta"]) == meta
    assert int(props["parameters"]) == 202 and props["input_transform"] == "log1p"
    assert json.loads(props["input_offset"]) == meta["input_offset"]
    ops = {n.op_type for n in proto.graph.node}
    assert "Log" in ops and "Softmax" in ops  # transform and softmax inside the graph


@pytest.mark.parametrize("batch", [1, 7, 1000])
def test_onnx_batch_is_dynamic(exported, batch: int) -> None:
    x, ref = exported["x"][:batch], exported["ref"][:batch]
    got = onnx_predict(exported["out"] / "model.onnx", x)
    assert got.shape == (batch, 2) and np.abs(got - ref).max() <= 1e-5


def test_lut_file_layout_and_bound(exported) -> None:
    with np.load(exported["out"] / "lut.npz", allow_pickle=False) as z:
        de_a, dr_a, table = z["de_axis"], z["dr_axis"], z["p_los"]
        meta = json.loads(str(z["meta"]))
    assert de_a.dtype == dr_a.dtype == np.float64 and table.dtype == np.uint16
    with zipfile.ZipFile(exported["out"] / "lut.npz") as zf:  # np.savez_compressed
        assert {i.compress_type for i in zf.infolist()} == {zipfile.ZIP_DEFLATED}
    assert table.shape == (de_a.size, dr_a.size) and de_a[0] == dr_a[0] == 0.0
    assert de_a[-1] == 60.0 and dr_a[-1] == 1000.0
    t = lut.forward(meta["axis_transform"], dr_a)
    assert np.ptp(np.diff(t)) < 1e-9  # uniform in the transformed coordinate
    assert meta["schema"] == 1 and meta["kind"] == "lut"
    assert meta["max_error"] <= 2e-3 and meta["tolerance"] == 2e-3
    assert meta["source"]["parameters"] == 202
    assert table.size < 513 * 513  # the chooser did not just take the biggest grid


def test_lut_vs_network_at_fresh_points_and_cell_centres(exported) -> None:
    model = exported["model"]
    clf = Classifier.load(exported["out"] / "lut.npz")
    with np.load(exported["out"] / "lut.npz", allow_pickle=False) as z:
        de_a, dr_a, transform = z["de_axis"], z["dr_axis"], json.loads(str(z["meta"]))["axis_transform"]
    u, v = lut.forward(transform, de_a), lut.forward(transform, dr_a)
    cde = lut.inverse(transform, (u[1:] + u[:-1]) / 2)
    cdr = lut.inverse(transform, (v[1:] + v[:-1]) / 2)
    mde, mdr = np.meshgrid(cde, cdr, indexing="ij")
    de_r, dr_r = lut.random_points(60.0, 1000.0, 100_000, seed=99)
    de, dr = np.concatenate([mde.ravel(), de_r]), np.concatenate([mdr.ravel(), dr_r])
    truth = parity.reference_probs(model, np.stack([de, dr], 1).astype(np.float32))[:, 0]
    assert np.abs(clf.predict_proba(de, dr)[:, 0] - truth).max() <= 2e-3


def test_reference_bilinear_is_exact_on_bilinear_functions(rng: np.random.Generator) -> None:
    for transform in ("log1p", "none"):
        de_a, dr_a = lut.make_axis(60.0, 9, transform), lut.make_axis(1000.0, 5, transform)
        u, v = np.meshgrid(lut.forward(transform, de_a), lut.forward(transform, dr_a), indexing="ij")
        table = 0.1 + 0.02 * u + 0.03 * v + 0.004 * u * v
        de, dr = rng.uniform(0, 60, 500), rng.uniform(0, 1000, 500)
        fu, fv = lut.forward(transform, de), lut.forward(transform, dr)
        want = 0.1 + 0.02 * fu + 0.03 * fv + 0.004 * fu * fv
        np.testing.assert_allclose(lut.interpolate(de_a, dr_a, table, transform, de, dr), want,
                                   rtol=1e-12)
        # clamped outside: below 0 and beyond the last node take the edge values
        out = lut.interpolate(de_a, dr_a, table, transform, [-5.0, 500.0], [-1.0, 1e6])
        np.testing.assert_allclose(out, [table[0, 0], table[-1, -1]])


def test_runtime_lut_reader_matches_reference(exported, rng: np.random.Generator) -> None:
    path = exported["out"] / "lut.npz"
    with np.load(path, allow_pickle=False) as z:
        de_a, dr_a, table = z["de_axis"], z["dr_axis"], z["p_los"]
        transform = json.loads(str(z["meta"]))["axis_transform"]
    de, dr = rng.uniform(-1, 70, 20_000), rng.uniform(-1, 1200, 20_000)  # outside too
    ours = lut.interpolate(de_a, dr_a, table, transform, de, dr)
    theirs = Classifier.load(path).predict_proba(de, dr)[:, 0]
    assert np.abs(ours - theirs).max() <= 1e-4  # the runtime computes cells in float32


def test_quantised_lut_round_trip_and_float32_lut(exported, tmp_path, rng: np.random.Generator) -> None:
    """The uint16 table loads to the same p_LOS as the unquantised float32 one (an old-style
    file, still readable) to within half a quantisation step, and the reference reader agrees."""
    path = exported["out"] / "lut.npz"
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    fn, _ = lut.as_predictor(exported["model"])
    exact = lut.tabulate(fn, arrays["de_axis"], arrays["dr_axis"])
    np.savez(tmp_path / "f32.npz", **{**arrays, "p_los": exact.astype(np.float32)})
    half_step = 0.5 / lut.P_STEPS
    assert np.abs(lut.stored_p(arrays["p_los"]) - exact).max() <= half_step + 1e-9
    de, dr = rng.uniform(0, 60, 20_000), rng.uniform(0, 1000, 20_000)
    new = Classifier.load(path).predict_proba(de, dr)[:, 0]
    old = Classifier.load(tmp_path / "f32.npz").predict_proba(de, dr)[:, 0]
    assert np.abs(new - old).max() <= half_step + 1e-6  # + float32 round-off
    ref = lut.interpolate(arrays["de_axis"], arrays["dr_axis"], arrays["p_los"],
                          json.loads(str(arrays["meta"]))["axis_transform"], de, dr)
    assert np.abs(ref - new).max() <= 1e-4
    with pytest.raises(ValueError, match="dtype int32"):
        lut.stored_p(arrays["p_los"].astype(np.int32))


def test_write_lut_accepts_a_function_and_fails_loudly(tmp_path) -> None:
    def p(de, dr):  # a smooth closed form, bilinear error is easy to bound
        return 1.0 / (1.0 + np.exp((np.log1p(dr) - np.log1p(de) - 0.5) * 2.0))

    meta = write_lut(p, tmp_path / "f.npz", source_meta={"arch": "closed-form"})
    assert meta["max_error"] <= 2e-3 and meta["source"] == {"arch": "closed-form"}
    with pytest.raises(ValueError, match="max error"):
        write_lut(p, tmp_path / "g.npz", grid=3, tolerance=1e-6)
    assert not (tmp_path / "g.npz").exists() and not list(tmp_path.glob(".*"))


def test_identity_transform_model_exports_too(tmp_path) -> None:
    model = load_source(random_checkpoint(LAYERS, seed=8, transform="none", sharpness=2.0))
    write_onnx(model, tmp_path / "m.onnx", opset=17)
    write_model_npz(model, tmp_path / "m.npz")
    x = parity.domain_inputs()
    ref = parity.reference_probs(model, x)
    assert parity.check_onnx(tmp_path / "m.onnx", ref, x).ok
    assert parity.check_npz(tmp_path / "m.npz", ref, x).ok
    ops = {n.op_type for n in onnx.load(tmp_path / "m.onnx").graph.node}
    assert "Log" not in ops and "Sub" in ops and "Div" in ops


def test_growing_one_axis_matches_a_direct_measurement() -> None:
    def p(de, dr):  # steep along dr only: the chooser should refine dr alone
        return 1.0 / (1.0 + np.exp((np.log1p(dr) - 0.2 * np.log1p(de) - 2.0) * 12.0))

    pts = lut.random_points(60.0, 1000.0, 20_000, seed=0)
    rand = (*pts, lut.evaluate(p, *pts))
    square = lut._full(p, "log1p", 60.0, 1000.0, (65, 65), rand)
    grown = lut._grow_one_axis(p, square, 6e-3, rand)
    direct = lut._full(p, "log1p", 60.0, 1000.0, (65, 129), rand)
    assert square.max_error > 6e-3 and grown is not None and grown.p_los.shape == (65, 129)
    np.testing.assert_allclose(grown.p_los, direct.p_los, atol=1e-7)
    assert grown.max_error == pytest.approx(direct.max_error, abs=1e-7)
    assert grown.n_points == direct.n_points
    assert lut._grow_one_axis(p, square, 1e-9, rand) is None  # still over: no shortcut


def test_trained_checkpoint_npz_and_onnx_agree(tmp_path) -> None:
    """A trainer's checkpoint run by torch (as trained: logits / T), its model.npz run by the
    runtime, its ONNX run by onnxruntime, and train's own inference of the checkpoint.

    train's inference and model.npz are the same code (the runtime's ``MLPClassifier``) on
    the same bytes (one temperature fold, ``train.checkpoint.fold_temperature``): equal to
    the bit. torch and ONNX within ``parity.PARITY_TOL`` (1e-5) of them, because float32 is
    all that differs: the three backends sum in different orders (numpy's BLAS, torch's
    kernels, onnxruntime's MLAS) and torch divides the logits by T where the files carry W/T,
    b/T rounded to float32. Each moves the logit difference by a few float32 ulps of its size
    (|z / T| < 8 here: an ulp is at most 2^-21 = 4.8e-7), and the softmax's slope is at most
    1/4, so the probabilities move by about 1e-6 (measured: 1.0e-6); 1e-5 leaves a factor 10
    for other networks and platforms, and is 200 times below the LUT's bound (2e-3).
    """
    import dataclasses

    import torch

    from deeplocnet.train.checkpoint import build_network, checkpoint_arrays
    from deeplocnet.train.inference import checkpoint_predictor
    from deeplocnet.train.synthetic import separable_pairs
    from deeplocnet.train.trainer import train_classifier
    from deeplocnet.train.transform import InputTransform

    pairs = separable_pairs(n=3000, seed=1)
    flip = np.random.default_rng(0).random(len(pairs)) < 0.15   # label noise: a temperature near 1
    pairs = dataclasses.replace(pairs, los=pairs.los ^ flip)
    ckpt = train_classifier(pairs, arch="tiny", seed=0, epochs=4, batch_size=128, learning_rate=3e-3,
                            calibrate="always", progress=False)
    assert ckpt["temperature"] != 1.0          # the fold is exercised
    model = load_source(ckpt)
    w, b = checkpoint_arrays(ckpt)
    for mine, exported_ in zip(w + b, model.weights + model.biases, strict=True):
        np.testing.assert_array_equal(mine, exported_)           # one fold
    write_model_npz(model, tmp_path / "model.npz")
    write_onnx(model, tmp_path / "model.onnx")
    x = parity.domain_inputs()
    with torch.no_grad():
        z = build_network(ckpt)(torch.from_numpy(InputTransform.from_meta(ckpt).apply(x[:, 0], x[:, 1])))
        ref = torch.softmax(z / ckpt["temperature"], dim=1).numpy()
    npz = Classifier.load(tmp_path / "model.npz").predict_proba(x[:, 0], x[:, 1])
    np.testing.assert_array_equal(checkpoint_predictor(ckpt).predict_proba(x[:, 0], x[:, 1]), npz)
    ort = onnx_predict(tmp_path / "model.onnx", x)
    assert np.abs(npz - ref).max() <= parity.PARITY_TOL
    assert np.abs(ort - ref).max() <= parity.PARITY_TOL
    assert np.abs(ort - npz).max() <= parity.PARITY_TOL
    assert ref[:, 0].min() < 0.1 and ref[:, 0].max() > 0.9   # not a constant network: the bounds bite
