"""deeplocnet/progress.py: a tqdm bar only on a terminal, never with --quiet."""

from __future__ import annotations

import io

import pytest

from deeplocnet import progress


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.fixture(autouse=True)
def _loud(monkeypatch: pytest.MonkeyPatch):
    monkeypatch.delenv("DEEPLOCNET_QUIET", raising=False)
    progress.set_quiet(False)
    yield
    progress.set_quiet(False)


def test_no_frames_when_stderr_is_not_a_terminal(monkeypatch: pytest.MonkeyPatch) -> None:
    err = io.StringIO()
    monkeypatch.setattr("sys.stderr", err)
    with progress.bar(total=10, desc="x") as b:
        b.update(10)
    assert err.getvalue() == "" and b.n == 10


def test_a_bar_on_a_terminal_and_none_when_quiet(monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("tqdm")
    tty = _Tty()
    monkeypatch.setattr("sys.stderr", tty)
    with progress.bar(total=4, desc="lut", unit="pt") as b:
        b.update(4)
    assert "lut" in tty.getvalue()
    progress.set_quiet()
    assert not progress.enabled()
    monkeypatch.setenv("DEEPLOCNET_QUIET", "1")
    progress.set_quiet(False)
    assert not progress.enabled()
