"""The bridge's ``model`` option is confined to its models folder (issue 18): it opened
any path, and its error told an existing file from a missing one."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from deeplocnet.android_stub.bridge import Bridge, default_model_dir


def lut(path: Path) -> Path:
    axis = np.expm1(np.linspace(0.0, np.log1p(100.0), 9))
    g_de, g_dr = np.meshgrid(axis, axis, indexing="ij")
    p = (1.0 / (1.0 + np.exp(np.abs(g_dr - g_de) - 5.0))).astype(np.float32)
    meta = {"schema": 1, "kind": "lut", "axis_transform": "log1p", "max_error": 0.0, "source": {}}
    np.savez(path, de_axis=axis, dr_axis=axis, p_los=p, meta=np.array(json.dumps(meta)))
    return path


def config(model: str) -> str:
    return json.dumps({"type": "config", "mode": "sc", "model": model, "n_particles": 50, "seed": 0,
                       "aps": [{"bssid": "a", "x": 0, "y": 0}, {"bssid": "b", "x": 8, "y": 0}]})


def answer(b: Bridge, model: str) -> dict:
    return json.loads(b.handle(config(model)) or "")


def test_inside_the_folder_loads(tmp_path: Path) -> None:
    models = tmp_path / "models"
    models.mkdir()
    lut(models / "l.npz")
    b = Bridge(model_dir=models)
    assert answer(b, "l.npz")["ok"] == "config"
    assert answer(b, str(models / "l.npz"))["ok"] == "config"     # an absolute path inside


def test_outside_is_refused_like_missing(tmp_path: Path) -> None:
    models = tmp_path / "models"
    models.mkdir()
    outside = lut(tmp_path / "outside.npz")                       # a real, loadable model file
    os.symlink(outside, models / "link.npz")
    b = Bridge(model_dir=models)
    refusals = {name: answer(b, name)["error"] for name in (
        "../outside.npz", str(outside), "link.npz", "missing.npz", "../missing.npz",
        str(tmp_path / "missing.npz"), ".", "..")}
    for name, err in refusals.items():
        assert "is not a model file in the bridge's models folder" in err, (name, err)
        # the same words whatever is there: only the name given differs
        assert err.replace(repr(name), "NAME") == refusals["missing.npz"].replace("'missing.npz'", "NAME")


def test_default_folder(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.delenv("DEEPLOCNET_BRIDGE_MODELS", raising=False)
    assert default_model_dir().endswith(os.path.join("runtime", "models"))
    monkeypatch.setenv("DEEPLOCNET_BRIDGE_MODELS", str(tmp_path))
    assert Bridge().model_dir == os.path.realpath(tmp_path)
