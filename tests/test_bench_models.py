"""The benchmark's classifier stand-ins compute the same network in every backend."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from deeplocnet.bench import models
from deeplocnet.runtime import Classifier


@pytest.fixture(scope="module")
def arrays() -> dict:
    return models.random_network()


def test_network_d_has_its_true_size(arrays: dict) -> None:
    assert models.n_parameters(models.NETWORK_D) == 454_202     # NOTES erratum 1
    assert arrays["meta"]["parameters"] == sum(v.size for k, v in arrays.items() if k != "meta")


def test_model_and_lut_files_load(arrays: dict, tmp_path: Path) -> None:
    model = models.write_model(arrays, tmp_path / "model.npz")
    lut = models.write_lut(model, tmp_path / "lut.npz", nodes=16)
    mlp, tab = Classifier.load(model), Classifier.load(lut)
    axis = tab.de_axis.astype(np.float32)
    de, dr = np.meshgrid(axis, axis, indexing="ij")
    np.testing.assert_allclose(tab.p_los(de, dr), mlp.p_los(de, dr), atol=1e-6)   # exact at the nodes


def _inputs() -> np.ndarray:
    return (np.random.default_rng(3).random((64, 2)) * 40).astype(np.float32)


def test_onnx_matches_numpy(arrays: dict, tmp_path: Path) -> None:
    pytest.importorskip("onnxruntime")
    mlp = Classifier.load(models.write_model(arrays, tmp_path / "model.npz"))
    x = _inputs()
    (probs,) = models.ort_session(arrays, threads=1).run(["probs"], {"input": x})
    np.testing.assert_allclose(probs[:, 0], mlp.p_los(x[:, 0], x[:, 1]), atol=1e-4)


def test_torch_matches_numpy(arrays: dict, tmp_path: Path) -> None:
    torch = pytest.importorskip("torch")
    mlp = Classifier.load(models.write_model(arrays, tmp_path / "model.npz"))
    x = _inputs()
    with torch.inference_mode():
        probs = models.torch_module(arrays)(torch.from_numpy(x)).numpy()
    np.testing.assert_allclose(probs[:, 0], mlp.p_los(x[:, 0], x[:, 1]), atol=1e-4)


def test_shipped_files_are_preferred(arrays: dict, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    model = models.write_model(arrays, tmp_path / "default_model.npz")
    lut = models.write_lut(model, tmp_path / "default_lut.npz", nodes=8)
    monkeypatch.setattr(models, "_shipped", lambda: (model, lut))
    files = models.classifier_files(tmp_path / "work")
    assert files.model == model and files.lut == lut and files.origin.startswith("shipped default network D")


def test_shipped_small_network_is_not_the_baseline(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    tiny = models.random_network([2, 8, 2])
    model = models.write_model(tiny, tmp_path / "default_model.npz")
    lut = models.write_lut(model, tmp_path / "default_lut.npz", nodes=8)
    monkeypatch.setattr(models, "_shipped", lambda: (model, lut))
    (tmp_path / "work").mkdir()
    files = models.classifier_files(tmp_path / "work")
    assert files.lut == lut                                   # the phone's table
    assert files.arrays["meta"]["layers"] == models.NETWORK_D  # but network D for the network rows


def test_stand_in_spreads_p_los(arrays: dict, tmp_path: Path) -> None:
    # so hc keeps some pairs and drops others, as with a trained model
    mlp = Classifier.load(models.write_model(arrays, tmp_path / "model.npz"))
    x = (np.random.default_rng(8).random((2000, 2)) * 40).astype(np.float32)
    p = mlp.p_los(x[:, 0], x[:, 1])
    assert 0.3 < float(np.mean(p >= 0.5)) < 0.7
    assert float(p.min()) < 0.2 and float(p.max()) > 0.8


def test_missing_backend_skips_its_rows(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from deeplocnet.bench import suite_classifier
    from deeplocnet.bench.context import Context

    def no_ort(*_args: object, **_kw: object) -> None:
        raise ImportError("No module named 'onnxruntime'", name="onnxruntime")

    monkeypatch.setattr(models, "ort_session", no_ort)
    ctx = Context(quick=True, threads=1, workdir=str(tmp_path), only=("classifier.ort1",))
    suite_classifier.run(ctx)
    assert [r["id"] for r in ctx.rows] == [f"classifier.ort1.b{n}" for n in suite_classifier.BATCHES]
    assert all(r["skipped"] == "not installed (onnxruntime)" for r in ctx.rows)
