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
from typing import Any

__all__ = ["HelpFormatter", "deprecated_alias", "examples", "guarded", "run_command"]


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


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """``--help`` with every default shown (unless the help already says it), epilog kept as written."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        quiet = action.default in (None, False, argparse.SUPPRESS) or not action.option_strings
        if "default" in text or quiet:
            return text
        return text + " (default: %(default)s)"


def examples(doc: str | None, commands: tuple[str, ...] = ("deeplocnet ", "export-model ")) -> str:
    """The indented command lines of a module docstring (its canonical calls), as an epilog."""
    lines: list[str] = []
    for raw in (doc or "").splitlines():
        line = raw.strip()
        if raw.startswith("    ") and line.startswith(commands):
            lines.append("  " + line)
        elif lines and raw.startswith("        ") and lines[-1].endswith("\\"):
            lines.append("      " + line)  # a continued example
    return "examples:\n" + "\n".join(lines) if lines else ""


class _Deprecated(argparse.Action):
    """An old spelling: stores like the new option and says so on stderr, hidden from --help."""

    def __init__(self, option_strings: list[str], dest: str, new: str = "", **kwargs: object) -> None:
        self.new = new
        super().__init__(option_strings, dest, **kwargs)  # type: ignore[arg-type]

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: object, option_string: str | None = None) -> None:
        print(f"{parser.prog}: note: {option_string} is deprecated (kept for one release), "
              f"use {self.new}", file=sys.stderr)
        setattr(namespace, self.dest, self.const if self.nargs == 0 else values)


def deprecated_alias(parser: argparse.ArgumentParser, old: str, new: str) -> None:
    """Accept ``old`` as a hidden, deprecated spelling of the already added option ``new``."""
    target = next(a for a in parser._actions if new in a.option_strings)
    flag = target.nargs == 0  # store_true / store_false
    extra: dict[str, Any] = {"nargs": 0, "const": target.const} if flag else {"metavar": target.metavar}
    if not flag and target.type is not None:
        extra["type"] = target.type
    parser.add_argument(old, dest=target.dest, action=_Deprecated, new=new, help=argparse.SUPPRESS, **extra)


def run_command(prog: str, module_name: str, argv: list[str], description: str) -> int:
    """Parse ``argv`` for one command module and run it under :func:`guarded`.

    ``--help`` shows every option's default and, as examples, the command
    lines of the module's docstring.
    """
    module = importlib.import_module(module_name)
    parser = argparse.ArgumentParser(prog=prog, description=description, epilog=examples(module.__doc__),
                                     formatter_class=HelpFormatter)
    module.add_arguments(parser)
    args = parser.parse_args(argv)
    return guarded(prog, lambda: module.run(args))
