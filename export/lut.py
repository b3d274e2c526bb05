"""``lut.npz``: p_LOS tabulated on a (de, dr) grid, so a filter step costs the same
whatever the network's size.

    meta = write_lut(model_or_checkpoint_or_fn, "lut.npz")   # grid chosen for 2e-3
    meta = write_lut(model, "lut.npz", grid=257, axis_transform="log1p")
    p = interpolate(de_axis, dr_axis, table, "log1p", de, dr)  # reference reader

Contract (docs/FORMATS.md): axes start at 0 and are uniform in the
transformed coordinate (``none`` or ``log1p``); p_LOS is bilinear in that
coordinate inside a cell and clamped outside the grid.

Domain: ``de`` in [0, 60] m (four times the paper's 15 m sensing range, so
building-scale distances are covered) and ``dr`` in [0, 1000] m (free-space
range of a -100 dBm reading at 0 dBm and 2.4 GHz is about 977 m; no phone
reports weaker). The grid is the one with the fewest nodes among the
``2^k + 1``-per-axis ladder (``n_de`` and ``n_dr`` may differ) whose max
error against the network is below ``SAFETY * tolerance`` (a square grid
that fails along one axis only has that axis doubled first). The error is
measured at every node of the grid refined twice (which holds every cell
centre and edge midpoint) and at 100,000 random points, half uniform in
metres and half uniform in log1p.

p_LOS is stored as uint16 (``round(p * 65535)``, at most 7.6e-6 off) in a
compressed npz, and the error is measured on those stored values.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deeplocnet.export._io import atomic_path, jsonable
from deeplocnet.export.source import TRANSFORMS, ExportModel, load_source
from deeplocnet.progress import bar

# the format's uint16 scale and schema number, defined once in the runtime
from deeplocnet.runtime.classifier import P_STEPS, SCHEMA

DE_MAX_M = 60.0
DR_MAX_M = 1000.0
TOLERANCE = 2e-3
SAFETY = 0.8  # choose a grid at 80 % of the bound, so other random points stay under it
# each refines the previous by 2; 2049 (16 MB in memory) is a last resort, tried only if 1025 fails
GRID_SIZES = (17, 33, 65, 129, 257, 513, 1025, 2049)
# thin_grid's threshold for the shipped default (issue 17): 2049 x 2049 -> 1288 x 1272 nodes
# (3.1 MiB as uint16, 16 MiB before as float32), max error 1.48e-3 measured as for any grid
THIN_THRESHOLD = 7e-4
N_RANDOM = 100_000
BATCH = 32_768  # rows per forward pass: keeps network D's activations near 130 MB

PLos = Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[Any]]


@dataclass
class Grid:
    """A tabulated grid and its measured error."""

    axis_transform: str
    de_axis: NDArray[np.float64]
    dr_axis: NDArray[np.float64]
    p_los: NDArray[np.uint16]  # as stored: see quantise()
    max_error: float
    error_at: tuple[float, float]
    n_points: int
    # (de nodes, dr nodes, p_LOS) of the twice-refined grid, while choosing
    refined: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]] | None = None
    # thinned axes (thin_grid): the node count of the uniform grid their nodes are taken from
    fine_grid: tuple[int, int] | None = None


def as_predictor(source: Any) -> tuple[PLos, dict[str, Any]]:
    """``(fn(de, dr) -> p_LOS, source meta)`` from a model, checkpoint, path or callable."""
    if callable(source) and not isinstance(source, ExportModel):

        def fn(de: NDArray[np.float64], dr: NDArray[np.float64]) -> NDArray[Any]:
            p = np.asarray(source(de, dr))
            return p[:, 0] if p.ndim == 2 else p

        return fn, {}
    model = load_source(source)
    try:  # torch's matmul is about twice numpy's here; both agree to ~1e-6
        import torch

        from deeplocnet.export.torch_model import folded_module
    except ImportError:  # pragma: no cover - numpy alone works, just slower
        from deeplocnet.export.npz import predict_proba

        def fn_model(de: NDArray[np.float64], dr: NDArray[np.float64]) -> NDArray[Any]:
            return predict_proba(model, de, dr)[:, 0]
    else:
        module = folded_module(model)

        def fn_model(de: NDArray[np.float64], dr: NDArray[np.float64]) -> NDArray[Any]:
            x = torch.from_numpy(np.stack([de, dr], axis=1).astype(np.float32))
            with torch.inference_mode():
                return module(x)[:, 0].numpy()

    meta = dict(model.meta)
    meta["parameters"] = model.parameters
    return fn_model, meta


def evaluate(fn: PLos, de: ArrayLike, dr: ArrayLike, desc: str | None = None) -> NDArray[np.float64]:
    """``fn`` over flat inputs in batches of ``BATCH``, as float64; ``desc``: a progress bar."""
    de_a = np.asarray(de, dtype=np.float64).ravel()
    dr_a = np.asarray(dr, dtype=np.float64).ravel()
    out = np.empty(de_a.size)
    with bar(total=de_a.size if desc else None, desc=desc or "", unit="pt", disable=not desc) as b:
        for s in range(0, de_a.size, BATCH):
            out[s : s + BATCH] = np.asarray(fn(de_a[s : s + BATCH], dr_a[s : s + BATCH]), dtype=np.float64)
            b.update(min(BATCH, de_a.size - s))
    return out


def quantise(p: NDArray[Any]) -> NDArray[np.uint16]:
    """p_LOS as stored in ``lut.npz``: ``round(p * 65535)`` as uint16."""
    return np.rint(np.clip(p, 0.0, 1.0) * P_STEPS).astype(np.uint16)


def stored_p(table: NDArray[Any]) -> NDArray[np.float64]:
    """The p_LOS a stored ``p_los`` means: uint16 scaled by 1/65535, floats as they are."""
    if table.dtype.kind == "f":
        return np.asarray(table, dtype=np.float64)
    if table.dtype.kind == "u" and table.dtype.itemsize == 2:
        return np.asarray(table, dtype=np.float64) / P_STEPS
    raise ValueError(f"p_los has dtype {table.dtype}, must be uint16 or floating point")


def forward(transform: str, d: ArrayLike) -> NDArray[np.float64]:
    return np.log1p(d) if transform == "log1p" else np.asarray(d, dtype=np.float64)


def inverse(transform: str, u: ArrayLike) -> NDArray[np.float64]:
    return np.expm1(u) if transform == "log1p" else np.asarray(u, dtype=np.float64)


def make_axis(d_max: float, n: int, transform: str) -> NDArray[np.float64]:
    """``n`` nodes from 0 to ``d_max`` metres, uniform in the ``transform`` coordinate."""
    if transform not in TRANSFORMS:
        raise ValueError(f"axis_transform == {transform!r}, must be one of {TRANSFORMS}")
    if not (n >= 2 and d_max > 0):
        raise ValueError(f"grid n == {n}, d_max == {d_max}: need n >= 2 and d_max > 0")
    axis = inverse(transform, np.linspace(0.0, float(forward(transform, np.float64(d_max))), n))
    axis[0], axis[-1] = 0.0, d_max
    return axis


def tabulate(
    fn: PLos, de_axis: NDArray[np.float64], dr_axis: NDArray[np.float64], desc: str | None = None
) -> NDArray[np.float64]:
    """p_LOS at every node, shape ``(len(de_axis), len(dr_axis))``, float64."""
    de, dr = np.meshgrid(de_axis, dr_axis, indexing="ij")
    label = desc or f"lut {de_axis.size}x{dr_axis.size}"
    return evaluate(fn, de, dr, desc=label).reshape(de.shape)


def refine(
    fn: PLos,
    de_f: NDArray[np.float64],
    dr_f: NDArray[np.float64],
    table: NDArray[np.float64],
    desc: str,
) -> NDArray[np.float64]:
    """p_LOS on the twice-refined axes ``(de_f, dr_f)``, reusing ``table`` at the even nodes.

    A ``2n - 1`` axis uniform in the transformed coordinate holds the ``n``
    axis's nodes at its even indices, so only the other three quarters of the
    refined nodes (edge midpoints and cell centres) need the network.
    """
    out = np.empty((de_f.size, dr_f.size))
    out[::2, ::2] = table
    de_m, dr_m = np.meshgrid(de_f[1::2], dr_f, indexing="ij")  # odd rows: every column
    de_e, dr_e = np.meshgrid(de_f[::2], dr_f[1::2], indexing="ij")  # even rows: odd columns
    values = evaluate(fn, np.concatenate([de_m.ravel(), de_e.ravel()]),
                      np.concatenate([dr_m.ravel(), dr_e.ravel()]), desc=desc)
    out[1::2, :] = values[: de_m.size].reshape(de_m.shape)
    out[::2, 1::2] = values[de_m.size :].reshape(de_e.shape)
    return out


def interpolate(
    de_axis: NDArray[np.float64],
    dr_axis: NDArray[np.float64],
    table: NDArray[Any],
    transform: str,
    de: ArrayLike,
    dr: ArrayLike,
) -> NDArray[np.float64]:
    """Bilinear in the transformed coordinate, clamped: the reference LUT reader.

    ``table`` is p_LOS or a stored ``p_los`` (uint16 is scaled: :func:`stored_p`).
    Cells are found by ``searchsorted`` on the axes in metres (the runtime
    uses arithmetic instead), so the two readers are independent.
    """
    t = stored_p(np.asarray(table))
    wi, i = _cell(de_axis, transform, np.asarray(de, dtype=np.float64).ravel())
    wj, j = _cell(dr_axis, transform, np.asarray(dr, dtype=np.float64).ravel())
    lo = t[i, j] + wj * (t[i, j + 1] - t[i, j])
    hi = t[i + 1, j] + wj * (t[i + 1, j + 1] - t[i + 1, j])
    out: NDArray[np.float64] = lo + wi * (hi - lo)
    return out


def _cell(
    axis: NDArray[np.float64], transform: str, d: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
    d = np.clip(d, axis[0], axis[-1])
    i = np.clip(np.searchsorted(axis, d, side="right") - 1, 0, axis.size - 2)
    u0, u1 = forward(transform, axis[i]), forward(transform, axis[i + 1])
    return np.clip((forward(transform, d) - u0) / (u1 - u0), 0.0, 1.0), i


def random_points(
    de_max: float, dr_max: float, n: int, seed: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``n`` points: half uniform in metres, half uniform in log1p (dense near 0)."""
    rng = np.random.default_rng(seed)
    h = n // 2
    de = np.concatenate([rng.uniform(0, de_max, h), np.expm1(rng.uniform(0, np.log1p(de_max), n - h))])
    dr = np.concatenate([rng.uniform(0, dr_max, h), np.expm1(rng.uniform(0, np.log1p(dr_max), n - h))])
    return de, dr


def choose_grid(
    fn: PLos,
    *,
    de_max: float = DE_MAX_M,
    dr_max: float = DR_MAX_M,
    tolerance: float = TOLERANCE,
    grid: int | tuple[int, int] | None = None,
    axis_transform: str | None = None,
    n_random: int = N_RANDOM,
    seed: int = 0,
) -> Grid:
    """The smallest grid (fewest nodes) within ``SAFETY * tolerance``.

    Square ``2^k + 1`` grids are tried in increasing size for each transform;
    a candidate is measured on the random points first (cheap) and only then
    on its twice-refined grid. The first square grid that passes is shrunk
    along either axis where it can be, for free: every coarser ladder grid's
    nodes and refined nodes are a subset of the ones already evaluated.
    With ``grid`` (``N`` or ``(n_de, n_dr)``) and/or ``axis_transform``
    fixed, only those are tried. If nothing passes, the most accurate grid
    is returned; the caller compares its ``max_error`` with the bound.
    """
    if grid is not None:
        shape = (grid, grid) if isinstance(grid, int) else (int(grid[0]), int(grid[1]))
        if min(shape) < 2:
            raise ValueError(f"--lut-grid == {grid}, must be >= 2")
    transforms = (axis_transform,) if axis_transform else ("log1p", "none")
    target = SAFETY * tolerance
    pts = random_points(de_max, dr_max, n_random, seed)
    rand = (*pts, evaluate(fn, *pts))
    best: Grid | None = None
    for transform in transforms:
        if grid is not None:
            g = _full(fn, transform, de_max, dr_max, shape, rand)
            best = g if best is None or g.max_error < best.max_error else best
            continue
        nodes: NDArray[np.float64] | None = None  # the previous level's refined table
        for n in GRID_SIZES:
            if best is not None and best.max_error <= target and n * n >= best.p_los.size:
                break  # this transform cannot beat the grid already found
            de_a, dr_a = make_axis(de_max, n, transform), make_axis(dr_max, n, transform)
            table = nodes if nodes is not None and nodes.shape == (n, n) else None
            if table is None:
                table = tabulate(fn, de_a, dr_a)
            quick = _measure(transform, de_a, dr_a, table, None, rand)
            if quick.max_error > target and n != GRID_SIZES[-1]:
                nodes = None
                continue  # fails on the random points already: no need to refine
            g = _full(fn, transform, de_max, dr_max, (n, n), rand, table)
            if g.max_error > target and n != GRID_SIZES[-1]:
                g = _grow_one_axis(fn, g, target, rand) or g
            if g.max_error <= target:
                g = _shrink(g, target, rand)
                if best is None or best.max_error > target or g.p_los.size < best.p_los.size:
                    best = g
                break
            if best is None or best.max_error > target and g.max_error < best.max_error:
                best = g
            nodes = g.refined[2] if g.refined is not None else None
    assert best is not None
    best.refined = None  # drop the big evaluation cache
    return best


def _full(
    fn: PLos,
    transform: str,
    de_max: float,
    dr_max: float,
    shape: tuple[int, int],
    rand: tuple[NDArray[np.float64], ...],
    table: NDArray[np.float64] | None = None,
) -> Grid:
    """Tabulate (unless given) and measure at the twice-refined nodes and ``rand``."""
    de_a, dr_a = make_axis(de_max, shape[0], transform), make_axis(dr_max, shape[1], transform)
    if table is None:
        table = tabulate(fn, de_a, dr_a)
    # the grid refined twice: its nodes are this grid's nodes, edge midpoints, cell centres
    de_f = make_axis(de_max, 2 * shape[0] - 1, transform)
    dr_f = make_axis(dr_max, 2 * shape[1] - 1, transform)
    fine = (de_f, dr_f, refine(fn, de_f, dr_f, table, f"lut {shape[0]}x{shape[1]} check"))
    return _measure(transform, de_a, dr_a, table, fine, rand)


def _grow_one_axis(fn: PLos, g: Grid, target: float, rand: tuple[NDArray[np.float64], ...]) -> Grid | None:
    """Refine only the axis whose edge midpoints are off, if the other is fine.

    At an edge midpoint bilinear interpolation is the mean of two nodes, so
    each axis's own error is read off the refined table for free. Doubling
    one axis evaluates half the nodes that doubling both would.
    """
    assert g.refined is not None
    de_f, dr_f, fine = g.refined
    table = fine[::2, ::2]
    err_de = float(np.abs(fine[1::2, ::2] - 0.5 * (table[:-1] + table[1:])).max())
    err_dr = float(np.abs(fine[::2, 1::2] - 0.5 * (table[:, :-1] + table[:, 1:])).max())
    if (err_de > target) == (err_dr > target):
        return None  # both axes (or, oddly, neither) need it: the square ladder step
    t = g.axis_transform
    if err_dr > target:  # (n_de, 2 n_dr - 1) nodes; refined: (2 n_de - 1, 4 n_dr - 3)
        dr_r = make_axis(float(dr_f[-1]), 2 * dr_f.size - 1, t)
        refined = np.empty((de_f.size, dr_r.size))
        refined[:, ::2] = fine
        refined[:, 1::2] = tabulate(fn, de_f, dr_r[1::2])
        de_a, dr_a, nodes, axes = g.de_axis, dr_f, fine[::2, :], (de_f, dr_r)
    else:
        de_r = make_axis(float(de_f[-1]), 2 * de_f.size - 1, t)
        refined = np.empty((de_r.size, dr_f.size))
        refined[::2, :] = fine
        refined[1::2, :] = tabulate(fn, de_r[1::2], dr_f)
        de_a, dr_a, nodes, axes = de_f, g.dr_axis, fine[:, ::2], (de_r, dr_f)
    c = _measure(t, de_a, dr_a, nodes, (axes[0], axes[1], refined), rand)
    return c if c.max_error <= target else None


def _shrink(g: Grid, target: float, rand: tuple[NDArray[np.float64], ...]) -> Grid:
    """The ladder sub-grid of ``g`` with the fewest nodes still within ``target``."""
    assert g.refined is not None
    de_f, dr_f, fine = g.refined
    n_de, n_dr = g.p_los.shape
    best = g
    for a in [n for n in GRID_SIZES if n <= n_de and (n_de - 1) % (n - 1) == 0]:
        for b in [n for n in GRID_SIZES if n <= n_dr and (n_dr - 1) % (n - 1) == 0]:
            if a * b >= best.p_los.size:
                continue
            sa, sb = (n_de - 1) // (a - 1), (n_dr - 1) // (b - 1)
            sub = (de_f[::sa], dr_f[::sb], fine[::sa, ::sb])  # the sub-grid's refined nodes
            de_a, dr_a = make_axis(de_f[-1], a, g.axis_transform), make_axis(dr_f[-1], b, g.axis_transform)
            c = _measure(g.axis_transform, de_a, dr_a, fine[:: 2 * sa, :: 2 * sb], sub, rand)
            if c.max_error <= target:
                best = c
    return best


def thin_axis(table: NDArray[np.float64], threshold: float) -> NDArray[np.intp]:
    """Indices of a subset of axis 0's nodes: greedy, each cell as wide as linear
    interpolation between its end nodes reproduces every dropped node (at every node of
    the other axis) within ``threshold``. First and last nodes are kept."""
    n = table.shape[0]
    keep, s = [0], 0
    while s < n - 1:
        e = s + 1
        while e + 1 < n:  # try widening the cell [s, e] to [s, e + 1]
            c = e + 1
            f = (np.arange(s, c + 1) - s)[:, None] / (c - s)
            if np.abs(table[s] + f * (table[c] - table[s]) - table[s : c + 1]).max() > threshold:
                break
            e = c
        keep.append(e)
        s = e
    return np.asarray(keep, dtype=np.intp)


def thin_grid(fn: PLos, g: Grid, threshold: float, rand: tuple[NDArray[np.float64], ...],
              desc: str | None = None) -> Grid:
    """``g`` (a uniform grid) with each axis thinned by :func:`thin_axis`, measured again.

    The kept nodes are nodes of ``g``'s axes, so the table needs no new network
    evaluations; the thinned axes are nodes of a ``g.p_los.shape`` grid uniform in
    the transformed coordinate (meta ``fine_grid``, docs/FORMATS.md). The error is
    measured as for any grid: at the thinned grid refined twice (its cell centres
    and edge midpoints) and at ``rand``.
    """
    p = stored_p(g.p_los)
    i_de, i_dr = thin_axis(p, threshold), thin_axis(p.T, threshold)
    de_a, dr_a = g.de_axis[i_de], g.dr_axis[i_dr]
    t = g.axis_transform
    de_f, dr_f = (inverse(t, np.sort(np.concatenate([forward(t, a), 0.5 * (forward(t, a)[1:]
                                                     + forward(t, a)[:-1])]))) for a in (de_a, dr_a))
    de_f[0], dr_f[0] = 0.0, 0.0
    de_f[-1], dr_f[-1] = de_a[-1], dr_a[-1]
    fine = (de_f, dr_f, tabulate(fn, de_f, dr_f, desc=desc or f"lut {de_a.size}x{dr_a.size} check"))
    out = _measure(t, de_a, dr_a, p[np.ix_(i_de, i_dr)], fine, rand)
    out.p_los = g.p_los[np.ix_(i_de, i_dr)]          # the stored values, not re-quantised
    out.fine_grid = (int(g.p_los.shape[0]), int(g.p_los.shape[1]))
    out.refined = None
    return out


def _measure(
    transform: str,
    de_a: NDArray[np.float64],
    dr_a: NDArray[np.float64],
    table: NDArray[np.float64],
    fine: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]] | None,
    rand: tuple[NDArray[np.float64], ...],
) -> Grid:
    """Max |LUT - network| over ``rand`` and, if given, the refined nodes ``fine``."""
    q = quantise(table)  # measure the table as stored
    p = stored_p(q)
    best, at, count = -1.0, (0.0, 0.0), 0
    parts: list[tuple[NDArray[np.float64], ...]] = [rand]
    if fine is not None:  # row blocks of the refined grid: bounded memory at 4097^2 nodes
        step = max(1, 2_000_000 // fine[1].size)
        for r in range(0, fine[0].size, step):
            mde, mdr = np.meshgrid(fine[0][r : r + step], fine[1], indexing="ij")
            parts.append((mde.ravel(), mdr.ravel(), fine[2][r : r + step].ravel()))
    for de_p, dr_p, truth in parts:
        err = np.abs(interpolate(de_a, dr_a, p, transform, de_p, dr_p) - truth)
        k = int(np.argmax(err))
        count += err.size
        if err[k] > best:
            best, at = float(err[k]), (float(de_p[k]), float(dr_p[k]))
    return Grid(transform, de_a, dr_a, q, best, at, count, fine)


def lut_arrays(g: Grid, source_meta: dict[str, Any], tolerance: float) -> dict[str, Any]:
    """The arrays of ``lut.npz`` for a measured grid."""
    meta = {
        "schema": SCHEMA,
        "kind": "lut",
        "quantity": "p_LOS",
        "axis_transform": g.axis_transform,
        "max_error": g.max_error,
        "max_error_at": list(g.error_at),
        "error_points": g.n_points,
        "tolerance": tolerance,
        "de_max": float(g.de_axis[-1]),
        "dr_max": float(g.dr_axis[-1]),
        "shape": list(g.p_los.shape),
        **({"fine_grid": list(g.fine_grid)} if g.fine_grid is not None else {}),
        "units": str(source_meta.get("units", "m")),
        "source": jsonable(source_meta),
    }
    return {
        "de_axis": g.de_axis.astype(np.float64),
        "dr_axis": g.dr_axis.astype(np.float64),
        "p_los": np.ascontiguousarray(g.p_los, dtype=np.uint16),
        "meta": np.array(json.dumps(jsonable(meta), sort_keys=True)),
    }


def write_lut(
    source: Any,
    path: str | os.PathLike[str],
    *,
    de_max: float = DE_MAX_M,
    dr_max: float = DR_MAX_M,
    tolerance: float = TOLERANCE,
    grid: int | tuple[int, int] | None = None,
    axis_transform: str | None = None,
    source_meta: dict[str, Any] | None = None,
    seed: int = 0,
    strict: bool = True,
    thin: float | None = None,
) -> dict[str, Any]:
    """Tabulate ``source`` and write ``lut.npz`` (compressed, uint16) atomically; return its ``meta``.

    ``thin``: then thin the chosen grid's axes (:func:`thin_grid`, this threshold; the
    shipped default used ``THIN_THRESHOLD``), kept only if its measured error is still
    within ``SAFETY * tolerance``.

    ``source``: an :class:`ExportModel`, a checkpoint dict, a ``.pt``/``.npz``
    path, or ``fn(de, dr) -> p_LOS (n,) or probs (n, 2)`` (then pass
    ``source_meta``, the model's meta). With ``strict`` a grid whose error
    exceeds ``tolerance`` raises ``ValueError`` and nothing is written.
    """
    if not (de_max > 0 and dr_max > 0 and tolerance > 0):
        raise ValueError(f"de_max == {de_max}, dr_max == {dr_max}, tolerance == {tolerance}: must be > 0")
    fn, meta = as_predictor(source)
    g = choose_grid(
        fn,
        de_max=de_max,
        dr_max=dr_max,
        tolerance=tolerance,
        grid=grid,
        axis_transform=axis_transform,
        seed=seed,
    )
    if thin is not None and g.max_error <= tolerance:
        pts = random_points(de_max, dr_max, N_RANDOM, seed)
        t = thin_grid(fn, g, thin, (*pts, evaluate(fn, *pts)))
        g = t if t.max_error <= SAFETY * tolerance else g
    if strict and g.max_error > tolerance:
        raise ValueError(
            f"lut: best grid {g.p_los.shape[0]}x{g.p_los.shape[1]} ({g.axis_transform}) "
            f"has max error {g.max_error:.3g} > {tolerance:g}; pass a larger --lut-grid"
        )
    arrays = lut_arrays(g, source_meta if source_meta is not None else meta, tolerance)
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        np.savez_compressed(f, **arrays)
    out: dict[str, Any] = json.loads(str(arrays["meta"]))
    return out


def thin_file(src: str | os.PathLike[str], out: str | os.PathLike[str], model: Any,
              threshold: float = THIN_THRESHOLD, seed: int = 0) -> dict[str, Any]:
    """Thin an existing uniform ``lut.npz`` of ``model`` (:func:`thin_grid`) into ``out``; its meta.

    How the shipped default was made from its 2049 x 2049 table (issue 17; about 10 minutes
    of network evaluations on a loaded 2-core machine)::

        python -c "from deeplocnet.export.lut import thin_file; thin_file('old_lut.npz',
                   'default_lut.npz', 'runtime/models/default_model.npz')"

    The table's values are kept; only the error measurement evaluates the network.
    """
    with np.load(src, allow_pickle=False) as z:
        de_a, dr_a, q = z["de_axis"], z["dr_axis"], z["p_los"]
        meta = json.loads(str(z["meta"]))
    if "fine_grid" in meta:
        raise ValueError(f"{src}: already thinned (meta fine_grid)")
    g = Grid(meta["axis_transform"], de_a, dr_a, q, float(meta["max_error"]),
             tuple(meta.get("max_error_at", (0.0, 0.0))), int(meta.get("error_points", 0)))
    fn, _ = as_predictor(model)
    pts = random_points(float(de_a[-1]), float(dr_a[-1]), N_RANDOM, seed)
    t = thin_grid(fn, g, threshold, (*pts, evaluate(fn, *pts)))
    arrays = lut_arrays(t, meta.get("source", {}), float(meta.get("tolerance", TOLERANCE)))
    new = json.loads(str(arrays["meta"]))
    new["thinned_from"] = {"shape": list(q.shape), "threshold": threshold, "max_error": meta["max_error"],
                           "error_points": meta.get("error_points")}
    arrays["meta"] = np.array(json.dumps(jsonable(new), sort_keys=True))
    with atomic_path(out) as tmp, open(tmp, "wb") as f:
        np.savez_compressed(f, **arrays)
    return new
