"""model.npz / lut.npz straight from a training checkpoint (``deeplocnet train --npz-out/--lut-out``)."""

from __future__ import annotations

from typing import Any

from deeplocnet.export.lut import write_lut
from deeplocnet.export.npz import write_model_npz
from deeplocnet.export.source import load_source

__all__ = ["export_files"]


def export_files(ckpt: dict[str, Any], *, npz_out: str | None, lut_out: str | None,
                 thin_lut: float | None = None) -> dict[str, Any]:
    """model.npz / lut.npz of a checkpoint; returns what was written (``thin_lut``: see write_lut)."""
    done: dict[str, Any] = {}
    if npz_out is None and lut_out is None:
        return done
    model = load_source(ckpt)
    if npz_out is not None:
        write_model_npz(model, npz_out)
        done["npz_out"] = npz_out
    if lut_out is not None:
        meta = write_lut(model, lut_out, thin=thin_lut)
        done["lut_out"] = lut_out
        done["lut_max_error"] = meta.get("max_error")
    return done
