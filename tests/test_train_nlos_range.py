"""The NLOS range model: the fit, its errors, and its trip checkpoint -> model.npz -> lut.npz -> ONNX."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from deeplocnet.cli import main  # noqa: E402
from deeplocnet.export import load_source, write_lut, write_model_npz  # noqa: E402
from deeplocnet.export.stamp import stamp_meta  # noqa: E402
from deeplocnet.export.testing import random_checkpoint  # noqa: E402
from deeplocnet.runtime import Classifier  # noqa: E402
from deeplocnet.runtime.nlos_range import NLOSRange  # noqa: E402
from deeplocnet.sim.dataset import LabelledPairs, save_pairs  # noqa: E402
from deeplocnet.train import nlos_range as nr  # noqa: E402
from deeplocnet.train.synthetic import separable_pairs  # noqa: E402


def lognormal_pairs(n: int, seed: int, mu: tuple[float, ...], log_sigma: tuple[float, ...],
                    los_share: float = 0.3, de_max: float = 25.0) -> LabelledPairs:
    """NLOS pairs with log(dr/de) ~ N(mu(log de), exp(log_sigma(log de))^2) exactly; LOS pairs near 1."""
    rng = np.random.default_rng(seed)
    de = np.exp(rng.uniform(math.log(0.5), math.log(de_max), n))
    x = np.log(de)
    m = sum(c * x**k for k, c in enumerate(mu))
    s = np.exp(sum(c * x**k for k, c in enumerate(log_sigma)))
    los = rng.random(n) < los_share
    y = np.where(los, rng.normal(0.0, 0.05, n), m + s * rng.standard_normal(n))
    dr = de * np.exp(y)
    nan3 = np.full((n, 3), np.nan)
    return LabelledPairs(de=de, dr=dr, los=los, rssi_dbm=-40 - 20 * np.log10(dr),
                         layout=np.array([f"L{i % 4}" for i in range(n)]), rx=nan3, ap=nan3.copy(),
                         ap_index=np.full(n, -1, dtype=np.int64), source="lognormal")


@pytest.mark.parametrize("mu, log_sigma, degree", [
    ((0.9,), (math.log(0.5),), 0),
    ((1.2, 0.15, -0.06), (-0.1, 0.12, -0.05), 2),
])
def test_fit_recovers_known_mu_and_sigma(mu: tuple[float, ...], log_sigma: tuple[float, ...],
                                         degree: int) -> None:
    pairs = lognormal_pairs(200_000, seed=3, mu=mu, log_sigma=log_sigma)
    model = nr.fit_nlos_range(pairs, degree=degree, max_distance=15.0)
    d = np.array([0.6, 1.0, 2.0, 5.0, 10.0, 15.0])
    x = np.log(d)
    m_true = sum(c * x**k for k, c in enumerate(mu))
    s_true = np.exp(sum(c * x**k for k, c in enumerate(log_sigma)))
    m_fit, s_fit = model.mu_sigma(d)
    np.testing.assert_allclose(m_fit, m_true, atol=0.02)
    np.testing.assert_allclose(s_fit, s_true, rtol=0.03)
    assert model.de_max == 15.0 and 0.5 <= model.de_min < 0.52        # only de <= 15 m was used
    info = dict(model.info)
    assert info["n_pairs"] == int(np.sum(~pairs.los & (pairs.de <= 15.0)))
    assert info["nll"] <= info["nll_fixed"] + 1e-9
    # the model's NLL is the Gaussian's on the data it was fitted on
    de, y = nr.nlos_samples(pairs, 15.0)
    assert nr.nll_y(model, de, y) == pytest.approx(info["nll"], abs=1e-5)


def test_fit_is_deterministic_and_leaves_torch_threads_alone() -> None:
    pairs = lognormal_pairs(20_000, seed=1, mu=(1.0, 0.1), log_sigma=(-0.3,))
    before = torch.get_num_threads()
    a = nr.fit_nlos_range(pairs, seed=4, max_pairs=5000)
    b = nr.fit_nlos_range(pairs, seed=4, max_pairs=5000)
    assert a == b and torch.get_num_threads() == before
    assert nr.fit_nlos_range(pairs, seed=5, max_pairs=5000).mu != a.mu    # the seed picks the subsample


def test_bad_input_raises_clear_errors() -> None:
    pairs = lognormal_pairs(2000, seed=0, mu=(1.0,), log_sigma=(0.0,))
    with pytest.raises(ValueError, match="no NLOS pairs in the data"):
        nr.fit_nlos_range(pairs.subset(pairs.los))
    with pytest.raises(ValueError, match="no NLOS pairs with de <= 0.1"):
        nr.fit_nlos_range(pairs, max_distance=0.1)
    with pytest.raises(ValueError, match="max_distance"):
        nr.fit_nlos_range(pairs, max_distance=-1.0)
    with pytest.raises(ValueError, match="degree"):
        nr.fit_nlos_range(pairs, degree=4)
    with pytest.raises(ValueError, match="need at least 60"):
        nr.fit_nlos_range(pairs.subset(np.flatnonzero(~pairs.los)[:20]))
    with pytest.raises(ValueError, match="LabelledPairs"):
        nr.fit_nlos_range({"de": [1.0]})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="same de"):
        nr.fit_arrays(np.full(100, 3.0), np.zeros(100), degree=1, de_max=10.0)
    with pytest.raises(ValueError, match="need de_max"):
        nr.fit_arrays(np.full(100, 3.0), np.zeros(100), degree=0)


def test_stored_form_round_trips_and_is_validated() -> None:
    pairs = lognormal_pairs(5000, seed=2, mu=(1.0, 0.1), log_sigma=(-0.3,))
    model = nr.fit_nlos_range(pairs)
    meta = json.loads(json.dumps(model.to_meta()))
    assert NLOSRange.from_meta(meta) == model
    for key, bad, match in [("kind", "gaussian", "kind"), ("mu", [], "mu"), ("mu", [1, 2, 3, 4, 5], "mu"),
                            ("log_sigma", ["a"], "log_sigma"), ("de_min", 20.0, "de_min"),
                            ("de_max", None, "de_min"), ("log_sigma", [30.0], "not a range model")]:
        with pytest.raises(ValueError, match=match):
            NLOSRange.from_meta({**meta, key: bad}, "x.npz: meta nlos_range")


def test_meta_flows_checkpoint_to_npz_lut_and_onnx(tmp_path: Path) -> None:
    onnx = pytest.importorskip("onnx")
    from deeplocnet.export.onnx_export import write_onnx

    model = nr.fit_nlos_range(lognormal_pairs(5000, seed=2, mu=(1.0, 0.1), log_sigma=(-0.3,)))
    ckpt = random_checkpoint([2, 8, 2], seed=0, sharpness=4.0)
    ckpt[nr.META_KEY] = model.to_meta()
    torch.save(ckpt, tmp_path / "m.pt")
    write_model_npz(tmp_path / "m.pt", tmp_path / "m.npz")
    write_lut(tmp_path / "m.pt", tmp_path / "lut.npz", grid=65, strict=False)
    for f in ("m.npz", "lut.npz"):
        assert Classifier.load(tmp_path / f).nlos_range == model
    assert load_source(tmp_path / "m.npz").meta[nr.META_KEY] == model.to_meta()   # npz -> export again
    write_onnx(load_source(tmp_path / "m.npz"), tmp_path / "m.onnx")
    props = {p.key: p.value for p in onnx.load(str(tmp_path / "m.onnx")).metadata_props}
    assert NLOSRange.from_meta(json.loads(props[nr.META_KEY])) == model
    assert json.loads(props["deeplocnet_meta"])[nr.META_KEY] == model.to_meta()
    # old files (no key) still load, with no model
    del ckpt[nr.META_KEY]
    write_model_npz(ckpt, tmp_path / "old.npz")
    assert Classifier.load(tmp_path / "old.npz").nlos_range is None
    # a damaged key is refused at the door, naming the file
    bad = random_checkpoint([2, 8, 2], seed=0)
    bad[nr.META_KEY] = {**model.to_meta(), "mu": "x"}
    with pytest.raises(ValueError, match="nlos_range.mu"):
        write_model_npz(bad, tmp_path / "bad.npz")


def test_stamp_changes_only_the_meta(tmp_path: Path) -> None:
    ckpt = random_checkpoint([2, 8, 2], seed=1, sharpness=4.0)
    write_model_npz(ckpt, tmp_path / "m.npz")
    write_lut(ckpt, tmp_path / "lut.npz", grid=33, strict=False)
    model = nr.fit_nlos_range(lognormal_pairs(5000, seed=2, mu=(1.0,), log_sigma=(-0.3,)))
    for f in ("m.npz", "lut.npz"):
        with np.load(tmp_path / f) as z:
            before = {k: z[k].copy() for k in z.files}
        out = stamp_meta(tmp_path / f, nr.META_KEY, model.to_meta())
        assert out["compressed"] == (f == "lut.npz")
        with np.load(tmp_path / f) as z:
            after = {k: z[k].copy() for k in z.files}
        assert set(before) == set(after)
        for k in before:
            if k != "meta":
                assert before[k].dtype == after[k].dtype and before[k].tobytes() == after[k].tobytes()
        m0, m1 = json.loads(str(before["meta"])), json.loads(str(after["meta"]))
        (m1.get("source", m1) if f == "lut.npz" else m1).pop(nr.META_KEY)
        assert m0 == m1
        assert Classifier.load(tmp_path / f).nlos_range == model
    with pytest.raises(ValueError, match="missing.npz: no such file"):
        stamp_meta(tmp_path / "missing.npz", nr.META_KEY, {})
    (tmp_path / "text.npz").write_text("not a zip")
    with pytest.raises(ValueError, match="text.npz: not an .npz"):
        stamp_meta(tmp_path / "text.npz", nr.META_KEY, {})


def test_train_command_stores_it(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = tmp_path / "data.npz"
    save_pairs(data, separable_pairs(n=2000, seed=5))
    npz = tmp_path / "m.npz"
    assert main(["train", "--data", str(data), "--arch", "tiny", "--epochs", "1", "--seed", "0",
                 "--out", str(tmp_path / "m.pt"), "--npz-out", str(npz), "--quiet", "--json"]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["nlos_range"]["kind"] == "lognormal-poly-logde" and out["nlos_range"]["max_distance"] == 15.0
    clf = Classifier.load(npz)
    assert clf.nlos_range is not None
    # separable_pairs draws NLOS log(dr/de) ~ U(0.4, 1.4): mean 0.9, std 1/sqrt(12)
    mu, sigma = clf.nlos_range.mu_sigma([3.0, 10.0])
    np.testing.assert_allclose(mu, 0.9, atol=0.06)
    np.testing.assert_allclose(sigma, 1 / math.sqrt(12), atol=0.05)
    assert main(["train", "--data", str(data), "--arch", "tiny", "--epochs", "1", "--seed", "0",
                 "--out", str(tmp_path / "n.pt"), "--npz-out", str(tmp_path / "n.npz"), "--no-nlos-range",
                 "--quiet", "--json"]) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["nlos_range"] is None
    assert Classifier.load(tmp_path / "n.npz").nlos_range is None


def test_crossval_scores_held_out_layouts() -> None:
    pairs = lognormal_pairs(40_000, seed=6, mu=(1.0, 0.1), log_sigma=(-0.4,))
    out = nr.crossval(pairs, folds=2, degrees=(0, 2), max_distance=15.0, seed=0)
    assert [f["test_layouts"] for f in out["folds"]] == [["L0", "L2"], ["L1", "L3"]]
    p = out["pooled"]
    assert p["n"] == int(np.sum(~pairs.los & (pairs.de <= 15)))
    # the data's true sigma is exp(-0.4) = 0.67, near the fixed 0.6, but its mean differs
    assert p["nll_degree2"] < p["nll_fixed"] and p["nll_degree2"] <= p["nll_degree0"] + 1e-3
