"""The runtime is what a phone carries: importing it must load numpy and the stdlib only."""

from __future__ import annotations

import json
import subprocess
import sys

HEAVY = ("torch", "onnx", "onnxruntime", "scipy", "matplotlib")


def test_runtime_imports_numpy_only() -> None:
    code = (
        "import json, sys\n"
        "import deeplocnet.runtime as rt\n"
        "rt.ParticleFilter([[0.0, 0.0], [5.0, 5.0]], n_particles=10, seed=0).update([-50.0, -60.0])\n"
        "print(json.dumps(sorted(m for m in sys.modules)))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    loaded = json.loads(out.stdout)
    heavy = [m for m in loaded if m.split(".")[0] in HEAVY]
    assert heavy == [], heavy
    assert "numpy" in loaded and "deeplocnet.runtime" in loaded
    # nothing from above the runtime (sim, train, export, ...) comes along either
    above = [m for m in loaded if m.startswith("deeplocnet.") and not m.startswith("deeplocnet.runtime")]
    assert above == [], above


def test_public_names() -> None:
    """The documented names are exported, each the object its home module defines (not a
    stale copy or a stand-in), with the class relations the docs rely on (issue 18: the test
    only asked hasattr)."""
    import importlib

    import deeplocnet.runtime as rt
    from deeplocnet.runtime._base import FilterBase

    homes = {"Classifier": "classifier", "LUTClassifier": "classifier", "MLPClassifier": "classifier",
             "FastSLAM": "fastslam", "ParticleFilter": "particle_filter", "RangingModel": "ranging",
             "free_space_loss_db": "ranging"}
    assert set(homes) <= set(rt.__all__)
    star: dict[str, object] = {}
    exec("from deeplocnet.runtime import *", star)
    assert set(star) - {"__builtins__"} == set(rt.__all__)
    for name in rt.__all__:
        obj = getattr(rt, name)
        assert obj.__module__.startswith("deeplocnet.runtime."), name
        assert (obj.__doc__ or "").strip(), f"{name} has no docstring"
    for name, home in homes.items():
        assert getattr(rt, name) is getattr(importlib.import_module(f"deeplocnet.runtime.{home}"), name)
    assert issubclass(rt.LUTClassifier, rt.Classifier) and issubclass(rt.MLPClassifier, rt.Classifier)
    assert issubclass(rt.ParticleFilter, FilterBase) and issubclass(rt.FastSLAM, FilterBase)
    assert callable(getattr(rt.Classifier, "load_default", None))
    for method in ("predict", "update", "estimate", "reset"):
        assert callable(getattr(rt.ParticleFilter, method)), method
    assert callable(rt.FastSLAM.ap_estimates)
