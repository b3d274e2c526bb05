"""Plots of real recordings over their floor map (replay; the phone tracker has its own)."""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

from deeplocnet.runtime import FloorMap  # noqa: E402

__all__ = ["map_trajectory_plot"]

COLOURS = ["tab:red", "tab:blue", "tab:purple", "tab:orange", "tab:green"]


def map_trajectory_plot(floor_map: FloorMap, lines: dict[str, NDArray[np.float64]],
                        path: str | os.PathLike[str], *, title: str,
                        truth: NDArray[np.float64] | None = None,
                        aps: NDArray[np.float64] | None = None) -> str:
    """The map's free cells (white) and walls (grey), ground truth, trajectories and APs, metres."""
    occ = np.asarray(floor_map.occupied)
    rows, cols = occ.shape
    res = floor_map.resolution
    x0, y0 = floor_map.origin
    extent = (x0, x0 + cols * res, y0, y0 + rows * res)
    if abs(floor_map.rotation) > 1e-9:
        raise ValueError("map_trajectory_plot draws axis-aligned maps only (rotation == 0)")
    lo, hi = floor_map.bounds
    h = 8.0
    w = float(np.clip(h * (hi[0] - lo[0] + 4) / (hi[1] - lo[1] + 4), 3.0, 12.0))
    fig, ax = plt.subplots(figsize=(w + 2.5, h))
    ax.imshow(np.where(occ, 0.75, 1.0), cmap="gray", vmin=0, vmax=1, origin="lower", extent=extent,
              interpolation="nearest")
    pts = [np.asarray(v) for v in lines.values()]
    if truth is not None:
        ax.plot(truth[:, 0], truth[:, 1], "k-o", ms=2.5, lw=1.8, label="ground truth")
        ax.plot(*truth[0], "o", color="limegreen", ms=8, mec="k", label="start")
        pts.append(truth)
    for (name, xy), c in zip(lines.items(), COLOURS, strict=False):
        ax.plot(xy[:, 0], xy[:, 1], "-o", ms=2, lw=1.1, color=c, label=name)
    if aps is not None:
        ax.plot(aps[:, 0], aps[:, 1], "^", color="tab:cyan", mec="k", ms=5, label="APs (registered)")
        pts.append(aps[:, :2])
    allp = np.concatenate(pts)
    pad = 2.0
    ax.set_xlim(min(lo[0], allp[:, 0].min()) - pad, max(hi[0], allp[:, 0].max()) + pad)
    ax.set_ylim(min(lo[1], allp[:, 1].min()) - pad, max(hi[1], allp[:, 1].max()) + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m, map frame)")
    ax.set_ylabel("y (m, map frame)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.02, 0.5))
    path = os.fspath(path)
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path
