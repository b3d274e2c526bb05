"""What every command line shares: one-line errors and running one command module.

A leaf module: it imports the standard library only, so every folder's CLI
(sim, sites, train, export, experiments, bench) may use it without importing
the dispatcher (``deeplocnet/cli.py``) or each other.

Errors a user can fix (bad file, bad value, an optional dependency not
installed: ``ModuleNotFoundError`` naming the extra) are raised as
``ValueError``, ``OSError`` or ``ModuleNotFoundError`` and printed as one
line (exit 2); anything else prints one line too (exit 3). Set
``DEEPLOCNET_TRACEBACK=1`` to see the traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Callable

__all__ = ["guarded", "run_command"]


def guarded(prog: str, call: Callable[[], int | None]) -> int:
    """Run ``call``; a user error (ValueError, OSError, KeyError, a missing extra) prints one line, exit 2.

    Anything else (a bug or a library failure) also prints one line, exit 3;
    ``DEEPLOCNET_TRACEBACK=1`` re-raises instead, to see the traceback.
    """
    try:
        return int(call() or 0)
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        if os.environ.get("DEEPLOCNET_TRACEBACK"):
            raise
        text = str(exc).strip()
        msg = text.splitlines()[0][:300] if text else type(exc).__name__
        if isinstance(exc, (ValueError, OSError, KeyError, ModuleNotFoundError)):  # missing extra
            print(f"{prog}: error: {msg}", file=sys.stderr)
            return 2
        print(f"{prog}: error: {type(exc).__name__}: {msg} "
              "(DEEPLOCNET_TRACEBACK=1 shows the traceback)", file=sys.stderr)
        return 3


def run_command(prog: str, module_name: str, argv: list[str], description: str) -> int:
    """Parse ``argv`` for one command module and run it under :func:`guarded`."""
    module = importlib.import_module(module_name)
    parser = argparse.ArgumentParser(prog=prog, description=description)
    module.add_arguments(parser)
    args = parser.parse_args(argv)
    return guarded(prog, lambda: module.run(args))
