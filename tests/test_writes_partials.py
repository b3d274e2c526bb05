"""Partial files (issue 18): ``simulate --out`` left its temp file on every kill and on a
failed rename, ``export-model`` its ``.partial`` files on SIGTERM/SIGKILL. Now a SIGTERM
removes them (deeplocnet/partials.py), the next write of the same name removes a killed
run's (by name and dead pid, only its own), and a failed rename removes the temp file.
``simulate --layouts DIR`` no longer follows an .ini's ``[layout] filename`` out of DIR."""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from deeplocnet import partials
from deeplocnet.export._io import atomic_path, temp_name
from deeplocnet.sim.dataset import save_pairs
from deeplocnet.sim.layout import shared_layouts


def dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_sigterm_removes_the_partials(tmp_path: Path) -> None:
    code = textwrap.dedent(f"""
        import sys, time
        from deeplocnet.export._io import temp_name
        from deeplocnet.partials import partial_name
        a = temp_name({str(tmp_path / 'model.npz')!r})
        b = partial_name({str(tmp_path / 'pairs.npz')!r}, ".tmp.npz")
        print(a, b, flush=True)
        time.sleep(60)
    """)
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert p.stdout is not None
    names = p.stdout.readline().split()
    assert len(names) == 2 and all(os.path.exists(n) for n in names)
    p.send_signal(signal.SIGTERM)
    assert p.wait(timeout=30) == -signal.SIGTERM          # still reported as killed by it
    assert not any(os.path.exists(n) for n in names), os.listdir(tmp_path)


def test_next_run_removes_stale_partials_of_its_own_only(tmp_path: Path) -> None:
    dead = dead_pid()
    stale = tmp_path / f".model.npz.{dead}.abc123.partial"
    live = tmp_path / f".model.npz.{os.getppid()}.def456.partial"     # a live process's
    other = tmp_path / f".lut.npz.{dead}.abc123.partial"              # another final name
    user = tmp_path / "model.npz.partial"                              # not our pattern
    for p in (stale, live, other, user):
        p.write_bytes(b"x")
    tmp = temp_name(tmp_path / "model.npz")
    assert not stale.exists()
    assert live.exists() and other.exists() and user.exists()
    partials.discard(tmp)
    sim_stale = tmp_path / f".pairs.npz.{dead}.zz9.tmp.npz"
    sim_stale.write_bytes(b"x")
    save_pairs(tmp_path / "pairs.npz", _pairs())
    assert not sim_stale.exists() and (tmp_path / "pairs.npz").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [live.name, other.name, user.name, "pairs.npz"])


def _pairs():  # a tiny dataset
    from deeplocnet.sim.dataset import LabelledPairs
    n = 3
    return LabelledPairs(de=np.ones(n), dr=np.ones(n), rssi_dbm=-np.ones(n) * 60, los=np.ones(n, bool),
                         rx=np.zeros((n, 2)), ap=np.zeros((n, 2)), ap_index=np.zeros(n, int),
                         layout=np.array(["x"] * n))


def test_failed_rename_leaves_no_temp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(src: str, dst: str) -> None:
        raise OSError("rename refused")

    monkeypatch.setattr(os, "replace", refuse)
    with pytest.raises(OSError, match="rename refused"):
        save_pairs(tmp_path / "pairs.npz", _pairs())
    with pytest.raises(OSError, match="rename refused"):
        with atomic_path(tmp_path / "model.npz") as tmp:
            Path(tmp).write_bytes(b"x")
    assert list(tmp_path.iterdir()) == []


def test_layouts_dir_does_not_follow_paths_out(shared_data: Path, tmp_path: Path) -> None:
    src = shared_data / "layouts"
    inner = tmp_path / "dir"
    inner.mkdir()
    shutil.copy(src / "TA-Office.lay", tmp_path / "Outside.lay")       # beside DIR, not in it
    ini = (src / "TA-Office.ini").read_text(encoding="utf-8", errors="replace")
    line = re.compile(r"(?m)^filename\s*=\s*TA-Office\.lay\s*$")
    assert len(line.findall(ini)) == 1

    def named(target: str) -> str:
        return line.sub(lambda _: f"filename = {target}", ini)

    for name, target in (("up", "../Outside.lay"), ("abs", str(tmp_path / "Outside.lay"))):
        (inner / f"{name}.ini").write_text(named(target), encoding="utf-8")
    shutil.copy(src / "TA-Office.lay", inner / "Inside.lay")
    (inner / "in.ini").write_text(named("Inside.lay"), encoding="utf-8")
    pairs = shared_layouts(inner)
    assert [(lay.name, i.name) for lay, i in pairs] == [("Inside.lay", "in.ini")]
