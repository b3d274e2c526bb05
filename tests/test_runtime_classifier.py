"""Classifier loading (MLP and LUT), their arithmetic against independent references, and refusals."""

from __future__ import annotations

import json
import pickle
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from deeplocnet.runtime import Classifier, LUTClassifier, MLPClassifier

LAYERS = [2, 8, 6, 2]


def mlp_arrays(seed: int = 5) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    arrays: dict[str, Any] = {}
    for i, (a, b) in enumerate(zip(LAYERS[:-1], LAYERS[1:], strict=True)):
        arrays[f"W{i}"] = rng.normal(0, 0.8, (a, b)).astype(np.float32)
        arrays[f"b{i}"] = rng.normal(0, 0.1, b).astype(np.float32)
    return arrays


def mlp_meta(arrays: dict[str, Any], **over: Any) -> dict[str, Any]:
    meta = {
        "schema": 1, "kind": "mlp", "arch": "tiny", "layers": LAYERS,
        "parameters": int(sum(v.size for v in arrays.values())), "units": "m",
        "input_transform": "log1p", "input_offset": [1.5, 2.0], "input_scale": [0.8, 1.2],
        "temperature": 1.0,
    }
    meta.update(over)
    return meta


def save(path: Path, arrays: dict[str, Any], meta: dict[str, Any] | None, compressed: bool = False) -> Path:
    extra = {} if meta is None else {"meta": np.str_(json.dumps(meta))}
    (np.savez_compressed if compressed else np.savez)(path, **arrays, **extra)
    return path


def write_mlp(path: Path, **over: Any) -> Path:
    arrays = mlp_arrays()
    return save(path, arrays, mlp_meta(arrays, **over))


def lut_axes(transform: str = "log1p") -> tuple[np.ndarray, np.ndarray]:
    if transform == "log1p":
        return np.expm1(np.linspace(0, np.log1p(60.0), 13)), np.expm1(np.linspace(0, np.log1p(200.0), 17))
    return np.linspace(0, 60.0, 13), np.linspace(0, 200.0, 17)


def write_lut(path: Path, transform: str = "log1p", compressed: bool = False, **arrays_over: Any) -> Path:
    de_axis, dr_axis = lut_axes(transform)
    table = np.random.default_rng(3).random((de_axis.size, dr_axis.size)).astype(np.float32)
    arrays = {"de_axis": de_axis, "dr_axis": dr_axis, "p_los": table}
    arrays.update(arrays_over)
    meta = {"schema": 1, "kind": "lut", "axis_transform": transform, "max_error": 0.0}
    return save(path, arrays, meta, compressed)


# -- MLP ------------------------------------------------------------------------

def reference_mlp(arrays: dict[str, Any], meta: dict[str, Any], x: np.ndarray) -> np.ndarray:
    """An independent float64 forward pass: transform, normalise, ReLU layers, softmax."""
    h = np.log1p(np.maximum(x.astype(np.float64), 0.0))
    h = (h - np.array(meta["input_offset"])) / np.array(meta["input_scale"])
    n = len(LAYERS) - 1
    for i in range(n):
        h = h @ arrays[f"W{i}"].astype(np.float64) + arrays[f"b{i}"].astype(np.float64)
        if i < n - 1:
            h = np.where(h > 0, h, 0.0)
    e = np.exp(h - h.max(axis=1, keepdims=True))
    return e / e.sum(axis=1, keepdims=True)


def test_mlp_matches_independent_forward_pass(tmp_path: Path) -> None:
    arrays = mlp_arrays()
    meta = mlp_meta(arrays)
    clf = Classifier.load(save(tmp_path / "model.npz", arrays, meta))
    assert isinstance(clf, MLPClassifier)
    assert clf.n_parameters == meta["parameters"]
    rng = np.random.default_rng(1)
    de, dr = rng.uniform(0, 50, 500), rng.uniform(0, 150, 500)
    got = clf.predict_proba(de, dr)
    ref = reference_mlp(arrays, meta, np.stack([de, dr], axis=1))
    assert got.shape == (500, 2) and got.dtype == np.float32
    np.testing.assert_allclose(got, ref, atol=2e-6)
    np.testing.assert_allclose(got.sum(axis=1), 1.0, atol=1e-6)
    assert ref[:, 0].std() > 0.05  # the net is not trivially constant


def test_mlp_fp16_file_loads(tmp_path: Path) -> None:
    """model_fp16.npz: the same schema with float16 weights, evaluated in float32."""
    arrays = mlp_arrays()
    meta = mlp_meta(arrays)
    half = {k: v.astype(np.float16) for k, v in arrays.items()}
    clf = Classifier.load(save(tmp_path / "model_fp16.npz", half, meta))
    rng = np.random.default_rng(7)
    de, dr = rng.uniform(0, 50, 200), rng.uniform(0, 150, 200)
    ref = reference_mlp({k: v.astype(np.float32) for k, v in half.items()}, meta, np.stack([de, dr], axis=1))
    np.testing.assert_allclose(clf.predict_proba(de, dr), ref, atol=2e-6)


def test_mlp_p_los_writes_into_out(tmp_path: Path) -> None:
    clf = Classifier.load(write_mlp(tmp_path / "model.npz"))
    de = np.full((3, 4), 5.0, dtype=np.float32)
    dr = np.linspace(1, 40, 3, dtype=np.float32)[:, None]
    out = np.empty((3, 4), dtype=np.float32)
    res = clf.p_los(de, dr, out=out)
    assert res is out
    np.testing.assert_allclose(out[:, 0], clf.predict_proba(np.full(3, 5.0), dr.ravel())[:, 0], atol=1e-7)


# -- LUT ------------------------------------------------------------------------

def reference_bilinear(de_axis: np.ndarray, dr_axis: np.ndarray, table: np.ndarray,
                       de: float, dr: float, transform: str = "log1p") -> float:
    """Scalar bilinear interpolation in the transformed coordinate, cell found by search, clamped."""
    def t(x: np.ndarray | float) -> np.ndarray:
        return np.log1p(x) if transform == "log1p" else np.asarray(x, dtype=np.float64)
    tu, tv = t(de_axis), t(dr_axis)
    u = min(max(float(t(max(de, 0.0))), tu[0]), tu[-1])
    v = min(max(float(t(max(dr, 0.0))), tv[0]), tv[-1])
    i = min(int(np.searchsorted(tu, u, side="right")) - 1, len(tu) - 2)
    j = min(int(np.searchsorted(tv, v, side="right")) - 1, len(tv) - 2)
    a = (u - tu[i]) / (tu[i + 1] - tu[i])
    b = (v - tv[j]) / (tv[j + 1] - tv[j])
    t = table.astype(np.float64)
    return float((1 - a) * (1 - b) * t[i, j] + (1 - a) * b * t[i, j + 1]
                 + a * (1 - b) * t[i + 1, j] + a * b * t[i + 1, j + 1])


def test_lut_exact_at_nodes(tmp_path: Path) -> None:
    clf = Classifier.load(write_lut(tmp_path / "lut.npz"))
    assert isinstance(clf, LUTClassifier)
    de, dr = np.meshgrid(clf.de_axis, clf.dr_axis, indexing="ij")
    got = clf.predict_proba(de.ravel(), dr.ravel())[:, 0].reshape(de.shape)
    np.testing.assert_allclose(got, clf.table, atol=2e-6)


@pytest.mark.parametrize("transform", ["log1p", "none"])
def test_lut_bilinear_between_nodes_and_clamped(tmp_path: Path, transform: str) -> None:
    clf = Classifier.load(write_lut(tmp_path / "lut.npz", transform=transform))
    assert isinstance(clf, LUTClassifier)
    rng = np.random.default_rng(2)
    de = np.concatenate([rng.uniform(0, 60, 300), [-5.0, 0.0, 60.0, 500.0, 1e9]])
    dr = np.concatenate([rng.uniform(0, 200, 300), [3.0, -1.0, 200.0, 1e4, 0.5]])
    got = clf.predict_proba(de, dr)[:, 0]
    ref = [reference_bilinear(clf.de_axis, clf.dr_axis, clf.table, a, b, transform)
           for a, b in zip(de, dr, strict=True)]
    np.testing.assert_allclose(got, ref, atol=1e-5)
    # clamped: far outside equals the edge node
    assert got[-2] == pytest.approx(float(clf.table[-1, -1]), abs=1e-6)


def test_lut_linear_along_each_axis_in_transformed_coordinate(tmp_path: Path) -> None:
    # a table that is linear in (log1p de, log1p dr) is reproduced exactly by bilinear interpolation
    de_axis, dr_axis = lut_axes("log1p")
    tu, tv = np.log1p(de_axis), np.log1p(dr_axis)
    table = (0.1 + 0.3 * tu[:, None] / tu[-1] + 0.5 * tv[None, :] / tv[-1]).astype(np.float32)
    clf = Classifier.load(write_lut(tmp_path / "lut.npz", p_los=table))
    rng = np.random.default_rng(4)
    de, dr = rng.uniform(0, 60, 200), rng.uniform(0, 200, 200)
    exact = 0.1 + 0.3 * np.log1p(de) / tu[-1] + 0.5 * np.log1p(dr) / tv[-1]
    np.testing.assert_allclose(clf.predict_proba(de, dr)[:, 0], exact, atol=2e-6)


def test_uint16_lut_is_scaled_once_at_load(tmp_path: Path) -> None:
    """p_los stored as uint16 (p = q / 65535, compressed npz) reads as the float32 table it
    quantises, to half a step; float32 and float64 tables load as they are."""
    de_axis, dr_axis = lut_axes()
    exact = np.random.default_rng(3).random((de_axis.size, dr_axis.size))
    exact[0, 0], exact[-1, -1] = 0.0, 1.0
    q = np.rint(exact * 65535).astype(np.uint16)
    clf = Classifier.load(write_lut(tmp_path / "q.npz", compressed=True, p_los=q))
    assert isinstance(clf, LUTClassifier) and clf.table.dtype == np.float32
    assert clf.table[0, 0] == 0.0 and clf.table[-1, -1] == 1.0
    np.testing.assert_allclose(clf.table, q / 65535.0, atol=3e-8, rtol=0)
    rng = np.random.default_rng(8)
    de, dr = rng.uniform(0, 70, 2000), rng.uniform(0, 250, 2000)
    got = clf.predict_proba(de, dr)[:, 0]
    for dtype in (np.float32, np.float64):
        old = Classifier.load(write_lut(tmp_path / "f.npz", p_los=exact.astype(dtype)))
        assert old.table.dtype == np.float32
        np.testing.assert_allclose(got, old.predict_proba(de, dr)[:, 0], atol=0.5 / 65535 + 1e-6, rtol=0)


@pytest.mark.parametrize("dtype", [np.int32, np.uint8, np.int16, np.uint32, np.bool_])
def test_lut_of_other_integer_dtypes_is_refused(tmp_path: Path, dtype: type) -> None:
    p = write_lut(tmp_path / "l.npz", p_los=np.zeros((13, 17), dtype=dtype))
    refuse(p, f"p_los has dtype {np.dtype(dtype)}, must be uint16 or floating point")


def test_lut_scratch_does_not_grow_beyond_reservation(tmp_path: Path) -> None:
    clf = Classifier.load(write_lut(tmp_path / "lut.npz"))
    held = clf.nbytes
    clf.predict_proba(np.ones(100_000), np.ones(100_000))
    assert clf.nbytes == held
    clf.reserve(1000)
    assert clf.nbytes == held + 1000 * (4 + np.dtype(np.intp).itemsize + 4)   # rows path: u, node, node32


# -- refusals -------------------------------------------------------------------

def refuse(path: Path, fragment: str) -> None:
    with pytest.raises(ValueError) as info:
        Classifier.load(path)
    msg = str(info.value)
    assert str(path) in msg, msg
    assert fragment in msg, msg


def test_pickled_object_array_is_refused(tmp_path: Path) -> None:
    arrays: dict[str, Any] = mlp_arrays()
    meta = mlp_meta(arrays)
    arrays["W1"] = np.array([{"evil": 1}, None], dtype=object)
    refuse(save(tmp_path / "m.npz", arrays, meta), "pickled")


def test_plain_pickle_and_bare_npy_are_refused(tmp_path: Path) -> None:
    p = tmp_path / "model.npz"
    p.write_bytes(pickle.dumps({"W0": np.zeros((2, 2))}))
    refuse(p, "not a readable .npz")
    q = tmp_path / "model.npy"
    np.save(q, np.zeros(3))
    refuse(q, ".npy")


@pytest.mark.parametrize("keep", [0.2, 0.5, 0.9, 0.99])
def test_truncated_file_is_refused(tmp_path: Path, keep: float) -> None:
    full = write_mlp(tmp_path / "model.npz").read_bytes()
    cut = tmp_path / "cut.npz"
    cut.write_bytes(full[: int(len(full) * keep)])
    refuse(cut, "")


def test_damaged_member_is_refused(tmp_path: Path) -> None:
    raw = bytearray(write_mlp(tmp_path / "model.npz").read_bytes())
    raw[200:260] = b"\x00" * 60  # inside the first member's data: CRC or header breaks
    bad = tmp_path / "bad.npz"
    bad.write_bytes(bytes(raw))
    refuse(bad, "")


def test_missing_file(tmp_path: Path) -> None:
    refuse(tmp_path / "nope.npz", "no such file")


def test_wrong_shapes_are_refused(tmp_path: Path) -> None:
    arrays = mlp_arrays()
    arrays["W1"] = np.zeros((7, 6), dtype=np.float32)  # does not chain from 8
    refuse(save(tmp_path / "m.npz", arrays, mlp_meta(arrays)), "do not chain")
    arrays = mlp_arrays()
    arrays["b2"] = np.zeros(3, dtype=np.float32)
    refuse(save(tmp_path / "m2.npz", arrays, mlp_meta(arrays)), "layer 2")
    arrays = mlp_arrays()
    del arrays["b1"]
    refuse(save(tmp_path / "m3.npz", arrays, mlp_meta(arrays)), "missing")
    refuse(write_lut(tmp_path / "l.npz", p_los=np.zeros((13, 16), dtype=np.float32)), "p_los shape")


def test_parameter_count_mismatch_is_refused(tmp_path: Path) -> None:
    arrays = mlp_arrays()
    refuse(save(tmp_path / "m.npz", arrays, mlp_meta(arrays, parameters=1762)), "parameters == 1762")
    refuse(save(tmp_path / "m2.npz", arrays, mlp_meta(arrays, parameters="lots")), "parameters")


def test_non_uniform_lut_axis_is_refused(tmp_path: Path) -> None:
    de_axis, _ = lut_axes("log1p")
    bent = de_axis.copy()
    bent[5] *= 1.05
    refuse(write_lut(tmp_path / "l.npz", de_axis=bent), "de_axis is not uniform")
    # uniform in metres is not uniform in log1p
    refuse(write_lut(tmp_path / "l2.npz", dr_axis=np.linspace(0, 200.0, 17)), "dr_axis is not uniform")
    dec = de_axis[::-1].copy()
    refuse(write_lut(tmp_path / "l3.npz", de_axis=dec), "de_axis")


def test_other_inconsistencies_are_refused(tmp_path: Path) -> None:
    de_axis, dr_axis = lut_axes()
    nan_axis = de_axis.copy()
    nan_axis[3] = np.nan
    refuse(write_lut(tmp_path / "a.npz", de_axis=nan_axis), "non-finite")
    refuse(write_lut(tmp_path / "b.npz", p_los=np.full((13, 17), 1.5, dtype=np.float32)), "outside [0, 1]")
    refuse(write_lut(tmp_path / "c.npz", p_los=np.full((13, 17), "x")), "dtype")
    arrays = mlp_arrays()
    arrays["W0"] = arrays["W0"].astype(np.int64)
    refuse(save(tmp_path / "d.npz", arrays, mlp_meta(arrays)), "W0 has dtype")
    arrays = mlp_arrays()
    refuse(save(tmp_path / "e.npz", arrays, None), "no 'meta'")
    refuse(save(tmp_path / "f.npz", arrays, mlp_meta(arrays, schema=2)), "schema")
    refuse(save(tmp_path / "g.npz", arrays, mlp_meta(arrays, kind="svm")), "kind")
    refuse(save(tmp_path / "h.npz", arrays, mlp_meta(arrays, input_scale=[1.0, 0.0])), "input_scale")
    refuse(save(tmp_path / "i.npz", arrays, mlp_meta(arrays, input_offset=[1.0])), "input_offset")
    refuse(save(tmp_path / "j.npz", arrays, mlp_meta(arrays, input_transform="sqrt")), "input_transform")
    np.savez(tmp_path / "k.npz", **arrays, meta=np.str_("{not json"))
    refuse(tmp_path / "k.npz", "JSON")


def test_load_default_is_clear_when_nothing_is_shipped(tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    """Both branches in every checkout: the package's models folder is pointed at an empty
    folder (nothing shipped), then at one holding a model file of the wrong form."""
    import deeplocnet.runtime.classifier as classifier_module

    monkeypatch.setattr(classifier_module.resources, "files", lambda package: tmp_path)
    with pytest.raises(FileNotFoundError, match="no default model is shipped.*build-default-model"):
        Classifier.load_default()
    (tmp_path / "models").mkdir()
    np.savez(tmp_path / "models" / "default_lut.npz", W0=np.zeros((2, 2), np.float32),
             b0=np.zeros(2, np.float32), meta=np.array(json.dumps({"schema": 1, "kind": "mlp"})))
    with pytest.raises(ValueError, match="must be a lut file"):
        Classifier.load_default()       # the shipped default must be the fast LUT form
    monkeypatch.undo()
    assert isinstance(Classifier.load_default(), LUTClassifier)   # what this checkout ships


def test_reads_what_export_writes(tmp_path: Path) -> None:
    """Integration: a LUT written by ``deeplocnet.export`` loads here and honours its measured error."""
    try:
        from deeplocnet.export.lut import write_lut
    except Exception as exc:  # the export tools are optional beside the runtime
        pytest.skip(f"deeplocnet.export not importable: {exc}")

    def fn(de: np.ndarray, dr: np.ndarray) -> np.ndarray:
        return np.asarray(1 / (1 + np.exp(6 * (np.log1p(dr) - np.log1p(de)) - 3)))

    meta = write_lut(fn, tmp_path / "lut.npz", source_meta={"schema": 1, "kind": "mlp", "arch": "tiny"},
                     grid=65, axis_transform="log1p", strict=False)
    clf = Classifier.load(tmp_path / "lut.npz")
    assert isinstance(clf, LUTClassifier)
    rng = np.random.default_rng(5)
    de, dr = rng.uniform(0, 50, 2000), rng.uniform(0, 150, 2000)
    err = np.abs(clf.predict_proba(de, dr)[:, 0] - fn(de, dr)).max()
    assert err <= float(meta["max_error"]) + 1e-5


def test_lut_per_row_path_matches_general_path(tmp_path: Path) -> None:
    """The filters call p_los with de (k, N) and dr (k, 1): a separable fast path; same numbers."""
    clf = Classifier.load(write_lut(tmp_path / "lut.npz"))
    assert isinstance(clf, LUTClassifier)
    clf.reserve(6 * 500, 6)
    rng = np.random.default_rng(6)
    de = (rng.random((6, 500)) * 80).astype(np.float32)        # beyond the grid too: clamped
    dr = np.array([[0.0], [0.3], [5.0], [77.7], [200.0], [950.0]], dtype=np.float32)
    fast = clf.p_los(de, dr).copy()
    general = clf.p_los(de, np.ascontiguousarray(np.broadcast_to(dr, de.shape)))
    np.testing.assert_allclose(fast, general, atol=1e-6)
    ref = [[reference_bilinear(clf.de_axis, clf.dr_axis, clf.table, float(a), float(dr[j, 0]))
            for a in de[j, :50]] for j in range(6)]
    np.testing.assert_allclose(fast[:, :50], ref, atol=1e-5)


def test_lut_per_row_path_clamps_hostile_distances_like_the_general_path(tmp_path: Path) -> None:
    """The rows path gathers with mode="wrap", which is only right if every index is in range:
    NaN, +-inf, negatives, the axis's last node and beyond all clamp as the general path does."""
    from deeplocnet.export import lut as L

    def fn(de: np.ndarray, dr: np.ndarray) -> np.ndarray:
        return 1.0 / (1.0 + np.exp((np.log1p(dr) - np.log1p(de)) * 4.0 - 0.5))

    L.write_lut(fn, tmp_path / "u.npz", grid=65, axis_transform="log1p", de_max=60.0, dr_max=200.0,
                source_meta={}, strict=False)
    L.thin_file(tmp_path / "u.npz", tmp_path / "t.npz", fn, threshold=2e-3)
    for path in (tmp_path / "u.npz", tmp_path / "t.npz", write_lut(tmp_path / "l.npz")):
        clf = Classifier.load(path)
        assert isinstance(clf, LUTClassifier)
        end = float(clf.de_axis[-1])
        row = [np.nan, np.inf, -np.inf, -5.0, -0.0, 0.0, end, np.nextafter(end, 0), 1e30, 3.0]
        de = np.array([row, row[::-1], row], dtype=np.float32)
        dr = np.array([[0.0], [7.0], [np.inf]], dtype=np.float32)
        clf.reserve(de.size, rows=3)
        rows = clf.p_los(de, dr, out=np.empty_like(de))
        general = clf.predict_proba(de.ravel(), np.broadcast_to(dr, de.shape).ravel())[:, 0]
        np.testing.assert_allclose(rows.ravel(), general, atol=1e-6, rtol=0)
        nan_as_zero = clf.predict_proba(np.zeros(2), dr[[0, 2], 0])[:, 0]
        np.testing.assert_allclose(rows[[0, 2], 0], nan_as_zero, atol=1e-6)   # NaN counts as 0 m


@pytest.mark.parametrize("kind", ["mlp", "lut", "lut_uint16_deflate"])
def test_damaged_bytes_always_raise_value_error(tmp_path: Path, kind: str) -> None:
    """Seeded corruption (flipped bytes, truncation, zeroed runs): ValueError naming the file, or a
    file that still loads and answers; never another exception type (found by fuzzing)."""
    if kind == "mlp":
        src = write_mlp(tmp_path / "m.npz")
    elif kind == "lut":
        src = write_lut(tmp_path / "l.npz")
    else:  # as the exporter writes it: zlib errors must be caught too
        q = np.random.default_rng(3).integers(0, 65536, (13, 17), dtype=np.uint16)
        src = write_lut(tmp_path / "l.npz", compressed=True, p_los=q)
    raw = src.read_bytes()
    rng = np.random.default_rng(0)
    bad = tmp_path / "x.npz"
    refused = 0
    for t in range(300):
        b = bytearray(raw)
        if t % 3 == 0:
            for _ in range(int(rng.integers(1, 8))):
                b[int(rng.integers(len(b)))] = int(rng.integers(256))
        elif t % 3 == 1:
            b = b[: int(rng.integers(len(b)))]
        else:
            i = int(rng.integers(len(b)))
            b[i:i + 16] = bytes(16)
        bad.write_bytes(bytes(b))
        try:
            clf = Classifier.load(bad)
        except ValueError as exc:
            assert str(bad) in str(exc)
            refused += 1
        else:
            assert clf.predict_proba([1.0, 5.0], [2.0, 50.0]).shape == (2, 2)
    assert refused > 250


# -- thinned axes (meta fine_grid, issue 17) ------------------------------------

def test_thinned_lut_matches_the_independent_reader_on_both_paths(tmp_path: Path) -> None:
    """A table thinned by export.lut.thin_file: fewer nodes, nodes of the fine grid, and the
    runtime's arithmetic (fine grid + lookups; the rows path resampled onto the fine de grid)
    agrees with export.lut.interpolate (searchsorted on the axes in metres) on both paths."""
    from deeplocnet.export import lut as L

    def fn(de: np.ndarray, dr: np.ndarray) -> np.ndarray:
        return 1.0 / (1.0 + np.exp((np.log1p(dr) - np.log1p(de)) * 4.0 - 0.5))

    L.write_lut(fn, tmp_path / "u.npz", grid=129, axis_transform="log1p", de_max=60.0, dr_max=200.0,
                source_meta={}, strict=False)
    meta = L.thin_file(tmp_path / "u.npz", tmp_path / "t.npz", fn, threshold=2e-3)
    clf = Classifier.load(tmp_path / "t.npz")
    assert isinstance(clf, LUTClassifier) and meta["fine_grid"] == [129, 129]
    assert clf.stored.dtype == np.uint16 and clf.stored.size < 0.7 * 129 * 129
    with np.load(tmp_path / "t.npz") as z:
        de_a, dr_a, q = z["de_axis"], z["dr_axis"], z["p_los"]
    rng = np.random.default_rng(5)
    de = rng.uniform(-1, 70, (12, 400)).astype(np.float32)
    dr = rng.uniform(0, 220, (12, 1)).astype(np.float32)
    ref = L.interpolate(de_a, dr_a, q, "log1p", de.ravel(), np.broadcast_to(dr, de.shape).ravel())
    clf.reserve(de.size, rows=12)
    rows = clf.p_los(de, dr, out=np.empty_like(de))                  # the filters' path
    flat = clf.predict_proba(de.ravel(), np.broadcast_to(dr, de.shape).ravel())[:, 0]   # general
    np.testing.assert_allclose(rows.ravel(), ref, atol=3e-6, rtol=0)
    np.testing.assert_allclose(flat, ref, atol=3e-6, rtol=0)
    truth = fn(np.maximum(de.ravel(), 0.0).astype(np.float64), np.broadcast_to(dr, de.shape).ravel())
    inside = (de.ravel() <= 60) & (np.broadcast_to(dr, de.shape).ravel() <= 200)
    assert np.abs(ref - truth)[inside].max() <= meta["max_error"] * 1.05 + 1e-9


def test_thinned_axis_off_the_fine_grid_is_refused(tmp_path: Path) -> None:
    de_axis, dr_axis = lut_axes()
    table = np.random.default_rng(3).random((de_axis.size, dr_axis.size)).astype(np.float32)
    bent = de_axis.copy()
    bent[5] = 0.5 * (de_axis[5] + de_axis[6])                         # between two fine nodes
    path = save(tmp_path / "l.npz", {"de_axis": bent, "dr_axis": dr_axis, "p_los": table},
                {"schema": 1, "kind": "lut", "axis_transform": "log1p", "fine_grid": [13, 17]})
    refuse(path, "not nodes of a 13-node grid uniform in the log1p coordinate")
    ok = save(tmp_path / "k.npz", {"de_axis": de_axis[[0, 2, 3, 7, 12]], "dr_axis": dr_axis,
                                   "p_los": table[[0, 2, 3, 7, 12]]},
              {"schema": 1, "kind": "lut", "axis_transform": "log1p", "fine_grid": [13, 17]})
    assert Classifier.load(ok).stored.shape == (5, 17)
    refuse(save(tmp_path / "n.npz", {"de_axis": de_axis, "dr_axis": dr_axis, "p_los": table},
                {"schema": 1, "kind": "lut", "axis_transform": "log1p", "fine_grid": [13, "x"]}),
           "meta fine_grid")
