"""Small helpers: atomic file writes and JSON-safe values.

    with atomic_path("out/model.npz") as tmp:   # write to tmp; renamed on success
        np.savez(tmp, ...)

A failed write leaves no file under the final name (the temp file is removed).
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from typing import Any

from deeplocnet.output import jsonable as _jsonable
from deeplocnet.partials import discard, partial_name

TEMP_SUFFIX = ".partial"


def temp_name(path: str | os.PathLike[str]) -> str:
    """A fresh hidden temp name beside ``path`` (same directory, so rename is atomic):
    ``.<name>.<pid>.<random>.partial``, removed on SIGTERM/SIGHUP, and removed by the next
    run once its process is gone (deeplocnet/partials.py)."""
    # mkstemp makes 0600; final files get the usual mode
    return partial_name(path, TEMP_SUFFIX, mode=0o666 & ~_umask())


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[str]:
    """Yield a temp path; on success rename it to ``path``, on error delete it."""
    tmp = temp_name(path)
    try:
        yield tmp
        os.replace(tmp, os.fspath(path))
    finally:
        discard(tmp)


def jsonable(value: Any) -> Any:
    """``value`` as plain JSON types: the one sanitiser, :func:`deeplocnet.output.jsonable`."""
    return _jsonable(value)
