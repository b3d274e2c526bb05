"""The bundle an app carries runs the bridge alone, on numpy and the standard library."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from deeplocnet.android_stub.bundle import bundle

PROBE = """
import json, sys
sys.path[:0] = [sys.argv[1], sys.argv[2]]
from deeplocnet.android_stub.bridge import Bridge
b = Bridge()
aps = [{"bssid": f"aa:00:00:00:00:0{i}", "x": 5.0 * i, "y": 3.0 * (i % 2)} for i in range(4)]
out = [b.handle(json.dumps({"type": "config", "aps": aps, "seed": 0}))]
out.append(b.handle(json.dumps({"type": "scan", "t": 1.0, "results": [
    {"bssid": a["bssid"], "level": -50.0, "frequency": 2412} for a in aps]})))
import sysconfig
# every loaded module with a file must come from the stdlib, numpy or the bundle
roots = (sysconfig.get_paths()["stdlib"], sysconfig.get_paths()["platstdlib"],
         sys.argv[1], sys.argv[2] + "/numpy")
foreign = sorted(m for m, mod in list(sys.modules.items())
                 if getattr(mod, "__file__", None) and not mod.__file__.startswith(roots))
tools = sorted(m for m in sys.modules if m.split(".")[:2][-1] in ("sim", "train", "export", "bench"))
print(json.dumps({"answers": out, "foreign": foreign, "tools": tools,
                  "bridge": sys.modules["deeplocnet.android_stub.bridge"].__file__}))
"""


def test_bundle_is_self_contained(tmp_path: Path) -> None:
    files = bundle(tmp_path)
    rel = {p.relative_to(tmp_path).as_posix() for p in files}
    assert {"deeplocnet/__init__.py", "deeplocnet/android_stub/bridge.py",
            "deeplocnet/android_stub/protocol.py", "deeplocnet/runtime/__init__.py"} <= rel
    assert not any(p.startswith(("deeplocnet/sim", "deeplocnet/train")) for p in rel)
    numpy_parent = str(Path(np.__file__).parents[1])
    # -S: no site-packages (so no editable install); only the bundle and numpy's folder
    res = subprocess.run([sys.executable, "-S", "-c", PROBE, str(tmp_path), numpy_parent],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["bridge"].startswith(str(tmp_path))
    assert out["foreign"] == [] and out["tools"] == []
    assert json.loads(out["answers"][0])["ok"] == "config"
    assert json.loads(out["answers"][1])["n_used"] == 4
