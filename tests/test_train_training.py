"""Training learns a separable rule, is deterministic, and checkpoints round-trip."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from deeplocnet.train.checkpoint import (  # noqa: E402
    FORMAT,
    build_network,
    load_checkpoint,
    save_checkpoint,
)
from deeplocnet.train.inference import checkpoint_predictor, load_predictor  # noqa: E402
from deeplocnet.train.metrics import classification_metrics  # noqa: E402
from deeplocnet.train.synthetic import separable_pairs  # noqa: E402
from deeplocnet.train.trainer import (  # noqa: E402
    DISTANCE_BINS,
    DISTANCE_POWER,
    fit_temperature,
    pair_weights,
    train_classifier,
)
from deeplocnet.train.transform import InputTransform  # noqa: E402

KW = {"arch": "tiny", "epochs": 8, "batch_size": 128, "learning_rate": 3e-3, "progress": False}


@pytest.fixture(scope="module")
def trained() -> dict:
    return train_classifier(separable_pairs(n=3000, seed=1), seed=0, calibrate="always", **KW)


def test_learns_separable_rule(trained: dict) -> None:
    test = separable_pairs(n=2000, seed=2)
    p = checkpoint_predictor(trained).predict_proba(test.de, test.dr)
    m = classification_metrics(test.los, p[:, 0])
    assert m["balanced_accuracy"] > 0.95
    assert m["roc_auc"] > 0.98
    assert trained["metrics"]["balanced_accuracy"] > 0.95
    assert np.allclose(p.sum(axis=1), 1.0)


def test_checkpoint_contents(trained: dict) -> None:
    assert trained["format"] == FORMAT
    assert trained["arch"] == "tiny" and trained["layers"] == [2, 32, 32, 16, 2]
    assert trained["parameters"] == 1714
    assert trained["input_transform"] == "log1p"
    assert trained["training_data"]["units"] == "m"
    assert len(trained["training_data"]["sha256"]) == 64
    assert trained["temperature"] > 0
    for key in ("accuracy", "balanced_accuracy", "ece", "roc_auc", "confusion", "n"):
        assert key in trained["metrics"]


def test_reload_gives_identical_outputs(trained: dict, tmp_path) -> None:
    path = str(tmp_path / "model.pt")
    save_checkpoint(trained, path)
    again = load_checkpoint(path)
    x = torch.randn(500, 2)
    with torch.no_grad():
        assert torch.equal(build_network(trained)(x), build_network(again)(x))
    de, dr = np.linspace(0.5, 40, 500), np.linspace(40, 0.5, 500)
    a = checkpoint_predictor(trained).predict_proba(de, dr)
    b = load_predictor(path).predict_proba(de, dr)
    assert np.array_equal(a, b)


def test_numpy_matches_torch_with_temperature(trained: dict) -> None:
    pairs = separable_pairs(n=300, seed=3)
    mlp = checkpoint_predictor(trained)
    x = torch.from_numpy(InputTransform.from_meta(trained).apply(pairs.de, pairs.dr))
    with torch.no_grad():
        ref = torch.softmax(build_network(trained)(x).double() / trained["temperature"], dim=1)
    assert np.allclose(mlp.predict_proba(pairs.de, pairs.dr), ref.numpy(), atol=1e-5)


def test_deterministic_for_a_seed() -> None:
    pairs = separable_pairs(n=800, seed=4)
    kw = dict(KW, epochs=2)
    a = train_classifier(pairs, seed=7, **kw)
    b = train_classifier(pairs, seed=7, **kw)
    c = train_classifier(pairs, seed=8, **kw)
    for k in a["state_dict"]:
        assert torch.equal(a["state_dict"][k], b["state_dict"][k])
    assert any(not torch.equal(a["state_dict"][k], c["state_dict"][k]) for k in a["state_dict"])


def test_fit_temperature_recovers_scale(rng: np.random.Generator) -> None:
    z = rng.normal(0, 3, 20000)
    los = rng.random(z.size) < 1 / (1 + np.exp(-z / 2.5))  # true logits are z / 2.5
    assert fit_temperature(z, los) == pytest.approx(2.5, rel=0.05)


def test_bad_parameters_named() -> None:
    pairs = separable_pairs(n=400, seed=0)
    with pytest.raises(ValueError, match="epochs == 0"):
        train_classifier(pairs, arch="tiny", seed=0, epochs=0)
    with pytest.raises(ValueError, match="arch == 'E'"):
        train_classifier(pairs, arch="E", seed=0)
    with pytest.raises(ValueError, match="one class"):
        train_classifier(pairs.subset(pairs.los), arch="tiny", seed=0)
    with pytest.raises(ValueError, match="len.pairs. == 20"):
        train_classifier(pairs.subset(np.arange(20)), arch="tiny", seed=0)


def test_val_layouts_are_held_out_of_training() -> None:
    pairs = separable_pairs(n=1500, seed=10, n_layouts=3)
    ckpt = train_classifier(pairs, seed=0, val_layouts=["synthetic-1"], **dict(KW, epochs=1))
    assert ckpt["training"]["n_val"] == int((pairs.layout == "synthetic-1").sum())
    assert ckpt["metrics"]["n"] == ckpt["training"]["n_val"]
    with pytest.raises(ValueError, match="val_layouts"):
        train_classifier(pairs, seed=0, val_layouts=["nope"], **KW)


def test_pair_weights_by_hand() -> None:
    # near: 3 LOS + 1 NLOS; far: 1 LOS + 3 NLOS
    de = np.array([1.0, 1.0, 1.0, 1.0, 59.0, 59.0, 60.0, 60.0])
    los = np.array([1, 1, 1, 0, 1, 0, 0, 0], dtype=bool)
    fit = np.arange(8)
    assert np.all(pair_weights(de, los, fit, "none") == 1.0)
    # balanced: n / (2 n_c) with 4 LOS and 4 NLOS: all 1; drop one NLOS from the fit
    assert np.allclose(pair_weights(de, los, fit, "balanced"), 1.0)
    w = pair_weights(de, los, fit[:-1], "balanced")  # 4 LOS, 3 NLOS counted
    assert np.allclose(w[los], 7 / 8) and np.allclose(w[~los], 7 / 6)
    # distance: bins of log1p(de) up to log1p(60); de=1 is in bin 5 of 32, 59 and 60 in the last
    assert [int(np.log1p(d) / np.log1p(60.0) * DISTANCE_BINS) for d in (1, 59)] == [5, DISTANCE_BINS - 1]
    w = pair_weights(de, los, fit, "distance")
    near = np.array([4 / 6, 4 / 6, 4 / 6, 4 / 2]) ** DISTANCE_POWER
    far = np.array([4 / 2, 4 / 6, 4 / 6, 4 / 6]) ** DISTANCE_POWER  # 1 LOS, 3 NLOS in the last bin
    assert np.allclose(w, np.concatenate([near, far]))
    # a bin holding one class keeps weight 1
    w = pair_weights(de[:3], los[:3], np.arange(3), "distance")
    assert np.allclose(w, 1.0)
