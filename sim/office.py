"""The Office floor plan (PyLayers ``TA-Office``), shipped so ``deeplocnet demo`` runs offline.

    lay_path, ini_path = office_files()

Source: ``TA-Office.lay`` / ``TA-Office.ini`` from the DeepLocNet repository
(github.com/sahibdhanjal/DeepLocNet, MIT licence, copy in
../shared/data/LICENSE-DeepLocNet; PyLayers example layouts), byte for byte as
in ``../shared/data/layouts``; ``sim/layouts/`` holds them as package data and
``tests/test_sim_layout.py`` checks them against the shared copies. The layout
defines its own slabs and materials, so no slab or material database is needed.
A user's own plan is passed with --layout/--ini.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["office_files", "OFFICE_DIR"]

OFFICE_DIR = Path(__file__).resolve().parent / "layouts"


def office_files() -> tuple[str, str]:
    """Paths of the shipped ``TA-Office.lay`` and ``TA-Office.ini``."""
    lay, ini = OFFICE_DIR / "TA-Office.lay", OFFICE_DIR / "TA-Office.ini"
    for p in (lay, ini):
        if not p.is_file():
            raise OSError(f"{p}: the shipped Office layout is missing; reinstall deeplocnet")
    return str(lay), str(ini)
