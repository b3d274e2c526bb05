"""``export-model`` refuses what its writers got wrong: exit 1, a FAIL row, nothing written.

The writers are replaced (monkeypatch) by ones that write a bad file of the kind
tests/test_export_parity_bad_files.py hands the checks directly; here the whole command
must turn that file down, leave no file under a final name and say which check failed.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import onnx
import pytest
import torch
from onnx import numpy_helper

from deeplocnet.export import cli, onnx_export
from deeplocnet.export import lut as lutmod
from deeplocnet.export import npz as npzmod
from deeplocnet.export.testing import random_checkpoint

LAYERS = [2, 12, 6, 2]


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("ckpt") / "model.pt"
    torch.save(random_checkpoint(LAYERS, seed=11, sharpness=2.0), path)
    return path


def _merge_meta(path: str | Path, **changes: Any) -> None:
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays["meta"]))
    meta.update(changes)
    arrays["meta"] = np.array(json.dumps(meta))
    with open(path, "wb") as f:
        np.savez_compressed(f, **arrays)


def _export(capsys: pytest.CaptureFixture[str], checkpoint: Path, out: Path, *extra: str
            ) -> tuple[int, dict[str, Any]]:
    code = cli.main(["--checkpoint", str(checkpoint), "--out", str(out), "--json", *extra])
    return code, json.loads(capsys.readouterr().out)


def _failed(report: dict[str, Any]) -> list[tuple[str, str]]:
    return [(r["file"], r["check"]) for r in report["files"] if not r["ok"]]


def test_a_lut_whose_stated_error_is_false(checkpoint: Path, tmp_path: Path, monkeypatch: Any,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    real = lutmod.write_lut

    def lying(model: Any, path: Any, **kw: Any) -> dict[str, Any]:
        meta = real(model, path, **kw)
        _merge_meta(path, max_error=1e-6)
        return meta

    monkeypatch.setattr(lutmod, "write_lut", lying)
    code, report = _export(capsys, checkpoint, tmp_path / "o", "--formats", "lut")
    assert code == 1 and _failed(report) == [("lut.npz", "lut vs network")]
    assert "false" in report["files"][0]["note"]
    assert not (tmp_path / "o" / "lut.npz").exists()


def test_a_lut_that_states_a_looser_tolerance_than_asked(checkpoint: Path, tmp_path: Path,
                                                         monkeypatch: Any,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    """A 9 x 9 table, honest about its error and about a tolerance of 0.5, asked for 2e-3."""
    real = lutmod.write_lut

    def coarse(model: Any, path: Any, **kw: Any) -> dict[str, Any]:
        return real(model, path, **{**kw, "grid": 9, "tolerance": 0.5})

    monkeypatch.setattr(lutmod, "write_lut", coarse)
    code, report = _export(capsys, checkpoint, tmp_path / "o", "--formats", "lut", "--lut-tol", "2e-3")
    assert code == 1 and _failed(report) == [("lut.npz", "lut vs network")]
    assert report["files"][0]["bound"] == 2e-3
    assert not (tmp_path / "o").exists() or list((tmp_path / "o").iterdir()) == []


def test_an_npz_the_runtime_refuses(checkpoint: Path, tmp_path: Path, monkeypatch: Any,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    real = npzmod.write_model_npz

    def float_count(model: Any, path: Any, **kw: Any) -> dict[str, Any]:
        meta = real(model, path, **kw)
        _merge_meta(path, parameters=float(meta["parameters"]))   # 140.0: the runtime wants an int
        return meta

    monkeypatch.setattr(npzmod, "write_model_npz", float_count)
    code, report = _export(capsys, checkpoint, tmp_path / "o", "--formats", "npz")
    assert code == 1 and ("model.npz", "numpy vs torch") in _failed(report)
    assert not (tmp_path / "o" / "model.npz").exists()


def test_an_onnx_that_differs_from_torch(checkpoint: Path, tmp_path: Path, monkeypatch: Any,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    real = onnx_export.write_onnx

    def nudged(model: Any, path: Any, **kw: Any) -> dict[str, Any]:
        meta = real(model, path, **kw)
        proto = onnx.load(path)
        last = [n for n in proto.graph.node if n.op_type == "Gemm"][-1].input[2]
        for init in proto.graph.initializer:
            if init.name == last:
                b = numpy_helper.to_array(init) + np.array([1e-3, -1e-3], dtype=np.float32)
                init.CopyFrom(numpy_helper.from_array(b, last))
        onnx.save_model(proto, path)
        return meta

    monkeypatch.setattr(onnx_export, "write_onnx", nudged)
    code, report = _export(capsys, checkpoint, tmp_path / "o", "--formats", "onnx")
    assert code == 1 and _failed(report) == [("model.onnx", "onnxruntime vs torch")]
    row = report["files"][0]
    assert 1e-5 < row["max_error"] < 1e-3
    assert not (tmp_path / "o" / "model.onnx").exists()
