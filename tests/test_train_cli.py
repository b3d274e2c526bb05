"""The train / evaluate-classifier commands end to end on a small synthetic file."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("torch")

from deeplocnet.cli import main  # noqa: E402
from deeplocnet.sim.dataset import save_pairs  # noqa: E402
from deeplocnet.train.split import main as split_main  # noqa: E402
from deeplocnet.train.synthetic import separable_pairs  # noqa: E402


def _json(capsys: pytest.CaptureFixture[str]) -> dict:
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1
    return json.loads(out[0])


def test_train_then_evaluate(tmp_path, capsys) -> None:
    data = tmp_path / "data.npz"
    save_pairs(data, separable_pairs(n=3000, seed=5, n_layouts=3))
    assert split_main(["--data", str(data), "--test-layouts", "synthetic-2",
                       "--train-out", str(tmp_path / "tr.npz"),
                       "--test-out", str(tmp_path / "te.npz")]) == 0
    split = _json(capsys)
    assert split["test"]["layouts"] == ["synthetic-2"]
    assert "synthetic-2" not in split["train"]["layouts"]

    model = tmp_path / "m.pt"
    npz = tmp_path / "m.npz"
    rc = main(["train", "--data", str(tmp_path / "tr.npz"), "--arch", "tiny", "--epochs", "6",
               "--batch-size", "128", "--lr", "3e-3", "--seed", "0", "--out", str(model),
               "--npz-out", str(npz), "--quiet", "--json"])
    assert rc == 0
    trained = _json(capsys)
    assert trained["parameters"] == 1714 and trained["validation"]["balanced_accuracy"] > 0.9

    results = {}
    for path in (model, npz):
        assert main(["evaluate-classifier", "--model", str(path), "--data",
                     str(tmp_path / "te.npz"), "--max-distance", "15", "--json"]) == 0
        results[path.suffix] = _json(capsys)
    r = results[".pt"]
    assert set(r) >= {"accuracy", "balanced_accuracy", "confusion", "roc_auc", "ece", "n"}
    c = r["confusion"]
    assert c["TP"] + c["FP"] + c["TN"] + c["FN"] == r["n"]
    assert r["balanced_accuracy"] > 0.9
    # the exported model.npz, run by the runtime, gives the same numbers
    assert results[".npz"]["confusion"] == c
    assert results[".npz"]["ece"] == pytest.approx(r["ece"], abs=1e-4)


def test_user_errors_are_one_line(tmp_path, capsys) -> None:
    rc = main(["train", "--data", str(tmp_path / "missing.npz"), "--arch", "tiny",
               "--seed", "0", "--out", str(tmp_path / "m.pt")])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no such file" in err[0]


def test_unit_mismatch_refused(tmp_path, capsys) -> None:
    pairs = separable_pairs(n=600, seed=6)
    save_pairs(tmp_path / "m.npz", pairs)
    pairs.units = "deeplocnet-map-units"
    save_pairs(tmp_path / "u.npz", pairs)
    assert main(["train", "--data", str(tmp_path / "m.npz"), "--arch", "tiny", "--epochs", "1",
                 "--seed", "0", "--out", str(tmp_path / "m.pt"), "--quiet"]) == 0
    rc = main(["evaluate-classifier", "--model", str(tmp_path / "m.pt"),
               "--data", str(tmp_path / "u.npz")])
    assert rc == 2
    assert "map-units" in capsys.readouterr().err
    assert np.isfinite(pairs.de).all()


def test_layout_folds_cover_every_layout_once() -> None:
    from deeplocnet.train.crossval import layout_folds

    folds = layout_folds(["c", "a", "b", "d", "e", "a"], 2)
    assert folds == [["a", "c", "e"], ["b", "d"]]
    with pytest.raises(ValueError, match="folds == 9"):
        layout_folds(["a", "b"], 9)


def test_crossval_leave_layouts_out(tmp_path, capsys) -> None:
    from deeplocnet.train.crossval import main as cv_main

    data = tmp_path / "d.npz"
    save_pairs(data, separable_pairs(n=2400, seed=9, n_layouts=3))
    assert cv_main(["--data", str(data), "--arch", "tiny", "--folds", "3", "--epochs", "3",
                    "--batch-size", "128", "--lr", "3e-3", "--quiet", "--json"]) == 0
    r = _json(capsys)
    assert len(r["folds"]) == 3
    assert sorted(r["per_layout"]) == ["synthetic-0", "synthetic-1", "synthetic-2"]
    assert r["n"] == sum(f["n"] for f in r["folds"])  # every test pair is out of fold
    assert r["balanced_accuracy"] > 0.9
    for name, bands in r["per_layout_band"].items():  # the default bands cover 0-15 m, as the test set
        assert [b["de"] for b in bands] == [[0, 2], [2, 5], [5, 10], [10, 15]]
        conf = r["per_layout"][name]["confusion"]
        assert sum(b["n_los"] for b in bands) == conf["TP"] + conf["FN"]
        assert sum(b["n_nlos"] for b in bands) == conf["TN"] + conf["FP"]
    assert cv_main(["--data", str(data), "--arch", "tiny", "--bands", "0,5,5", "--quiet"]) == 2
    assert "band edges" in capsys.readouterr().err


def test_crossval_validates_on_whole_training_layouts(tmp_path, capsys) -> None:
    from deeplocnet.train.crossval import main as cv_main

    data = tmp_path / "d.npz"
    save_pairs(data, separable_pairs(n=3200, seed=9, n_layouts=4))
    assert cv_main(["--data", str(data), "--arch", "tiny", "--folds", "2", "--epochs", "2",
                    "--batch-size", "128", "--val-layouts", "1", "--quiet", "--json"]) == 0
    for fold in _json(capsys)["folds"]:
        assert len(fold["val_layouts"]) == 1 and fold["val_layouts"][0] not in fold["test_layouts"]
        # one of the fold's two training layouts: about half of its training pairs
        assert 0.3 < fold["validation"]["n"] / fold["n_train"] < 0.7


def test_a_constant_classifier_is_flagged(tmp_path, capsys) -> None:
    """A learning rate of 30 kills every ReLU: the network says one class everywhere (balanced
    accuracy 0.500), which is warned on stderr (even with --quiet) and recorded in the JSON."""
    save_pairs(tmp_path / "c.npz", separable_pairs(n=1000, seed=8))
    assert main(["train", "--data", str(tmp_path / "c.npz"), "--arch", "tiny", "--epochs", "2",
                 "--lr", "30", "--seed", "0", "--out", str(tmp_path / "c.pt"),
                 "--quiet", "--no-nlos-range", "--json"]) == 0
    cap = capsys.readouterr()
    out = json.loads(cap.out.strip().splitlines()[-1])
    assert out["constant_classifier"] is True and "balanced accuracy" in out["warnings"][0]
    assert "warning: the classifier is constant" in cap.err


def test_evaluate_accepts_the_default_model(tmp_path, capsys) -> None:
    save_pairs(tmp_path / "t.npz", separable_pairs(n=500, seed=9))
    assert main(["evaluate-classifier", "--model", "default", "--data", str(tmp_path / "t.npz"),
                 "--json"]) == 0
    r = _json(capsys)
    assert r["kind"] == "lut" and r["arch"] == "D" and r["n"] == 500
