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
    import deeplocnet.runtime as rt

    names = ("Classifier", "FastSLAM", "ParticleFilter", "RangingModel", "LUTClassifier", "MLPClassifier")
    for name in names:
        assert hasattr(rt, name), name
