"""Small helpers: atomic file writes and JSON-safe values.

    with atomic_path("out/model.npz") as tmp:   # write to tmp; renamed on success
        np.savez(tmp, ...)

A failed write leaves no file under the final name (the temp file is removed).
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from typing import Any

from deeplocnet.output import jsonable as _jsonable

TEMP_SUFFIX = ".partial"


def temp_name(path: str | os.PathLike[str]) -> str:
    """A fresh hidden temp name beside ``path`` (same directory, so rename is atomic)."""
    path = os.fspath(path)
    folder, base = os.path.split(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=f".{base}.", suffix=TEMP_SUFFIX, dir=folder)
    os.close(fd)
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; final files get the usual mode
    return tmp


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
    except BaseException:
        with contextlib.suppress(OSError):
            os.remove(tmp)
        raise


def jsonable(value: Any) -> Any:
    """``value`` as plain JSON types: the one sanitiser, :func:`deeplocnet.output.jsonable`."""
    return _jsonable(value)
