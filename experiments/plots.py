"""Figures for the localisation experiments (matplotlib, Agg, small PNGs at ~100 dpi).

    box_plot(summary, "box_2d.png", dim=2)                 # the paper's Fig. 8
    error_plot(runs, "errors_2d.png", dim=2, trial=0)      # Fig. 9: error per waypoint, one run
    trajectory_plot(layout, runs, "traj_2d.png", dim=2)    # truth vs estimates on the plan
    trajectory_plot_3d(layout, runs, "traj_3d.png")        # 3D view and top view
    replay_plot(result, trial, "replay.png")               # real trial, aligned to ground truth
"""

from __future__ import annotations

import os
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from deeplocnet.sim.layout import Layout  # noqa: E402

DPI = 100
MODE_COLOURS = {"nc": "tab:red", "hc": "tab:orange", "sc": "tab:green", "mix": "tab:purple"}
ALGO_LABEL = {"pf": "PF", "fastslam": "FS"}


def _save(fig: Any, path: str | os.PathLike[str]) -> str:
    path = os.fspath(path)
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    fig.savefig(path, dpi=DPI, bbox_inches="tight")
    plt.close(fig)
    return path


def _walls(ax: Any, lay: Layout) -> None:
    for seg, door in zip(lay.seg_xy, lay.is_door, strict=True):
        ax.plot(seg[:, 0], seg[:, 1], color="0.75" if door else "0.35", lw=0.8 if door else 1.2,
                ls=":" if door else "-", zorder=1)


def _extent(points: list[np.ndarray], margin: float = 1.0) -> tuple[tuple[float, float], tuple[float, float]]:
    """x and y limits covering every point drawn (NaN rows ignored), ``margin`` metres around."""
    xy = np.concatenate([np.asarray(p, dtype=float)[:, :2].reshape(-1, 2) for p in points if p is not None])
    xy = xy[np.isfinite(xy).all(axis=1)]
    (x0, y0), (x1, y1) = xy.min(axis=0), xy.max(axis=0)
    return (float(x0) - margin, float(x1) + margin), (float(y0) - margin, float(y1) + margin)


def box_plot(summary: dict[str, dict[str, Any]], path: str | os.PathLike[str], *, dim: int,
             with_paper: bool = True, title: str | None = None, layout_name: str = "TA-Office") -> str:
    """RMSE over trials per cell of one dimension, with the paper's mean as a black tick."""
    cells = [(k, s) for k, s in summary.items() if s["dim"] == dim]
    fig, ax = plt.subplots(figsize=(1.1 * len(cells) + 2.0, 4.0))
    data = [s["rmse_m"]["per_trial"] for _, s in cells]
    bp = ax.boxplot(data, patch_artist=True, widths=0.6)
    ax.set_xticks(range(1, len(cells) + 1), [k.split(" ", 1)[1] for k, _ in cells])
    for patch, (_, s) in zip(bp["boxes"], cells, strict=True):
        patch.set_facecolor(MODE_COLOURS.get(s["mode"], "0.7"))
        patch.set_alpha(0.55)
    for i, (_, s) in enumerate(cells, start=1):
        if with_paper and s["paper_rmse_m"] is not None:
            ax.plot([i - 0.3, i + 0.3], [s["paper_rmse_m"]] * 2, "k-", lw=2,
                    label="paper (mean)" if i == 1 else None)
        ax.plot(i, s["rmse_m"]["mean"], "wD", mec="k", ms=5, label="ours (mean)" if i == 1 else None)
    n = len(data[0]) if data else 0
    ax.set_ylabel("RMSE over a walk (m)")
    ax.set_title(title or f"{dim}D {layout_name}: localisation RMSE over {n} trials")
    ax.grid(axis="y", alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    return _save(fig, path)


def error_plot(runs: dict[tuple[int, str, str], list[dict[str, Any]]], path: str | os.PathLike[str],
               *, dim: int, trial: int = 0, layout_name: str = "TA-Office") -> str:
    """Error of the estimate at each waypoint, one run, PF and FastSLAM side by side."""
    algos = [a for a in ("pf", "fastslam") if any(k[0] == dim and k[1] == a for k in runs)]
    fig, axes = plt.subplots(len(algos), 1, figsize=(7.0, 2.8 * len(algos)), squeeze=False,
                             layout="constrained")
    for ax, algo in zip(axes[:, 0], algos, strict=True):
        for (d, a, mode), rows in runs.items():
            if d != dim or a != algo or "errors_m" not in rows[trial]:
                continue
            e = rows[trial]["errors_m"]
            ax.plot(np.arange(e.size), e, "-o", ms=3, color=MODE_COLOURS.get(mode),
                    label=f"{mode.upper()} (RMSE {rows[trial]['rmse_m']:.2f} m)")
        ax.set_title(f"{dim}D {layout_name}, {ALGO_LABEL[algo]}, trial {trial}: error per waypoint",
                     fontsize=10)
        ax.set_ylabel("position error (m)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[-1, 0].set_xlabel("waypoint (index along the walk)")
    return _save(fig, path)


def trajectory_plot(lay: Layout, runs: dict[tuple[int, str, str], list[dict[str, Any]]],
                    path: str | os.PathLike[str], *, dim: int = 2, trial: int = 0) -> str:
    """Plan view per algorithm: walls, true APs (and FastSLAM's estimates), truth and estimates.

    Titled with the layout's name; the axes (metres, equal aspect) cover
    everything drawn: walls, APs, FastSLAM's AP priors and final estimates,
    the truth and every estimate, with 1 m around.
    """
    algos = [a for a in ("pf", "fastslam") if any(k[0] == dim and k[1] == a for k in runs)]
    drawn = [lay.seg_xy.reshape(-1, 2), lay.ap_pos]
    for (d, _a, _m), rows in runs.items():
        if d == dim and "estimate" in rows[trial]:
            r = rows[trial]
            drawn += [r["truth"], r["estimate"], r.get("ap_prior"), r.get("ap_estimates")]
    (x0, x1), (y0, y1) = _extent(drawn)
    # axes drawn at equal aspect: size the figure to what is drawn so rows do not float apart
    row_h = 7.0 * (y1 - y0) / (x1 - x0) + 0.8
    fig, axes = plt.subplots(len(algos), 1, figsize=(9.0, row_h * len(algos)), squeeze=False,
                             layout="constrained")
    for ax, algo in zip(axes[:, 0], algos, strict=True):
        _walls(ax, lay)
        ax.plot(lay.ap_pos[:, 0], lay.ap_pos[:, 1], "k^", ms=7, label="AP (true)", zorder=3)
        truth = None
        for (d, a, mode), rows in runs.items():
            r = rows[trial]
            if d != dim or a != algo or "estimate" not in r:
                continue
            truth = r["truth"]
            est = r["estimate"]
            ax.plot(est[:, 0], est[:, 1], "-o", ms=2.5, lw=1.2, color=MODE_COLOURS.get(mode), zorder=4,
                    label=f"{mode.upper()} {r['rmse_m']:.2f} m")
            if algo == "fastslam" and mode == "sc" and r.get("ap_estimates") is not None:
                ax.plot(r["ap_prior"][:, 0], r["ap_prior"][:, 1], "x", color="0.5", ms=6,
                        label="AP prior (FS)")
                ax.plot(r["ap_estimates"][:, 0], r["ap_estimates"][:, 1], "^", mfc="none",
                        color="tab:green", ms=8, label="AP, FS-SC final")
        if truth is not None:
            ax.plot(truth[:, 0], truth[:, 1], "-", color="tab:blue", lw=6, alpha=0.35, zorder=2,
                    label="truth")
            ax.plot(*truth[0, :2], "o", color="limegreen", ms=9, mec="k", zorder=5)
            ax.plot(*truth[-1, :2], "o", color="red", ms=9, mec="k", zorder=5)
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title(f"{dim}D {lay.name}, {ALGO_LABEL[algo]}, trial {trial} (green start, red goal)",
                     fontsize=10)
        ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    return _save(fig, path)


def trajectory_plot_3d(lay: Layout, runs: dict[tuple[int, str, str], list[dict[str, Any]]],
                       path: str | os.PathLike[str], *, algo: str = "fastslam", trial: int = 0) -> str:
    """A 3D view and the height profile of one 3D run (truth and each mode)."""
    fig = plt.figure(figsize=(12.0, 4.4))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    ax2 = fig.add_subplot(1, 2, 2)
    fig.subplots_adjust(wspace=0.35)
    zf, zc = (float(v) for v in lay.levels[0])
    for seg in lay.seg_xy:
        ax.plot(seg[:, 0], seg[:, 1], [zf, zf], color="0.6", lw=0.6)
    ax.scatter(lay.ap_pos[:, 0], lay.ap_pos[:, 1], lay.ap_pos[:, 2], marker="^", color="k", s=30)
    truth = None
    for (d, a, mode), rows in runs.items():
        r = rows[trial]
        if d != 3 or a != algo or "estimate" not in r:
            continue
        truth, est = r["truth"], r["estimate"]
        c = MODE_COLOURS.get(mode)
        ax.plot(est[:, 0], est[:, 1], est[:, 2], "-", color=c, lw=1.2)
        ax2.plot(est[:, 2], "-o", ms=3, color=c, label=f"{mode.upper()} {r['rmse_m']:.2f} m")
    zs = [zf, zc]
    if truth is not None:
        ax.plot(truth[:, 0], truth[:, 1], truth[:, 2], "-", color="tab:blue", lw=2.4)
        ax2.plot(truth[:, 2], "-", color="tab:blue", lw=2.4, label="truth")
    for (d, a, _m), rows in runs.items():  # heights drawn, so an estimate off the storey shows
        if d == 3 and a == algo and "estimate" in rows[trial]:
            z = rows[trial]["estimate"][:, 2]
            zs += [float(np.nanmin(z)), float(np.nanmax(z))]
    z_lo, z_hi = min(zs + [float(lay.ap_pos[:, 2].min())]), max(zs + [float(lay.ap_pos[:, 2].max())])
    ax.set_zlim(z_lo, z_hi)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(f"3D {lay.name}, {ALGO_LABEL[algo]}, trial {trial}", fontsize=10)
    ax2.set_ylim(z_lo - 0.5, z_hi + 0.5)
    ax2.set_xlabel("waypoint (index along the walk)")
    ax2.set_ylabel("height z (m)")
    ax2.set_title(f"height per waypoint (storey {zf:g}-{zc:g} m)", fontsize=10)
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=8)
    return _save(fig, path)


def replay_plot(aligned: dict[str, np.ndarray], truth: np.ndarray, path: str | os.PathLike[str],
                *, title: str) -> str:
    """Real trial: ground truth, and each trajectory after its Sim(2) alignment."""
    fig, ax = plt.subplots(figsize=(5.0, 7.0))
    ax.plot(truth[:, 0], truth[:, 1], "k-o", ms=3, lw=2, label="ground truth (AMCL)")
    colours = ["tab:green", "tab:red", "tab:purple", "tab:orange"]
    for (name, xy), c in zip(aligned.items(), colours, strict=False):
        ax.plot(xy[:, 0], xy[:, 1], "-o", ms=2.5, color=c, lw=1.2, label=name)
    ax.plot(*truth[0], "o", color="limegreen", ms=9, mec="k")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_xlabel("x (m, map frame)")
    ax.set_ylabel("y (m)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="best")
    return _save(fig, path)
