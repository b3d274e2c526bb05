"""Hostile and odd model files (issue 18).

Runtime (runtime/classifier.py): meta JSON nested 100,000 deep gave RecursionError; a
767 KB LUT compression bomb cost 1.5 GiB and 32 s before refusal (the declared sizes are
now checked before anything is decompressed); finite weights that overflow float32 loaded
and gave NaN everywhere (an MLP is now probed on a small (de, dr) grid at load).
export-model (export/source.py): a bare .npy and a 0-d W0 exited 3; text, gzip and JSON
files were called "pickled"; complex and int weights were accepted (the runtime then
refused the file): each is now one line, exit 2. It reads a model.npz with the runtime's
reader (runtime/_npz.py), so a compression bomb is refused there before decompressing too.
"""

from __future__ import annotations

import gzip
import io
import json
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from deeplocnet.export import cli, source, write_model_npz
from deeplocnet.export.testing import random_checkpoint
from deeplocnet.runtime import classifier as rc
from deeplocnet.runtime.classifier import Classifier

LAYERS = [2, 8, 2]


def good_npz(tmp: Path) -> Path:
    path = tmp / "model.npz"
    write_model_npz(random_checkpoint(LAYERS, seed=3), path)
    return path


def rewrite(src: Path, dst: Path, **changes: object) -> Path:
    with np.load(src, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    arrays.update(changes)
    np.savez(dst, **arrays)
    return dst


def test_deeply_nested_meta_is_a_value_error(tmp_path: Path) -> None:
    path = rewrite(good_npz(tmp_path), tmp_path / "deep.npz", meta=np.array("[" * 100_000 + "]" * 100_000))
    with pytest.raises(ValueError, match="nests too deep"):
        Classifier.load(path)


def write_bomb(path: Path, limit: int, names: tuple[str, str]) -> Path:
    """Two zero-filled entries declaring more than ``limit`` bytes together; small on disk."""
    n = limit // 2 + 4096
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "|u1", "fortran_order": False, "shape": (n,)})
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name in names:
            with zf.open(name, "w", force_zip64=True) as fh:
                fh.write(header.getvalue())
                chunk = bytes(1 << 20)
                for _ in range(n // len(chunk) + 1):
                    fh.write(chunk)
    assert path.stat().st_size < 1 << 20
    return path


def test_compression_bomb_refused_before_decompressing(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """The limit lowered to 8 MiB so the bomb is quick to build; the check is the same."""
    monkeypatch.setattr(rc, "MAX_UNCOMPRESSED_BYTES", 8 << 20)
    path = write_bomb(tmp_path / "bomb.npz", rc.MAX_UNCOMPRESSED_BYTES, ("p_los.npy", "de_axis.npy"))
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match="declare .* bytes uncompressed"):
        Classifier.load(path)
    assert time.perf_counter() - t0 < 0.5                  # nothing decompressed


def test_export_model_refuses_a_compression_bomb(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    """export-model reads a model.npz with the runtime's reader: the same size check first."""
    monkeypatch.setattr(source, "MAX_UNCOMPRESSED_BYTES", 8 << 20)
    path = write_bomb(tmp_path / "bomb.npz", 8 << 20, ("W0.npy", "meta.npy"))
    out = tmp_path / "out"
    code, err = export(capsys, path, out)
    assert code == 2 and len(err.splitlines()) == 1, (code, err)
    assert "bomb.npz" in err and "bytes uncompressed" in err, err
    assert not out.exists() or list(out.iterdir()) == []


def test_overflowing_weights_refused_at_load(tmp_path: Path) -> None:
    src = good_npz(tmp_path)
    with np.load(src, allow_pickle=False) as z:
        w0 = z["W0"] * np.float32(1e30)                     # finite, but h @ W1 overflows
        w1 = z["W1"] * np.float32(1e30)
    path = rewrite(src, tmp_path / "big.npz", W0=w0, W1=w1)
    with pytest.raises(ValueError, match="overflow"):
        Classifier.load(path)
    Classifier.load(src)                                    # the good one still loads


def export(capsys: pytest.CaptureFixture[str], path: Path, out: Path) -> tuple[int, str]:
    code = cli.main(["--checkpoint", str(path), "--out", str(out), "--formats", "npz"])
    err = capsys.readouterr().err.strip()
    return code, err


@pytest.mark.parametrize("kind", ["npy", "npy_named_npz", "text", "gzip", "json", "W0_0d", "complex", "int",
                                  "deep_meta"])
def test_export_model_refuses_with_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                            kind: str) -> None:
    src = good_npz(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    if kind in ("npy", "npy_named_npz"):
        path = tmp_path / ("w.npy" if kind == "npy" else "w.npz")
        with open(path, "wb") as fh:
            np.save(fh, np.ones((2, 8), np.float32))
        words = "bare .npy"
    elif kind == "text":
        path = tmp_path / "model.pt"
        path.write_text("hello, not a model\n")
        words = "text"
    elif kind == "gzip":
        path = tmp_path / "model.pt.gz"
        path.write_bytes(gzip.compress(src.read_bytes()))
        words = "gzip"
    elif kind == "json":
        path = tmp_path / "model.json"
        path.write_text(json.dumps({"layers": LAYERS}))
        words = "JSON"
    elif kind == "deep_meta":
        path = rewrite(src, tmp_path / "deep.npz", meta=np.array("[" * 100_000 + "]" * 100_000))
        words = "nests too deep"
    elif kind == "W0_0d":
        path = rewrite(src, tmp_path / "zero.npz", W0=np.float32(1.0))
        words = "W0 has shape"
    else:
        with np.load(src, allow_pickle=False) as z:
            w0 = z["W0"].astype(np.complex64) if kind == "complex" else z["W0"].astype(np.int32)
        path = rewrite(src, tmp_path / f"{kind}.npz", W0=w0)
        words = "must be floating point"
    code, err = export(capsys, path, out)
    assert code == 2, (code, err)
    assert len(err.splitlines()) == 1 and words in err and "pickled" not in err, err
    assert list(out.iterdir()) == []
