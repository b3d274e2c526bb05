"""The dependency-free Java classifier reader agrees with numpy on 1,000 inputs.

Writes small model.npz / lut.npz files by the schema in docs/FORMATS.md (random weights, a
log1p input transform, a LUT with log1p axes; stored and DEFLATE zips; float16 weights; a
uint16 LUT as the exporter writes it), and reads the shipped LUT too;
compiles ``android_stub/java`` with ``javac`` and compares the Java p_LOS with an independent
numpy forward pass and, where it exists, with ``deeplocnet.runtime.Classifier``.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest

JAVA_SRC = Path(__file__).resolve().parents[1] / "android_stub" / "java"
MAIN = "org.deeplocnet.classifier.LosClassifier"
LAYERS = [2, 16, 8, 2]
OFFSET, SCALE = [1.5, 1.7], [0.9, 1.1]

pytestmark = pytest.mark.skipif(
    shutil.which("javac") is None or shutil.which("java") is None,
    reason="no JDK on PATH (javac/java); the Java reader cannot be compiled here",
)


def _mlp_arrays(rng: np.random.Generator, dtype: type) -> dict[str, Any]:
    arrays: dict[str, Any] = {}
    for i, (a, b) in enumerate(zip(LAYERS[:-1], LAYERS[1:], strict=True)):
        arrays[f"W{i}"] = rng.normal(0.0, 2.5 / np.sqrt(a), (a, b)).astype(dtype)
        arrays[f"b{i}"] = rng.normal(0.0, 0.3, b).astype(dtype)
    # centre the output so the test inputs land on both sides of p_LOS = 0.5
    p = _forward(arrays, *_inputs())
    last = len(LAYERS) - 2
    arrays[f"b{last}"][0] -= np.median(np.log(p / (1.0 - p)))
    n_params = sum(v.size for v in arrays.values())
    meta = {
        "schema": 1, "kind": "mlp", "arch": "tiny", "layers": LAYERS, "parameters": n_params,
        "units": "m", "input_transform": "log1p", "input_offset": OFFSET, "input_scale": SCALE,
        "temperature": 1.0, "training_data": {"description": "random test weights", "sha256": ""},
        "metrics": {}, "version": "test", "note": "quotes \" and unicode \u00e9 survive",
    }
    arrays["meta"] = np.array(json.dumps(meta))
    return arrays


def _forward(arrays: dict[str, Any], de: np.ndarray, dr: np.ndarray) -> np.ndarray:
    """Independent float64 reference of the MLP in docs/FORMATS.md."""
    x = np.log1p(np.maximum(np.stack([de, dr], axis=1), 0.0))
    h = (x - np.asarray(OFFSET)) / np.asarray(SCALE)
    n = len(LAYERS) - 1
    for i in range(n):
        h = h @ arrays[f"W{i}"].astype(np.float64) + arrays[f"b{i}"].astype(np.float64)
        if i < n - 1:
            h = np.maximum(h, 0.0)
    z = h - h.max(axis=1, keepdims=True)
    e = np.exp(z)
    p: np.ndarray = e[:, 0] / e.sum(axis=1)
    return p


def _lut_arrays(mlp: dict[str, Any], n_de: int = 41, n_dr: int = 57) -> dict[str, Any]:
    de_axis = np.expm1(np.linspace(0.0, np.log1p(30.0), n_de))
    dr_axis = np.expm1(np.linspace(0.0, np.log1p(45.0), n_dr))
    g_de, g_dr = np.meshgrid(de_axis, dr_axis, indexing="ij")
    p = _forward(mlp, g_de.ravel(), g_dr.ravel()).reshape(n_de, n_dr).astype(np.float32)
    meta = {"schema": 1, "kind": "lut", "axis_transform": "log1p", "max_error": 0.0,
            "source": json.loads(str(mlp["meta"]))}
    return {"de_axis": de_axis, "dr_axis": dr_axis, "p_los": p, "meta": np.array(json.dumps(meta))}


def _lut_reference(lut: dict[str, Any], de: np.ndarray, dr: np.ndarray) -> np.ndarray:
    """Bilinear interpolation in log1p coordinates, clamped, written independently."""
    def coord(d: np.ndarray, axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = np.log1p(axis)
        u = np.interp(np.log1p(np.maximum(d, 0.0)), t, np.arange(axis.size, dtype=np.float64))
        i = np.minimum(np.floor(u).astype(int), axis.size - 2)
        return i, u - i
    i, fu = coord(de, lut["de_axis"])
    j, fv = coord(dr, lut["dr_axis"])
    t = lut["p_los"].astype(np.float64)
    lo = t[i, j] + fv * (t[i, j + 1] - t[i, j])
    hi = t[i + 1, j] + fv * (t[i + 1, j + 1] - t[i + 1, j])
    out: np.ndarray = lo + fu * (hi - lo)
    return out


@pytest.fixture(scope="module")
def java_classes(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("javac")
    sources = sorted(str(p) for p in JAVA_SRC.rglob("*.java"))
    subprocess.run(["javac", "-d", str(out), *sources], check=True, capture_output=True, text=True)
    return out


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    d = tmp_path_factory.mktemp("models")
    rng = np.random.default_rng(8)
    mlp = _mlp_arrays(rng, np.float32)
    mlp16 = {k: (v.astype(np.float16) if k != "meta" else v) for k, v in mlp.items()}
    lut = _lut_arrays(mlp)
    np.savez(d / "model.npz", **mlp)
    np.savez_compressed(d / "model_deflate.npz", **mlp)
    np.savez(d / "model_fp16.npz", **mlp16)
    np.savez(d / "lut.npz", **lut)
    np.savez_compressed(d / "lut_deflate.npz", **lut)
    lut_u2 = {**lut, "p_los": np.rint(lut["p_los"].astype(np.float64) * 65535).astype(np.uint16)}
    np.savez_compressed(d / "lut_u2.npz", **lut_u2)
    # thinned axes (docs/FORMATS.md, meta fine_grid): nodes of the uniform 41 x 57 grid, cells
    # of 1 to 16 fine cells, as export.lut.thin_grid writes them
    i_de = np.array([0, 1, 2, 4, 7, 11, 16, 24, 32, 40])
    i_dr = np.array([0, 2, 3, 5, 9, 14, 20, 28, 40, 56])
    thin_meta = {**json.loads(str(lut["meta"])), "fine_grid": [41, 57]}
    lut_thin = {"de_axis": lut["de_axis"][i_de], "dr_axis": lut["dr_axis"][i_dr],
                "p_los": lut_u2["p_los"][np.ix_(i_de, i_dr)], "meta": np.array(json.dumps(thin_meta))}
    np.savez_compressed(d / "lut_thin.npz", **lut_thin)
    return {"dir": d, "mlp": mlp, "mlp16": mlp16, "lut": lut, "lut_u2": lut_u2, "lut_thin": lut_thin}


def _inputs(n: int = 1000) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(1000)
    # mostly inside the grid, some beyond it (clamping) and a few negatives (clamped to 0);
    # float32-representable so Java and numpy see the very same numbers
    de = rng.uniform(-1.0, 40.0, n).astype(np.float32).astype(np.float64)
    dr = rng.uniform(-1.0, 60.0, n).astype(np.float32).astype(np.float64)
    de[:5] = [0.0, 30.0, 45.0, 1e-3, 29.999]
    dr[:5] = [0.0, 45.0, 0.5, 80.0, 44.999]
    return de, dr


def _run_java(classes: Path, paths: list[Path], de: np.ndarray, dr: np.ndarray,
              stream: bool = False) -> np.ndarray:
    stdin = "\n".join(f"{a!r} {b!r}" for a, b in zip(de.tolist(), dr.tolist(), strict=True))
    cmd = ["java", "-cp", str(classes), MAIN, *(["--stream"] if stream else []), *map(str, paths)]
    res = subprocess.run(cmd, input=stdin, capture_output=True, text=True, check=True)
    return np.loadtxt(res.stdout.splitlines(), ndmin=2)


NAMES = ["model.npz", "model_deflate.npz", "model_fp16.npz", "lut.npz", "lut_deflate.npz", "lut_u2.npz",
         "lut_thin.npz"]


@pytest.fixture(scope="module")
def java_out(java_classes: Path, files: dict[str, Any]) -> dict[str, np.ndarray]:
    de, dr = _inputs()
    out = _run_java(java_classes, [files["dir"] / n for n in NAMES], de, dr)
    assert out.shape == (de.size, len(NAMES))
    return {n: out[:, k] for k, n in enumerate(NAMES)}


def test_java_matches_numpy_reference(files: dict[str, Any],
                                      java_out: dict[str, np.ndarray]) -> None:
    de, dr = _inputs()
    ref = _forward(files["mlp"], de, dr)
    assert ref.min() < 0.2 and ref.max() > 0.8, "test weights should span both classes"
    np.testing.assert_allclose(java_out["model.npz"], ref, atol=1e-5, rtol=0)
    np.testing.assert_allclose(java_out["model_deflate.npz"], ref, atol=1e-5, rtol=0)
    np.testing.assert_allclose(java_out["model_fp16.npz"], _forward(files["mlp16"], de, dr),
                               atol=1e-5, rtol=0)
    lut_ref = _lut_reference(files["lut"], de, dr)
    np.testing.assert_allclose(java_out["lut.npz"], lut_ref, atol=1e-5, rtol=0)
    np.testing.assert_allclose(java_out["lut_deflate.npz"], lut_ref, atol=1e-5, rtol=0)
    u2 = files["lut_u2"]
    u2_ref = _lut_reference({**u2, "p_los": u2["p_los"] / 65535.0}, de, dr)
    np.testing.assert_allclose(java_out["lut_u2.npz"], u2_ref, atol=1e-9, rtol=0)
    np.testing.assert_allclose(java_out["lut_u2.npz"], lut_ref, atol=0.5 / 65535 + 1e-9, rtol=0)
    thin = files["lut_thin"]
    thin_ref = _lut_reference({**thin, "p_los": thin["p_los"] / 65535.0}, de, dr)
    np.testing.assert_allclose(java_out["lut_thin.npz"], thin_ref, atol=1e-9, rtol=0)
    assert np.abs(thin_ref - u2_ref).max() > 1e-3       # thinning changed the function: not a no-op


def test_java_matches_runtime_classifier(files: dict[str, Any],
                                         java_out: dict[str, np.ndarray]) -> None:
    import deeplocnet.runtime as runtime
    if not hasattr(runtime, "Classifier"):
        pytest.skip("deeplocnet.runtime.Classifier has not landed yet")
    de, dr = _inputs()
    for name in NAMES:
        clf = runtime.Classifier.load(files["dir"] / name)
        p = clf.predict_proba(de, dr)[:, 0].astype(np.float64)
        np.testing.assert_allclose(java_out[name], p, atol=1e-5, rtol=0, err_msg=name)


def test_stream_path_reads_the_same(java_classes: Path, files: dict[str, Any],
                                    java_out: dict[str, np.ndarray]) -> None:
    de, dr = (a[:50] for a in _inputs())
    paths = [files["dir"] / n for n in ("model_deflate.npz", "lut.npz")]
    out = _run_java(java_classes, paths, de, dr, stream=True)
    np.testing.assert_allclose(out[:, 0], java_out["model_deflate.npz"][:50], atol=1e-12)
    np.testing.assert_allclose(out[:, 1], java_out["lut.npz"][:50], atol=1e-12)


def test_java_refuses_a_foreign_file(java_classes: Path, tmp_path: Path) -> None:
    bad = tmp_path / "bad.npz"
    np.savez(bad, x=np.zeros(3))
    res = subprocess.run(["java", "-cp", str(java_classes), MAIN, str(bad)], input="1 1\n",
                         capture_output=True, text=True)
    assert res.returncode != 0
    assert "meta" in res.stderr
    de_axis = np.linspace(0.0, 10.0, 3)
    meta = np.array(json.dumps({"schema": 1, "kind": "lut", "axis_transform": "none"}))
    np.savez(bad, de_axis=de_axis, dr_axis=de_axis, p_los=np.zeros((3, 3), np.int32), meta=meta)
    res = subprocess.run(["java", "-cp", str(java_classes), MAIN, str(bad)], input="1 1\n",
                         capture_output=True, text=True)
    assert res.returncode != 0 and "<i4" in res.stderr


def test_java_reads_the_exporters_files(java_classes: Path, files: dict[str, Any],
                                        tmp_path: Path) -> None:
    """Files written by ``deeplocnet.export`` (not by this test) read the same in Java."""
    import deeplocnet.runtime as runtime
    from deeplocnet.export import lut, npz
    model_path, fp16_path, lut_path = (tmp_path / n for n in ("m.npz", "m16.npz", "l.npz"))
    npz.write_model_npz(files["dir"] / "model.npz", model_path, fp16_path=fp16_path,
                        compressed=True)
    lut.write_lut(model_path, lut_path, grid=65, strict=False)
    de, dr = _inputs()
    dr = dr * 10.0  # the exporter's LUT spans dr up to 1 km
    paths = [model_path, fp16_path, lut_path]
    out = _run_java(java_classes, paths, de, dr)
    for k, path in enumerate(paths):
        p = runtime.Classifier.load(path).predict_proba(de, dr)[:, 0].astype(np.float64)
        np.testing.assert_allclose(out[:, k], p, atol=1e-5, rtol=0, err_msg=path.name)


def test_java_matches_runtime_on_the_shipped_lut(java_classes: Path) -> None:
    """The shipped default_lut.npz (uint16, compressed) reads the same in Java as in the runtime."""
    import deeplocnet.runtime as runtime
    path = Path(runtime.__file__).parent / "models" / "default_lut.npz"
    if not path.is_file():
        pytest.skip(f"no default LUT shipped ({path})")
    rng = np.random.default_rng(12)
    de = np.concatenate([rng.uniform(0, 65, 1500), np.expm1(rng.uniform(0, np.log1p(60), 1500))])
    dr = np.concatenate([rng.uniform(0, 1100, 1500), np.expm1(rng.uniform(0, np.log1p(1000), 1500))])
    de, dr = (a.astype(np.float32).astype(np.float64) for a in (de, dr))
    out = _run_java(java_classes, [path], de, dr)[:, 0]
    p = runtime.Classifier.load(path).predict_proba(de, dr)[:, 0].astype(np.float64)
    np.testing.assert_allclose(out, p, atol=1e-5, rtol=0)
