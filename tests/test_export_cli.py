"""``export-model`` end to end: the files, the table, --json, and every bad input
(one line, non-zero exit, nothing left that looks like a valid file)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from deeplocnet.export import cli, parity, source, write_model_npz
from deeplocnet.export.testing import random_checkpoint
from deeplocnet.runtime.classifier import Classifier

LAYERS = [2, 12, 6, 2]


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("ckpt") / "model.pt"
    torch.save(random_checkpoint(LAYERS, seed=11, sharpness=2.0), path)
    return path


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    code = cli.main(list(argv))
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def _error_line(err: str) -> str:
    lines = [ln for ln in err.strip().splitlines() if ln]
    assert len(lines) == 1, err  # one line, no traceback
    assert lines[0].startswith("export-model: error: ")
    return lines[0]


def test_full_export_json_and_files(checkpoint: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "phone"
    code, stdout, stderr = _run(capsys, "--checkpoint", str(checkpoint), "--out", str(out),
                                "--formats", "onnx,npz", "--fp16", "--int8", "--ort", "--json")
    assert code == 0, stderr
    report = json.loads(stdout)
    assert report["ok"] and report["parameters"] == 2 * 12 + 12 + 12 * 6 + 6 + 6 * 2 + 2
    names = sorted(p.name for p in out.iterdir())
    assert names == ["model.npz", "model.onnx", "model.ort", "model_fp16.npz",
                     "model_int8.onnx", "model_int8.ort"]
    rows = {(r["file"], r["check"]): r for r in report["files"]}
    assert rows[("model.onnx", "onnxruntime vs torch")]["max_error"] <= 1e-5
    assert rows[("model.npz", "numpy vs torch")]["max_error"] <= 1e-5
    assert rows[("model.ort", "ort vs torch")]["max_error"] <= 1e-5
    assert all(r["bytes"] == (out / r["file"]).stat().st_size for r in report["files"])
    assert 0 <= report["int8"]["flipped"] < 0.05 and report["int8"]["max_abs_dp"] < 0.2
    assert "file" in stderr and "all checks passed" in stderr  # the table goes to stderr


def test_round_trip_through_the_runtime(checkpoint: Path, tmp_path: Path, capsys) -> None:
    code, stdout, _ = _run(capsys, "--checkpoint", str(checkpoint), "--out", str(tmp_path),
                           "--formats", "npz,lut")
    assert code == 0 and "model.npz" in stdout and "max error" in stdout and "lut.npz" in stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == ["lut.npz", "model.npz"]
    model = source.load_source(checkpoint)
    x = parity.domain_inputs(n=20_000, seed=3)
    ref = parity.reference_probs(model, x)
    mlp = Classifier.load(tmp_path / "model.npz").predict_proba(x[:, 0], x[:, 1])
    table = Classifier.load(tmp_path / "lut.npz").predict_proba(x[:, 0], x[:, 1])
    assert np.abs(mlp - ref).max() <= 1e-5
    assert np.abs(table - ref).max() <= 2e-3
    # and the .npz itself is a valid source: re-export it
    again = tmp_path / "again"
    code, _, _ = _run(capsys, "--checkpoint", str(tmp_path / "model.npz"), "--out", str(again),
                      "--formats", "npz")
    assert code == 0
    with np.load(again / "model.npz") as a, np.load(tmp_path / "model.npz") as b:
        for k in ("W0", "W1", "W2", "b0", "b1", "b2"):
            np.testing.assert_array_equal(a[k], b[k])


def _pairs(path: Path, n: int = 3000) -> Path:
    from deeplocnet.sim.dataset import LabelledPairs, save_pairs

    rng = np.random.default_rng(0)
    de = rng.uniform(0.5, 30, n)
    los = rng.random(n) < 0.5
    dr = de * np.where(los, 1.0, rng.uniform(1.5, 6.0, n)) * rng.lognormal(0, 0.2, n)
    nan3 = np.full((n, 3), np.nan)
    save_pairs(path, LabelledPairs(de=de, dr=dr, los=los, rssi_dbm=np.zeros(n),
                                   layout=np.array(["synthetic"] * n), rx=nan3, ap=nan3,
                                   ap_index=np.zeros(n, dtype=np.int64)))
    return path


def test_accuracy_change_on_labelled_pairs(checkpoint: Path, tmp_path: Path, capsys) -> None:
    data = _pairs(tmp_path / "pairs.npz")
    code, stdout, _ = _run(capsys, "--checkpoint", str(checkpoint), "--out", str(tmp_path / "o"),
                           "--formats", "onnx,npz", "--int8", "--fp16", "--data", str(data),
                           "--json")
    assert code == 0
    acc = json.loads(stdout)["accuracy"]
    assert set(acc) == {"torch", "model.npz", "model.onnx", "model_int8.onnx", "model_fp16.npz"}
    assert acc["torch"]["pairs"] == 3000 and 0.0 <= acc["torch"]["accuracy"] <= 1.0
    assert acc["model.npz"]["change"] == 0.0 and acc["model.onnx"]["change"] == 0.0
    assert abs(acc["model_int8.onnx"]["change"]) < 0.05


def test_default_model_missing_says_so(tmp_path: Path, capsys, monkeypatch) -> None:
    monkeypatch.setattr(source, "default_model_path", lambda: tmp_path / "nope" / "default_model.npz")
    code, _, err = _run(capsys, "--out", str(tmp_path / "o"))
    assert code == 2 and "no default model is shipped yet" in _error_line(err)


def test_default_model_is_used_when_present(tmp_path: Path, capsys, monkeypatch) -> None:
    shipped = tmp_path / "default_model.npz"
    write_model_npz(random_checkpoint(LAYERS, seed=2), shipped)
    monkeypatch.setattr(source, "default_model_path", lambda: shipped)
    code, out, _ = _run(capsys, "--out", str(tmp_path / "o"), "--formats", "npz")
    assert code == 0 and str(shipped) in out


def _bad_files(tmp: Path, good: Path) -> dict[str, Path]:
    truncated = tmp / "truncated.pt"
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    foreign_dict = tmp / "foreign.pt"
    torch.save({"model": "resnet", "epoch": 3}, foreign_dict)
    tensor = tmp / "tensor.pt"
    torch.save(torch.zeros(4), tensor)
    text = tmp / "notes.pt"
    text.write_text("not a checkpoint\n")
    npz = tmp / "foreign.npz"
    np.savez(npz, x=np.zeros(3))
    cut_npz = tmp / "cut.npz"
    write_model_npz(random_checkpoint(LAYERS), tmp / "whole.npz")
    cut_npz.write_bytes((tmp / "whole.npz").read_bytes()[:200])
    return {"missing": tmp / "absent.pt", "truncated": truncated, "foreign dict": foreign_dict,
            "tensor": tensor, "text": text, "foreign npz": npz, "truncated npz": cut_npz}


@pytest.mark.parametrize("kind", ["missing", "truncated", "foreign dict", "tensor", "text",
                                  "foreign npz", "truncated npz"])
def test_bad_checkpoints(kind: str, checkpoint: Path, tmp_path: Path, capsys) -> None:
    bad = _bad_files(tmp_path, checkpoint)[kind]
    out = tmp_path / "out"
    code, stdout, err = _run(capsys, "--checkpoint", str(bad), "--out", str(out))
    line = _error_line(err)
    assert code == 2 and str(bad) in line and stdout == ""
    assert not out.exists()


def test_unknown_format_names_it(checkpoint: Path, tmp_path: Path, capsys) -> None:
    code, _, err = _run(capsys, "--checkpoint", str(checkpoint), "--out", str(tmp_path / "o"),
                        "--formats", "onnx,tflite")
    assert code == 2 and "'tflite'" in _error_line(err)
    assert not (tmp_path / "o").exists()


def _obey_file_modes() -> None:
    """``preexec_fn``: drop CAP_DAC_OVERRIDE and CAP_DAC_READ_SEARCH from the bounding set, so
    the exec'd child obeys file modes even as root (Linux; the CI runner is not root anyway)."""
    import ctypes

    libc = ctypes.CDLL(None, use_errno=True)
    for cap in (1, 2):  # CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH (linux/capability.h)
        if libc.prctl(24, cap, 0, 0, 0) != 0:  # PR_CAPBSET_DROP
            raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP) refused")


@pytest.mark.parametrize("how", ["under a file", "is a file", "read-only"])
def test_unwritable_out_dir(how: str, checkpoint: Path, tmp_path: Path, capsys) -> None:
    blocker = tmp_path / "blocker"
    blocker.write_text("x")
    if how == "under a file":
        out = blocker / "sub"
    elif how == "is a file":
        out = blocker
    else:
        out = tmp_path / "ro"
        out.mkdir()
        out.chmod(0o500)
        if os.geteuid() == 0:   # root writes anywhere: run the command without that privilege
            argv = [sys.executable, "-m", "deeplocnet.export.cli", "--checkpoint", str(checkpoint),
                    "--out", str(out)]
            try:
                proc = subprocess.run(argv, capture_output=True, text=True, timeout=300,
                                      preexec_fn=_obey_file_modes, check=False)
            except subprocess.SubprocessError as exc:   # no CAP_SETPCAP in this container
                pytest.skip(f"cannot drop root's file-mode override here: {exc}")
            assert proc.returncode == 2 and proc.stdout == "", proc.stderr
            line = _error_line(proc.stderr)
            assert "--out" in line and str(out) in line and "ermission denied" in line
            assert list(out.iterdir()) == []
            return
    code, _, err = _run(capsys, "--checkpoint", str(checkpoint), "--out", str(out))
    assert code == 2 and "--out" in _error_line(err) and str(out) in err


def test_failed_check_leaves_no_files(checkpoint: Path, tmp_path: Path, capsys) -> None:
    (tmp_path / "model.npz").write_bytes(b"old")  # a previous file is not replaced either
    code, stdout, _ = _run(capsys, "--checkpoint", str(checkpoint), "--out", str(tmp_path),
                           "--formats", "npz,lut", "--lut-grid", "3", "--lut-tol", "1e-6")
    assert code == 1 and "FAIL" in stdout and "no files written" in stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.npz"]
    assert (tmp_path / "model.npz").read_bytes() == b"old"


def test_console_script_one_line_error(tmp_path: Path) -> None:
    exe = Path(sys.executable).with_name("export-model")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "deeplocnet.export.cli"]
    proc = subprocess.run(cmd + ["--checkpoint", str(tmp_path / "x.pt"), "--out",
                                 str(tmp_path / "o")], capture_output=True, text=True, check=False)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.strip() == f"export-model: error: {tmp_path / 'x.pt'}: no such file"


def test_without_torch_one_line_names_the_extra(tmp_path: Path, capsys, monkeypatch) -> None:
    real = cli.importlib.util.find_spec
    monkeypatch.setattr(cli.importlib.util, "find_spec", lambda name: None if name == "torch" else real(name))
    code, stdout, err = _run(capsys, "--out", str(tmp_path / "o"))
    line = _error_line(err)
    assert code == 2 and stdout == "" and 'pip install "deeplocnet[export]"' in line and "torch" in line
    assert not (tmp_path / "o").exists()


def test_the_shipped_table_is_reused_only_when_it_is_this_exports_table(checkpoint: Path) -> None:
    shipped = source.default_model_path()
    model = source.load_source(shipped)

    def args(*extra: str):
        return cli.build_parser().parse_args(["--out", "x", *extra])

    assert cli.shipped_lut(model, str(shipped), args()) == shipped.with_name("default_lut.npz")
    assert cli.shipped_lut(model, str(shipped), args("--lut-rebuild")) is None
    assert cli.shipped_lut(model, str(shipped), args("--lut-tol", "1e-3")) is None
    assert cli.shipped_lut(model, str(shipped), args("--de-max", "30")) is None
    assert cli.shipped_lut(model, str(shipped), args("--lut-grid", "257")) is None
    other = source.load_source(checkpoint)
    assert cli.shipped_lut(other, str(checkpoint), args()) is None


def test_old_out_dir_spelling_still_works_with_a_note(capsys) -> None:
    args = cli.build_parser().parse_args(["--out-dir", "phone"])
    assert args.out == "phone"
    assert "--out-dir is deprecated" in capsys.readouterr().err
    assert "--out-dir" not in cli.build_parser().format_help()
