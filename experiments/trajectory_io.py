"""Trajectories to files other tools read: CSV (one row per pose) and TUM text for evo.

    write_trajectory("traj.csv", t, xy, heading)     # traj.csv and traj.tum

TUM: ``t x y z qx qy qz qw`` per line, space-separated, the orientation a yaw
about z (``qz = sin(yaw / 2)``, ``qw = cos(yaw / 2)``), z = 0: what ``evo_ape
tum truth.tum traj.tum`` reads. Heading unknown (NaN) is written as yaw 0 in
TUM (which cannot say "unknown") and left empty in the CSV.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["write_trajectory"]


def write_trajectory(path: str | os.PathLike[str], t: ArrayLike, xy: ArrayLike,
                     heading: ArrayLike | None = None) -> list[str]:
    """Write ``path`` (CSV: ``t_s,x_m,y_m,heading_rad``) and the same stem with ``.tum``; returns both."""
    p = Path(path)
    if p.suffix.lower() != ".csv":
        raise ValueError(f"--out {p}: the trajectory file must end in .csv (a .tum is written beside it)")
    if not p.parent.is_dir():
        raise OSError(f"--out {p}: folder {p.parent} does not exist")
    tt = np.asarray(t, dtype=np.float64)
    pts = np.asarray(xy, dtype=np.float64)
    yaw = np.full(tt.shape, np.nan) if heading is None else np.asarray(heading, dtype=np.float64)
    if pts.shape != (tt.size, 2) or yaw.shape != tt.shape:
        raise ValueError(f"t {tt.shape}, xy {pts.shape}, heading {yaw.shape}: need (T,), (T, 2), (T,)")
    with open(p, "w", encoding="utf-8") as fh:
        fh.write("t_s,x_m,y_m,heading_rad\n")
        for ti, (x, y), h in zip(tt, pts, yaw, strict=True):
            fh.write(f"{ti:.6f},{x:.4f},{y:.4f},{'' if math.isnan(h) else f'{h:.5f}'}\n")
    tum = p.with_suffix(".tum")
    with open(tum, "w", encoding="utf-8") as fh:
        for ti, (x, y), h in zip(tt, pts, yaw, strict=True):
            a = 0.0 if math.isnan(h) else 0.5 * h
            fh.write(f"{ti:.6f} {x:.4f} {y:.4f} 0.0 0.0 0.0 {math.sin(a):.6f} {math.cos(a):.6f}\n")
    return [str(p), str(tum)]
