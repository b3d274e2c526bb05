"""Checkpoint and model.npz loading: validation, temperature folding, npz round trip."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from deeplocnet.export import load_source, predict_proba, write_model_npz
from deeplocnet.export.source import from_checkpoint
from deeplocnet.export.testing import random_checkpoint

LAYERS = [2, 12, 8, 2]


def _slow_forward(ckpt: dict, de: float, dr: float) -> np.ndarray:
    """Unfolded reference: one input at a time, float64, softmax(z / T)."""
    x = np.array([de, dr], dtype=np.float64)
    if ckpt["input_transform"] == "log1p":
        x = np.log1p(x)
    x = (x - np.array(ckpt["input_offset"])) / np.array(ckpt["input_scale"])
    sd = ckpt["state_dict"]
    keys = sorted({k.split(".")[0] for k in sd}, key=int)
    for i, k in enumerate(keys):
        x = sd[f"{k}.weight"].double().numpy() @ x + sd[f"{k}.bias"].double().numpy()
        if i < len(keys) - 1:
            x = np.maximum(x, 0.0)
    z = x / ckpt["temperature"]
    e = np.exp(z - z.max())
    return e / e.sum()


@pytest.mark.parametrize("transform", ["log1p", "none"])
def test_folded_numpy_matches_unfolded_reference(transform: str, rng: np.random.Generator) -> None:
    ckpt = random_checkpoint(LAYERS, seed=3, transform=transform, temperature=2.5, sharpness=4)
    model = load_source(ckpt)
    de, dr = rng.uniform(0, 60, 50), rng.uniform(0, 1000, 50)
    got = predict_proba(model, de, dr)
    want = np.array([_slow_forward(ckpt, a, b) for a, b in zip(de, dr, strict=True)])
    assert got.dtype == np.float32 and got.shape == (50, 2)
    np.testing.assert_allclose(got, want, atol=2e-6)
    assert model.meta["temperature"] == 2.5
    assert model.parameters == 12 * 2 + 12 + 8 * 12 + 8 + 2 * 8 + 2 == model.meta["parameters"]


def test_npz_schema_and_round_trip(tmp_path, rng: np.random.Generator) -> None:
    ckpt = random_checkpoint(LAYERS, seed=1)
    meta = write_model_npz(ckpt, tmp_path / "m.npz", fp16_path=tmp_path / "m16.npz")
    with np.load(tmp_path / "m.npz", allow_pickle=False) as z:
        assert sorted(z.files) == ["W0", "W1", "W2", "b0", "b1", "b2", "meta"]
        assert z["W0"].dtype == np.float32 and z["W0"].shape == (2, 12)
        assert z["b2"].shape == (2,) and z["meta"].shape == ()
        stored = json.loads(str(z["meta"]))
        assert stored["parameters"] == sum(z[k].size for k in z.files if k != "meta")
    assert stored == meta
    for key in ("schema", "arch", "layers", "parameters", "units", "input_transform",
                "input_offset", "input_scale", "temperature", "training_data", "metrics",
                "version"):
        assert key in stored, key
    assert stored["schema"] == 1 and stored["kind"] == "mlp" and stored["units"] == "m"
    assert set(stored["training_data"]) >= {"description", "sha256"}
    with np.load(tmp_path / "m16.npz", allow_pickle=False) as z:
        assert z["W1"].dtype == np.float16
    back = load_source(tmp_path / "m.npz")  # an .npz is a valid source too
    de, dr = rng.uniform(0, 60, 1000), rng.uniform(0, 1000, 1000)
    np.testing.assert_array_equal(predict_proba(back, de, dr), predict_proba(ckpt, de, dr))
    assert not list(tmp_path.glob(".*"))  # no temp files left


def test_state_dict_with_wrapper_prefix_is_accepted() -> None:
    ckpt = random_checkpoint(LAYERS, seed=2)
    wrapped = dict(ckpt, state_dict={f"net.{k}": v for k, v in ckpt["state_dict"].items()})
    a, b = load_source(ckpt), load_source(wrapped)
    for wa, wb in zip(a.weights, b.weights, strict=True):
        np.testing.assert_array_equal(wa, wb)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"format": "something-else"}, "format"),
        ({"layers": [2, 99, 8, 2]}, "layers"),
        ({"temperature": 0.0}, "temperature"),
        ({"temperature": float("nan")}, "temperature"),
        ({"input_transform": "sqrt"}, "input_transform"),
        ({"input_scale": [1.0, -2.0]}, "input_scale"),
        ({"input_offset": [1.0]}, "input_offset"),
        ({"training_data": "data.npz"}, "training_data"),
        ({"state_dict": {"0.weight": torch.zeros(3, 2)}}, "state_dict"),
    ],
)
def test_bad_checkpoint_fields_name_the_field(change: dict, message: str) -> None:
    ckpt = dict(random_checkpoint(LAYERS), **change)
    with pytest.raises(ValueError, match=message):
        from_checkpoint(ckpt, origin="x.pt")


def test_missing_keys_and_non_dicts() -> None:
    ckpt = random_checkpoint(LAYERS)
    del ckpt["metrics"]
    with pytest.raises(ValueError, match="missing metrics"):
        from_checkpoint(ckpt)
    with pytest.raises(ValueError, match="not a deeplocnet checkpoint"):
        from_checkpoint(torch.zeros(3))


def test_npz_with_wrong_parameter_count_is_refused(tmp_path) -> None:
    write_model_npz(random_checkpoint(LAYERS), tmp_path / "m.npz")
    with np.load(tmp_path / "m.npz", allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays["meta"]))
    meta["parameters"] = 1762  # the paper's unit count, not the true count
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(ValueError, match="parameters"):
        load_source(tmp_path / "bad.npz")


def test_units_of_the_training_data_reach_the_model_file(tmp_path) -> None:
    """A model trained on the authors' map-unit CSV must not be labelled as metres."""
    ckpt = random_checkpoint([2, 8, 2], seed=2)
    ckpt["training_data"]["units"] = "deeplocnet-map-units"
    meta = write_model_npz(ckpt, tmp_path / "model.npz")
    with np.load(tmp_path / "model.npz", allow_pickle=False) as z:
        stored = json.loads(str(z["meta"]))
    assert meta["units"] == stored["units"] == "deeplocnet-map-units"
