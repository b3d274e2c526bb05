"""Progress bars for every command: one helper, tqdm on stderr, off when it is not a terminal.

    from deeplocnet.progress import bar, set_quiet
    with bar(total=n, desc="lut 2049x2049", unit="pt") as b:
        for chunk in chunks:
            ...
            b.update(len(chunk))

A bar is drawn only when stderr is a TTY, tqdm is installed (the ``sim``
and ``train`` extras bring it) and nobody asked for quiet (``--quiet`` on a
command calls :func:`set_quiet`; ``DEEPLOCNET_QUIET=1`` does the same).
Otherwise :func:`bar` returns a no-op with the same methods, so a log file
or a CI console never gets carriage-return frames.

A leaf module like ``cli_support``: the standard library only (tqdm is
imported lazily, inside :func:`bar`), so every folder but the runtime may use it.
"""

from __future__ import annotations

import os
import sys
from types import TracebackType
from typing import Any

__all__ = ["bar", "enabled", "set_quiet"]

_QUIET = False


def set_quiet(quiet: bool = True) -> None:
    """Switch every later bar off (``--quiet``)."""
    global _QUIET
    _QUIET = bool(quiet)


def enabled() -> bool:
    """Whether :func:`bar` would draw: stderr is a terminal and quiet is off."""
    if _QUIET or os.environ.get("DEEPLOCNET_QUIET", "") not in ("", "0"):
        return False
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):  # replaced or closed stream
        return False


class _Off:
    """The bar when bars are off: same calls, nothing drawn."""

    n = 0

    def update(self, n: int = 1) -> None:
        self.n += n

    def set_description(self, desc: str) -> None:
        pass

    def set_postfix_str(self, text: str) -> None:
        pass

    def close(self) -> None:
        pass

    def __enter__(self) -> _Off:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


def bar(total: float | None = None, desc: str = "", unit: str = "it", **kwargs: Any) -> Any:
    """A tqdm bar on stderr (rate and ETA from ``total``), or a no-op when bars are off."""
    if not enabled():
        return _Off()
    try:
        from tqdm import tqdm  # type: ignore[import-untyped]
    except ImportError:
        return _Off()
    kwargs.setdefault("dynamic_ncols", True)
    kwargs.setdefault("leave", False)
    kwargs.setdefault("unit_scale", unit != "it")
    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, **kwargs)
