"""The house's layers (docs/ARCHITECTURE.md): each folder imports only the folders before it.

Every module is parsed with ``ast`` (imports inside functions included, so a
lazy import cannot hide an upward dependency). The runtime may import numpy
and the standard library only. The checker itself is tested on planted bad
modules, so a broken checker cannot pass silently.
"""

from __future__ import annotations

import ast
import re
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

# folder -> the deeplocnet.* packages it may import (its own included). android_stub, the
# phone side, uses the runtime and sites/ only; experiments/ and bench/ may drive it.
ORDER = ["runtime", "sim", "sites", "train", "export", "android_stub", "experiments", "bench"]
ALLOWED: dict[str, set[str]] = {
    "runtime": {"runtime"},
    "sim": {"runtime", "sim"},
    "sites": {"runtime", "sim", "sites"},
    "train": {"runtime", "sim", "sites", "train"},
    "export": {"runtime", "sim", "sites", "train", "export"},
    "android_stub": {"runtime", "sites", "android_stub"},
    "experiments": {"runtime", "sim", "sites", "train", "export", "android_stub", "experiments"},
    "bench": set(ORDER),
}
# the leaf helpers every folder but the runtime may use: deeplocnet/NAME.py -> the third-party
# modules it may import (lazily) besides the standard library
LEAVES: dict[str, set[str]] = {"cli_support": set(), "progress": {"tqdm"}, "output": set(), "partials": set(),
                               "executor": {"ray"}}
for name in ORDER[1:]:
    ALLOWED[name] |= set(LEAVES)
RUNTIME_THIRD_PARTY = {"numpy"}


def _imports(tree: ast.AST) -> list[tuple[int, str]]:
    """Every absolute module name imported anywhere in ``tree`` (functions included)."""
    out: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.append((node.lineno, node.module))
            if node.module == "deeplocnet":   # from deeplocnet import sim
                out += [(node.lineno, f"deeplocnet.{a.name}") for a in node.names]
    return out


def violations(folder: str, path: Path) -> list[str]:
    """Imports in ``path`` (a module of ``folder``) that the layers forbid."""
    bad = []
    for line, name in _imports(ast.parse(path.read_text(encoding="utf-8"))):
        parts = name.split(".")
        if parts[0] == "deeplocnet":
            if len(parts) == 1 or parts[1] == "__version__":
                continue
            target = parts[1]
            if target not in ALLOWED[folder]:
                bad.append(f"{path.name}:{line} imports {name}")
        elif folder == "runtime":
            top = parts[0]
            if top not in sys.stdlib_module_names and top not in RUNTIME_THIRD_PARTY:
                bad.append(f"{path.name}:{line} imports {name} (runtime: numpy and stdlib only)")
    return bad


def _modules(folder: str) -> list[Path]:
    return sorted((REPO / folder).rglob("*.py"))


@pytest.mark.parametrize("folder", ORDER)
def test_each_folder_imports_only_the_layers_before_it(folder: str) -> None:
    files = _modules(folder)
    assert files, f"no modules found in {folder}/"
    bad = [v for f in files for v in violations(folder, f)]
    assert not bad, f"{folder}/ imports against docs/ARCHITECTURE.md:\n" + "\n".join(bad)


@pytest.mark.parametrize("leaf", sorted(LEAVES))
def test_the_shared_helpers_are_leaves(leaf: str) -> None:
    tree = ast.parse((REPO / "deeplocnet" / f"{leaf}.py").read_text(encoding="utf-8"))
    siblings = {f"deeplocnet.{name}" for name in LEAVES}
    outside = [n for _, n in _imports(tree)
               if n.split(".")[0] not in sys.stdlib_module_names | LEAVES[leaf] and n not in siblings]
    assert not outside, f"deeplocnet/{leaf}.py may import the standard library and leaves only: {outside}"


def test_every_package_folder_is_checked() -> None:
    """A new folder in pyproject's package map must get a place in ORDER (or this fails)."""
    text = (REPO / "pyproject.toml").read_text(encoding="utf-8")
    mapped = set(re.findall(r'"deeplocnet\.(\w+)" = "', text))
    assert "runtime" in mapped and mapped <= set(ORDER), sorted(mapped - set(ORDER))


@pytest.mark.parametrize(("folder", "source", "expect"), [
    ("sim", "def f():\n    from deeplocnet.train import models\n", "deeplocnet.train"),
    ("train", "import deeplocnet.export.lut\n", "deeplocnet.export.lut"),
    ("runtime", "import torch\n", "torch"),
    ("runtime", "def f():\n    import matplotlib.pyplot\n", "matplotlib.pyplot"),
    ("android_stub", "from deeplocnet.sim.layout import load_layout\n", "deeplocnet.sim.layout"),
    ("export", "from deeplocnet import experiments\n", "deeplocnet.experiments"),
    ("runtime", "from deeplocnet.cli_support import guarded\n", "deeplocnet.cli_support"),
    ("runtime", "from deeplocnet.progress import bar\n", "deeplocnet.progress"),
])
def test_the_checker_catches_a_planted_bad_import(tmp_path: Path, folder: str, source: str,
                                                  expect: str) -> None:
    bad = tmp_path / "planted.py"
    bad.write_text(source, encoding="utf-8")
    found = violations(folder, bad)
    assert len(found) == 1 and expect in found[0], found


@pytest.mark.parametrize(("folder", "source"), [
    ("experiments", "from deeplocnet.export.lut import write_lut\nimport matplotlib\n"),
    ("runtime", "import math, json\nimport numpy as np\nfrom numpy.typing import NDArray\n"),
    ("sites", "from deeplocnet.sim.layout import load_layout\nfrom deeplocnet.cli_support import guarded\n"),
    ("train", "from . import models\n"),
])
def test_the_checker_passes_allowed_imports(tmp_path: Path, folder: str, source: str) -> None:
    ok = tmp_path / "fine.py"
    ok.write_text(source, encoding="utf-8")
    assert violations(folder, ok) == []


def test_no_test_skips_over_a_missing_in_repo_module() -> None:
    """``importorskip("deeplocnet...")`` would turn a rename into a silent skip."""
    pattern = r"importorskip\(\s*[\"']deeplocnet"
    bad = [f.name for f in sorted((REPO / "tests").glob("test_*.py"))
           if f.name != "test_layers.py" and re.search(pattern, f.read_text(encoding="utf-8"))]
    assert not bad, bad
