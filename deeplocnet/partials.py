"""Temp files of a write in progress ("partials"): named after their owner, removed on
SIGTERM/SIGHUP, and the stale ones of a killed run removed by the next one.

    tmp = partial_name("out/model.npz", suffix=".partial")   # out/.model.npz.<pid>.<rand>.partial
    try:
        write(tmp); os.replace(tmp, "out/model.npz")
    finally:
        discard(tmp)                # a no-op once renamed

* The name carries the writing process's pid, so :func:`remove_stale` (called by
  :func:`partial_name`) removes only partials of *this* final name whose process is
  gone (a run killed by SIGKILL, or a power cut), never a live run's, never another
  file.
* SIGTERM and SIGHUP: a handler removes every registered partial, restores the
  default action and re-raises the signal (the exit status says "killed" as before).
  It is installed only where the signal still has its default action, and only from
  the main thread, so a host application's own handler is left alone. SIGINT is
  Python's KeyboardInterrupt, which the callers' ``finally`` already handles.

A leaf module like ``cli_support`` (the standard library only).
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import tempfile
import threading
from types import FrameType

__all__ = ["discard", "partial_name", "remove_stale"]

_LIVE: set[str] = set()
_INSTALLED: set[int] = set()
SIGNALS = tuple(s for s in (getattr(signal, "SIGTERM", None), getattr(signal, "SIGHUP", None))
                if s is not None)


def _handler(signum: int, frame: FrameType | None) -> None:
    for path in list(_LIVE):
        with contextlib.suppress(OSError):
            os.remove(path)
    _LIVE.clear()
    signal.signal(signum, signal.SIG_DFL)
    os.kill(os.getpid(), signum)


def _install() -> None:
    if threading.current_thread() is not threading.main_thread():
        return
    for sig in SIGNALS:
        if sig in _INSTALLED:
            continue
        if signal.getsignal(sig) in (signal.SIG_DFL, None):
            signal.signal(sig, _handler)
            _INSTALLED.add(sig)


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:      # someone else's live process
        return True
    except OSError:
        return False
    return True


def _pattern(base: str, suffix: str) -> re.Pattern[str]:
    return re.compile(r"\." + re.escape(base) + r"\.(\d+)\.[A-Za-z0-9_]+" + re.escape(suffix) + r"\Z")


def remove_stale(path: str | os.PathLike[str], suffix: str) -> list[str]:
    """Remove the partials of ``path`` (``.<name>.<pid>.<random><suffix>`` beside it) whose
    process is gone; returns what was removed."""
    folder, base = os.path.split(os.path.abspath(os.fspath(path)))
    pat = _pattern(base, suffix)
    removed = []
    try:
        names = os.listdir(folder)
    except OSError:
        return removed
    for name in names:
        m = pat.match(name)
        if m and not _alive(int(m.group(1))):
            with contextlib.suppress(OSError):
                os.remove(os.path.join(folder, name))
                removed.append(os.path.join(folder, name))
    return removed


def partial_name(path: str | os.PathLike[str], suffix: str, *, mode: int | None = None) -> str:
    """Create and register a fresh partial beside ``path`` (same folder: the rename is atomic)."""
    remove_stale(path, suffix)
    folder, base = os.path.split(os.path.abspath(os.fspath(path)))
    _install()
    fd, tmp = tempfile.mkstemp(prefix=f".{base}.{os.getpid()}.", suffix=suffix, dir=folder)
    os.close(fd)
    if mode is not None:
        os.chmod(tmp, mode)
    _LIVE.add(tmp)
    return tmp


def discard(tmp: str) -> None:
    """Forget ``tmp`` and remove it if it is still there (after a rename: nothing to do)."""
    _LIVE.discard(tmp)
    with contextlib.suppress(OSError):
        os.remove(tmp)
