"""Copy the phone-side Python (runtime + bridge) into an app's Chaquopy source folder.

    python -m deeplocnet.android_stub.bundle app/src/main/python
    # -> app/src/main/python/deeplocnet/{__init__.py, runtime/..., android_stub/...}

Exactly what :class:`~deeplocnet.android_stub.bridge.Bridge` needs and nothing else: the
package root, every module of ``deeplocnet.runtime`` with its shipped ``models/``, and the
bridge's three modules. No simulator, trainer or exporter (they would drag in torch and
matplotlib); numpy comes from Chaquopy's ``pip { install("numpy") }``. Sources are found
through the installed package, so this works from a checkout or a wheel.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import deeplocnet.runtime
from deeplocnet.cli_support import guarded

# the bridge's modules; bench, replay and bundle are desktop tools
BRIDGE_MODULES = ("__init__.py", "bridge.py", "protocol.py")
MODEL_SUFFIXES = (".npz", ".json")


def phone_files() -> list[tuple[Path, Path]]:
    """``(source, path inside the bundle)`` for every file the phone needs."""
    root = Path(deeplocnet.__file__).parent
    runtime = Path(deeplocnet.runtime.__file__).parent
    stub = Path(__file__).parent
    out = [(root / "__init__.py", Path("deeplocnet/__init__.py"))]
    for src in sorted(runtime.glob("*.py")) + [runtime / "py.typed"]:
        if src.is_file():
            out.append((src, Path("deeplocnet/runtime") / src.name))
    for src in sorted((runtime / "models").glob("*")):
        if src.suffix in MODEL_SUFFIXES:
            out.append((src, Path("deeplocnet/runtime/models") / src.name))
    out += [(stub / name, Path("deeplocnet/android_stub") / name) for name in BRIDGE_MODULES]
    return out


def bundle(dest: str | Path) -> list[Path]:
    """Copy :func:`phone_files` under ``dest``; returns the written paths."""
    written = []
    for src, rel in phone_files():
        target = Path(dest) / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src, target)
        written.append(target)
    return written


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv

    def run() -> int:
        if len(args) != 1 or args[0].startswith("-"):
            print("usage: python -m deeplocnet.android_stub.bundle DEST   (e.g. app/src/main/python)")
            return 2
        files = bundle(args[0])
        size = sum(p.stat().st_size for p in files)
        print(f"{len(files)} files, {size / 1024:.0f} KiB under {args[0]}", file=sys.stderr)
        return 0

    return guarded("python -m deeplocnet.android_stub.bundle", run)


if __name__ == "__main__":
    sys.exit(main())
