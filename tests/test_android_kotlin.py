"""android_stub/kotlin/.../StepDetector.kt (plain Kotlin) compiles with kotlinc and finds the same
steps as deeplocnet.runtime.pdr.StepDetector on real accelerometer samples.

kotlinc: Debian's ``kotlin`` package (``apt-get install -y kotlin``). The compiled classes are
cached by the source's hash in pytest's cache (kotlinc takes ~7 s of CPU).
"""

from __future__ import annotations

import hashlib
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from deeplocnet.runtime.pdr import StepDetector

KT = Path(__file__).resolve().parents[1] / "android_stub/kotlin/org/deeplocnet/app/StepDetector.kt"
MAIN = "org.deeplocnet.app.StepDetectorKt"
TRACES = ["5dd9e7b29191710006b5705b", "5dd9ef979191710006b57086"]

needs_kotlinc = pytest.mark.skipif(
    shutil.which("kotlinc") is None or shutil.which("java") is None,
    reason="kotlinc not on PATH (install Debian's kotlin package: apt-get install -y kotlin)",
)


def _stdlib() -> str:
    for p in ("/usr/share/java/kotlin-stdlib.jar",):
        if Path(p).is_file():
            return p
    kotlinc = Path(shutil.which("kotlinc") or "").resolve()
    for p in sorted(kotlinc.parent.parent.glob("lib/kotlin-stdlib*.jar")):
        return str(p)
    pytest.fail("kotlin-stdlib.jar not found beside kotlinc")


@pytest.fixture(scope="module")
def classes(pytestconfig: pytest.Config, tmp_path_factory: pytest.TempPathFactory) -> str:
    """The compiled classes' classpath (compiled once per source version; in pytest's cache,
    or a temporary folder when the cache plugin is off)."""
    digest = hashlib.sha256(KT.read_bytes()).hexdigest()[:16]
    cache = getattr(pytestconfig, "cache", None)
    root = cache.mkdir("kotlin_step_detector") if cache is not None else tmp_path_factory.mktemp("kotlin")
    out = Path(root) / digest
    if not (out / "org/deeplocnet/app/StepDetectorKt.class").is_file():
        tmp = out.with_name(digest + ".tmp")
        shutil.rmtree(tmp, ignore_errors=True)
        r = subprocess.run(["kotlinc", str(KT), "-d", str(tmp)], capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, f"kotlinc failed:\n{r.stderr}"
        shutil.rmtree(out, ignore_errors=True)
        tmp.rename(out)
    return f"{out}:{_stdlib()}"


def _run(classpath: str, csv: Path) -> tuple[np.ndarray, dict[str, int]]:
    cmd = ["java", "-cp", classpath, MAIN, str(csv)]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    rows = [list(map(float, line.split(","))) for line in r.stdout.splitlines() if line.strip()]
    counts = dict(kv.split("=") for kv in r.stderr.strip().splitlines()[-1].split())
    return np.array(rows).reshape(-1, 3), {k: int(v) for k, v in counts.items()}


def test_kotlin_constants_are_the_runtimes() -> None:
    """Without kotlinc too: every `const val` of the port equals runtime/pdr.py's constant."""
    from deeplocnet.runtime import pdr

    consts = dict(re.findall(r"const val (\w+) = ([0-9.eE+-]+)", KT.read_text()))
    assert set(consts) == {"LOWPASS_HZ", "MIN_STEP_INTERVAL_S", "MIN_SWING", "ADAPT_FRAC", "SWING_RATE",
                           "IDLE_RESET_S", "GAP_RESET_S", "WEINBERG_K"}
    for name, value in consts.items():
        assert float(value) == getattr(pdr, name), name
    assert "import android." not in KT.read_text()


@needs_kotlinc
@pytest.mark.parametrize("trace_id", TRACES)
def test_kotlin_matches_runtime_on_real_samples(
    classes: str, shared_data: Path, tmp_path: Path, trace_id: str
) -> None:
    from deeplocnet.sites.phone_trace import load_trace

    path = shared_data / "ilc2020/site1/F1/path_data_files" / f"{trace_id}.txt.gz"
    acc = load_trace(path).accel[:, :4].copy()
    acc[::501, 1] = np.nan  # a few bad samples: both must skip and count them
    csv = tmp_path / "accel.csv"
    # repr round-trips every double exactly; Java parses "NaN" (not "nan")
    csv.write_text("t,ax,ay,az\n" + "".join(
        ",".join("NaN" if v != v else repr(v) for v in row) + "\n" for row in acc.tolist()))
    kt, counts = _run(classes, csv)

    det = StepDetector()
    ts, amax, amin = det.feed(acc[:, 0], acc[:, 1], acc[:, 2], acc[:, 3])
    assert counts == {"samples": det.n_samples, "bad": det.n_bad, "steps": det.n_steps}
    assert det.n_bad == len(acc[::501]) and len(ts) > 100
    assert len(kt) == len(ts)
    # same step times within one sample (measured: identical)
    i_py = np.searchsorted(acc[:, 0], ts)
    i_kt = np.searchsorted(acc[:, 0], kt[:, 0] - 1e-6)
    assert np.max(np.abs(i_py - i_kt)) <= 1
    same = i_py == i_kt
    np.testing.assert_allclose(kt[same, 1], amax[same], rtol=1e-12)
    np.testing.assert_allclose(kt[same, 2], amin[same], rtol=1e-12)
