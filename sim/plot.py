"""Pictures of a layout: walls by slab, APs, one AP's RSSI heat map and LOS region (paper Fig. 5).

    fig = plot_layout(lay, resolution=0.2)      # a matplotlib Figure; AP: default_ap(lay)
    save_layout_png(lay, "layout.png", ap=1, noisy=True, seed=0)   # ap: 0-based, drawn as AP2

The heat map is the mean RSSI of the multi-wall model at receiver height
(``noisy=True``: one scan with a correlated shadowing field and fading);
cells below the sensitivity floor are left blank. The AP's exact LOS region
is outlined and lightly hatched. matplotlib is imported inside the functions.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from deeplocnet.sim.layout import Layout
from deeplocnet.sim.propagation import PropagationParams, Propagator
from deeplocnet.sim.trajectory import rx_height_range

__all__ = ["default_ap", "plot_layout", "save_layout_png", "rssi_map"]

_SLAB_COLOURS = ["#4d4d4d", "#b5651d", "#1f77b4", "#2ca02c", "#9467bd", "#8c564b", "#e377c2",
                 "#17becf", "#bcbd22", "#d62728"]


def rssi_map(
    lay: Layout, *, ap: int = 0, resolution: float = 0.2, z: float | None = None,
    params: PropagationParams | None = None, noisy: bool = False, seed: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(xs, ys, rssi (ny, nx) dBm with NaN = not heard, los (ny, nx)) on a grid at height z."""
    if not 0 <= ap < lay.n_aps:
        raise ValueError(f"ap == {ap!r}, {lay.name} has {lay.n_aps} AP(s)")
    if not resolution > 0:
        raise ValueError(f"resolution == {resolution!r}, must be > 0")
    (x0, y0), (x1, y1) = lay.bbox
    # Keep the picture to at most ~250k cells.
    res = max(resolution, float(np.sqrt((x1 - x0) * (y1 - y0) / 250_000)))
    xs = np.arange(x0 + res / 2, x1, res)
    ys = np.arange(y0 + res / 2, y1, res)
    h = rx_height_range(lay, dim=2, z=z)[0]
    gx, gy = np.meshgrid(xs, ys)
    rx = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, h)])
    prop = Propagator(lay, params)
    links = prop.links(rx)
    if noisy:
        rng = np.random.default_rng(seed)
        rssi = prop.finish(links, rng, prop.shadowing_field(rng)(rx))
    else:
        p = prop.params
        m = links.mean_rssi_dbm
        rssi = np.where(m >= p.sensitivity_dbm, m, np.nan)
    shape = gx.shape
    return xs, ys, rssi[:, ap].reshape(shape), links.los[:, ap].reshape(shape)


def default_ap(lay: Layout) -> int:
    """Index of the first AP inside the plan's bounding box (else 0): one with a LOS region to draw.

    TA-Office's AP1 stands outside the building (y = -1 m), where the exact
    test finds no LOS cell at receiver height; AP2 is inside.
    """
    (x0, y0), (x1, y1) = lay.bbox
    inside = [k for k, p in enumerate(lay.ap_pos)
              if x0 < p[0] < x1 and y0 < p[1] < y1]
    return inside[0] if inside else 0


def plot_layout(
    lay: Layout, *, ap: int | None = None, resolution: float = 0.2,
    params: PropagationParams | None = None, noisy: bool = False, seed: int = 0,
    heatmap: bool = True, ax: Any = None,
) -> Any:
    """Draw ``lay`` (walls by slab, APs, RSSI of AP ``ap``, its LOS region); returns the Figure.

    ``ap`` is a 0-based index into ``lay.ap_pos`` (the figure labels it with
    its name, ``AP{ap + 1}``); ``None``: :func:`default_ap`.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)

    ap = default_ap(lay) if ap is None else ap
    fig, ax = _figure(lay, ax)
    handles: list[Any] = []
    if heatmap and lay.n_aps:
        handles += _draw_heatmap(fig, ax, lay, ap, resolution, params, noisy, seed)
    handles += _draw_walls(ax, lay)
    if lay.n_aps:
        handles += _draw_aps(ax, lay, ap)
    _frame(ax, lay, ap, noisy, handles)
    fig.tight_layout()
    return fig


def _figure(lay: Layout, ax: Any) -> tuple[Any, Any]:
    """A figure sized to the plan's aspect, or the given axes' figure."""
    import matplotlib.pyplot as plt

    if ax is not None:
        return ax.figure, ax
    (x0, y0), (x1, y1) = lay.bbox
    w, h = x1 - x0, y1 - y0
    width = 11.0
    return plt.subplots(figsize=(width, max(3.5, min(9.0, width * h / max(w, 1e-6) + 1.2))))


def _draw_heatmap(fig: Any, ax: Any, lay: Layout, ap: int, resolution: float,
                  params: PropagationParams | None, noisy: bool, seed: int) -> list[Any]:
    """RSSI of AP ``ap`` as an image with a colour bar, its LOS region veiled and outlined."""
    from matplotlib.patches import Patch

    xs, ys, rssi, los = rssi_map(lay, ap=ap, resolution=resolution, params=params, noisy=noisy,
                                 seed=seed)
    res = xs[1] - xs[0] if xs.size > 1 else resolution
    ext = (xs[0] - res / 2, xs[-1] + res / 2, ys[0] - res / 2, ys[-1] + res / 2)
    finite = rssi[np.isfinite(rssi)]
    lo, hi = (np.percentile(finite, [1, 99.5]) if finite.size else (-100.0, -30.0))
    im = ax.imshow(rssi, origin="lower", extent=ext, cmap="viridis", interpolation="nearest",
                   aspect="equal", vmin=lo, vmax=hi)
    fig.colorbar(im, ax=ax, shrink=0.85, label=f"RSSI of {lay.ap_names[ap]} (dBm)")
    if los.any():
        # LOS cells: a translucent white veil with a hatch, outlined in white.
        ax.contourf(xs, ys, los.astype(float), levels=[0.5, 1.5], colors=["white"],
                    alpha=0.35, hatches=["//"])
        if not los.all():
            ax.contour(xs, ys, los.astype(float), levels=[0.5], colors="white", linewidths=1.0)
    label = f"LOS region of {lay.ap_names[ap]} (exact test)" + ("" if los.any() else ": empty")
    return [Patch(facecolor="white", edgecolor="grey", hatch="//", alpha=0.6, label=label)]


def _draw_walls(ax: Any, lay: Layout) -> list[Any]:
    """Walls by slab (solid at the map's height, faint otherwise), doors, openings; legend handles."""
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D

    handles: list[Any] = []
    h = rx_height_range(lay, dim=2)[0]
    stand = (lay.seg_z[:, 0] <= h) & (lay.seg_z[:, 1] >= h)
    names = sorted(set(lay.slab[lay.blocks & ~lay.is_door].tolist()))
    for k, name in enumerate(names):
        m = (lay.slab == name) & lay.blocks & ~lay.is_door
        col = _SLAB_COLOURS[k % len(_SLAB_COLOURS)]
        mats = "+".join(lay.slabs[name].materials)
        loss = float(lay.slab_loss_db(name, float(lay.ap_freq_mhz[0]) if lay.n_aps else 2437.0))
        if (m & stand).any():
            ax.add_collection(LineCollection(lay.seg_xy[m & stand], colors=col, linewidths=2.5))
        if (m & ~stand).any():
            ax.add_collection(LineCollection(lay.seg_xy[m & ~stand], colors=col, linewidths=1.0,
                                             alpha=0.35))
        handles.append(Line2D([], [], color=col, lw=2.5, label=f"{name} ({mats}, {loss:.1f} dB)"))
    if (lay.blocks & ~lay.is_door & ~stand).any():
        handles.append(Line2D([], [], color="grey", lw=1.0, alpha=0.35,
                              label=f"wall not at {h:.1f} m (other storey or lower)"))
    doors = lay.is_door & lay.blocks
    if doors.any():
        ax.add_collection(LineCollection(lay.seg_xy[doors], colors="#ff7f0e", linewidths=2.5,
                                         linestyles="dashed"))
        handles.append(Line2D([], [], color="#ff7f0e", lw=2.5, ls="--", label="door (walkable)"))
    if lay.is_opening.any():
        ax.add_collection(LineCollection(lay.seg_xy[lay.is_opening], colors="#aaaaaa",
                                         linewidths=1.0, linestyles="dotted"))
        handles.append(Line2D([], [], color="#aaaaaa", lw=1, ls=":", label="opening (AIR)"))
    return handles


def _draw_aps(ax: Any, lay: Layout, ap: int) -> list[Any]:
    """Every AP as a red triangle with its name; AP ``ap`` (the heat map's) in bold red."""
    from matplotlib.lines import Line2D

    ax.scatter(lay.ap_pos[:, 0], lay.ap_pos[:, 1], marker="^", s=90, c="red",
               edgecolors="black", zorder=5)
    for k, (p, n) in enumerate(zip(lay.ap_pos, lay.ap_names, strict=True)):
        ax.annotate(n, p[:2], xytext=(4, 4), textcoords="offset points", fontsize=8,
                    color="black" if k != ap else "red", weight="bold" if k == ap else None,
                    bbox={"boxstyle": "round,pad=0.15", "fc": "white", "alpha": 0.7, "lw": 0})
    return [Line2D([], [], marker="^", color="red", mec="black", ls="", label="AP")]


def _frame(ax: Any, lay: Layout, ap: int, noisy: bool, handles: list[Any]) -> None:
    """Limits covering the plan and every AP, equal aspect, labels in metres, title, legend."""
    (x0, y0), (x1, y1) = lay.bbox
    allx = np.concatenate([[x0, x1], lay.ap_pos[:, 0]]) if lay.n_aps else np.array([x0, x1])
    ally = np.concatenate([[y0, y1], lay.ap_pos[:, 1]]) if lay.n_aps else np.array([y0, y1])
    pad = 0.03 * max(float(np.ptp(allx)), float(np.ptp(ally)), 1.0)
    ax.set_xlim(allx.min() - pad, allx.max() + pad)
    ax.set_ylim(ally.min() - pad, ally.max() + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    kind = "one scan" if noisy else "mean"
    ax.set_title(f"{lay.name}: walls by slab, APs, {kind} RSSI and LOS region"
                 + (f" of {lay.ap_names[ap]}" if lay.n_aps else ""))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.18, 1.0), fontsize=8,
              frameon=False)


def save_layout_png(lay: Layout, path: str | os.PathLike[str], *, dpi: int = 120,
                    **kwargs: Any) -> None:
    """``plot_layout`` to a PNG file at ``path``."""
    import matplotlib.pyplot as plt

    fig = plot_layout(lay, **kwargs)
    fig.savefig(os.fspath(path), dpi=dpi, bbox_inches="tight")
    plt.close(fig)
