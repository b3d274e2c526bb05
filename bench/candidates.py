"""Optimisation candidates for the runtime, measured without editing it.

    python -m deeplocnet.bench.candidates            # table: runtime vs candidate, same run
    python -m deeplocnet.bench.candidates --json

The profile (``python -m deeplocnet.bench.profile pf``) puts the per-pair
NLOS draw of sc (Algorithm 1, the runtime's default) on top of every step
(k x N float32 normals, about 9 ns each). ``per_ap`` rows time the
runtime's other option, ``nlos_draw="per_ap"`` (one dn per AP and scan,
shared by the particles), against it on one filter (its measurement config
swapped between steps, the variants' steps interleaved, order rotating, so
the shared machine's load and the caches hit both alike) and give the
median ESS after an update with each. Other candidates:

- ``dr_major`` (adopted): the filters' LUT path gathers, per AP, the
  table's two lines at the AP's ``dr``; held de-major (the file's order),
  those are n_de values 2049 floats apart, dr-major (the runtime's since)
  one contiguous line. Same values.
- ``greater_equal`` (adopted): the hc / range-gate mask as ``np.greater_equal(p,
  0.5, out=t)`` into the float32 buffer instead of ``subtract`` +
  ``heaviside`` (heaviside has no SIMD loop; the comparison casts through
  numpy's 8192-element buffer, about 9 KiB traced, not a full-size
  temporary). Same values.
- ``lut256`` / ``lut512``: a smaller LUT tabulated from the same network
  (uniform in log1p, 0-200 m) instead of the shipped table: gathers from a
  table that fits in L2, a few MiB less to hold; the max error against the
  network on random pairs is reported for each table.
- ``learned_q``: ``mix`` with the classifier's learned NLOS range model
  (``nlos_model="learned"``) against the fixed q (the default), 3000 x 20, 2D.
- ``tiled``: the runtime's general LUT path over a few AP rows at a time
  (about 16k pairs), a proxy for tiling a step so its buffers stay in L2.
- ``lut.form`` (issue 17; ``thinned`` adopted): classifier forms side by
  side: memory held and the load's peak (tracemalloc), max error against
  network D (20k random pairs and 20k fine-grid cell centres), the filters'
  call and the 1-D call. Baseline: today's form, a frozen copy of the former
  filters' path (float32 2049 x 2049 held dr-major, ``np.log1p`` per pair).
- ``lut.log`` (adopted): that former path with ``np.log1p`` vs ``log(1 + d)``
  (float32 log1p has no SIMD loop here); the largest p_LOS difference.
- ``fs.chunk`` (adopted): FastSLAM's range update in one piece vs in chunks of
  AP rows (runtime.fastslam.CHUNK_PAIRS), with each filter's ``nbytes``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from collections.abc import Callable, Mapping
from dataclasses import replace
from typing import Any

import numpy as np

from deeplocnet.cli_support import guarded

F32 = np.float32


def interleaved(calls: Mapping[str, Callable[[int], Any]], rounds: int, warmup: int = 5) -> dict[str, float]:
    """Median CPU ms per variant, one call of each in turn, so a change of load hits all alike.

    Each call gets its own index (a filter step its own scan) and the order
    rotates every round, so no variant always follows the same one.
    """
    samples: dict[str, list[int]] = {k: [] for k in calls}
    names = list(calls)
    for r in range(warmup + rounds):
        order = names[r % len(names):] + names[:r % len(names)]     # rotate: no variant always goes last
        for j, name in enumerate(order):
            t0 = time.thread_time_ns()                               # CPU time: see timing.py
            calls[name](r * len(names) + j)                          # a fresh scan for every call
            if r >= warmup:
                samples[name].append(time.thread_time_ns() - t0)
    return {k: float(np.median(v)) / 1e6 for k, v in samples.items()}


def _row(rid: str, what: str, times: dict[str, float], name: str, **extra: Any) -> dict[str, Any]:
    return {"id": rid, "what": what, "runtime_ms": times["runtime"], "candidate_ms": times[name],
            "speedup": times["runtime"] / times[name], **extra}


def lut_rows(lut: Any, m: int, n: int, rounds: int) -> list[dict[str, Any]]:
    """The LUT's general path on (m, n) x (m, 1) in one call vs in tiles of AP rows."""
    rng = np.random.default_rng(5)
    de = (rng.random((m, n)) * 40).astype(F32)
    dr = np.broadcast_to((rng.random((m, 1)) * 40).astype(F32), (m, n))     # general path
    out = np.empty_like(de)
    rows_per_tile = max(1, 16_384 // n)

    def tiled(_i: int) -> None:
        for j in range(0, m, rows_per_tile):
            s = slice(j, j + rows_per_tile)
            lut.p_los(de[s], dr[s], out=out[s])
    times = interleaved({"runtime": lambda _i: lut.p_los(de, dr, out=out), "tiled": tiled}, rounds)
    return [_row(f"lut.m{m}.n{n}.tiled", f"p_los on {m} x {n}, tiles of {rows_per_tile} AP rows",
                 times, "tiled")]


def former_coord(lut: Any, axis: int, d: Any, u: Any, lo: Any) -> None:
    """A frozen copy of the runtime's ``LUTClassifier._coord`` as it was when ``dr_major`` was
    adopted (``lo`` <- the cell's lower node as a float, ``u`` <- position in the cell), from the
    table's public axes and transform: the baseline's arithmetic, whatever the runtime's becomes."""
    nodes = np.asarray(lut.de_axis if axis == 0 else lut.dr_axis, dtype=np.float64)
    t = np.log1p(nodes) if lut.transform == "log1p" else nodes
    t0, inv_h, n = F32(t[0]), F32(1.0 / np.diff(t).mean()), int(nodes.size)
    np.fmax(d, F32(0.0), out=u)
    if lut.transform == "log1p":
        np.log1p(u, out=u)
    u -= t0
    u *= inv_h
    np.clip(u, F32(0.0), F32(n - 1), out=u)
    np.floor(u, out=lo)
    np.minimum(lo, F32(n - 2), out=lo)
    u -= lo


def former_rows(lut: Any, table: Any, de: Any, dr: Any, out: Any, work: dict[str, Any]) -> None:
    """The filters' LUT path before the dr-major table: columns gathered from a de-major table.

    Kept as the baseline of the ``dr_major`` rows (a frozen copy of the former path, with
    :func:`former_coord` for the cell arithmetic: no private runtime method); ``table`` is the
    (n_de, n_dr) row-major table, ``work`` preallocated buffers, so only the memory layout differs.
    """
    k = de.shape[0]
    n_de = table.shape[0]
    v, lo_dr = np.empty(k, dtype=F32), np.empty(k, dtype=F32)   # per AP row: small temporaries
    former_coord(lut, 1, dr.reshape(k), v, lo_dr)
    iv = lo_dr.astype(np.intp)
    col, slope = work["col"][:n_de * k].reshape(n_de, k), work["slope"][:n_de * k].reshape(n_de, k)
    np.take(table, iv, axis=1, out=col, mode="clip")          # n_de values n_dr apart, per AP
    np.take(table, iv + 1, axis=1, out=slope, mode="clip")
    slope -= col
    slope *= v
    col += slope
    np.subtract(col[1:], col[:-1], out=slope[:-1])
    slope[-1] = 0.0
    fu, lo, g, node = work["fu"], work["lo"], work["g"], work["node"]
    former_coord(lut, 0, de, fu, lo)
    lo *= F32(k)
    lo += work["row_index"][:k]
    node[...] = lo
    np.take(col.reshape(-1), node, out=out, mode="clip")
    np.take(slope.reshape(-1), node, out=g, mode="clip")
    g *= fu
    out += g


def layout_rows(lut: Any, m: int, n: int, rounds: int) -> list[dict[str, Any]]:
    """The filters' LUT call: the former de-major column gathers vs the runtime's dr-major lines.

    As the ``mask`` row, adopted: the "runtime" column is the former code.
    A fresh ``dr`` per call (64 scans in turn), as a filter sees.
    """
    rng = np.random.default_rng(11)
    de = (rng.random((m, n)) * 40).astype(F32)
    drs = (rng.random((64, m, 1)) * 40).astype(F32)
    out, out_former = np.empty_like(de), np.empty_like(de)
    table = np.ascontiguousarray(lut.table)                    # de-major copy, for the baseline only
    n_de = table.shape[0]
    work = {"col": np.empty(m * n_de, F32), "slope": np.empty(m * n_de, F32), "fu": np.empty_like(de),
            "lo": np.empty_like(de), "g": np.empty_like(de), "node": np.empty(de.shape, np.intp),
            "row_index": np.arange(m, dtype=F32)[:, None]}
    lut.reserve(m * n, rows=m)
    former_rows(lut, table, de, drs[0], out_former, work)
    # the runtime takes log(1 + d) since issue 17 (lut.log rows): equal to float32 rounding, not bit for bit
    diff = float(np.abs(lut.p_los(de, drs[0], out=out) - out_former).max())
    times = interleaved({"runtime": lambda i: former_rows(lut, table, de, drs[i % 64], out_former, work),
                         "dr_major": lambda i: lut.p_los(de, drs[i % 64], out=out)}, rounds)
    return [_row(f"lut.rows.m{m}.n{n}.dr_major", f"filters' p_los on {m} x {n}, de-major -> dr-major table",
                 times, "dr_major", max_abs_diff=diff)]


def lut_size_rows(files: Any, lut: Any, rounds: int, m: int = 20, n: int = 3000) -> list[dict[str, Any]]:
    """The filters' LUT call with the LUT in use vs 256 x 256 and 512 x 512 tables of the same network."""
    from pathlib import Path

    from deeplocnet.bench.models import write_lut
    from deeplocnet.runtime import Classifier

    rng = np.random.default_rng(9)
    de = (rng.random((m, n)) * 40).astype(F32)
    dr = (rng.random((m, 1)) * 40).astype(F32)
    x = (rng.random((20_000, 2)) * 60).astype(F32)
    exact = Classifier.load(files.model).p_los(x[:, 0], x[:, 1])
    tables = {"runtime": lut}
    work = Path(tempfile.mkdtemp(prefix="deeplocnet-lut-"))
    for nodes in (256, 512):
        tables[f"lut{nodes}"] = Classifier.load(write_lut(files.model, work / f"lut{nodes}.npz", nodes=nodes))
    out = np.empty_like(de)
    for t in tables.values():
        t.reserve(m * n, m)
    err = {k: float(np.abs(t.p_los(x[:, 0], x[:, 1]) - exact).max()) for k, t in tables.items()}
    times = interleaved({k: (lambda _i, t=t: t.p_los(de, dr, out=out)) for k, t in tables.items()}, rounds)
    shape = "x".join(str(v) for v in lut.table.shape)
    return [_row(f"lut.size.{k}", f"filters' LUT call, {m} x {n}: {shape} table -> {k}", times, k,
                 table_mib_runtime=lut.stored.nbytes / 2**20, table_mib=tables[k].stored.nbytes / 2**20,
                 max_err_runtime=err["runtime"], max_err=err[k]) for k in ("lut256", "lut512")]


def fine_tables(lut: Any) -> tuple[Any, Any, Any]:
    """``lut``'s function at every node of its fine grid (the uniform grid its thinned axes are taken
    from; the axes themselves for a uniform file): axes in metres and the float64 table, one block
    of dr nodes at a time through the general path."""
    meta = lut.meta
    n_de, n_dr = meta.get("fine_grid", [lut.de_axis.size, lut.dr_axis.size])
    t = lut.transform

    def axis(d_max: float, n: int) -> Any:
        u = np.linspace(0.0, float(np.log1p(d_max)) if t == "log1p" else d_max, n)
        a = np.expm1(u) if t == "log1p" else u
        a[0], a[-1] = 0.0, d_max
        return a
    de_f, dr_f = axis(float(lut.de_axis[-1]), n_de), axis(float(lut.dr_axis[-1]), n_dr)
    table = np.empty((n_de, n_dr))
    for s in range(0, n_dr, 64):
        drs = dr_f[s:s + 64]
        table[:, s:s + 64] = lut.p_los(de_f[:, None].astype(F32), drs[None, :].astype(F32))
    return de_f, dr_f, table


def _write_form(path: Any, de_a: Any, dr_a: Any, p_los: Any, meta: dict[str, Any]) -> Any:
    np.savez_compressed(path, de_axis=de_a, dr_axis=dr_a, p_los=p_los, meta=np.array(json.dumps(meta)))
    return path


def _loaded(path: Any) -> tuple[Any, float, float]:
    """(classifier, MiB held after the load, MiB at the load's peak): tracemalloc."""
    import tracemalloc

    from deeplocnet.runtime import Classifier

    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        tracemalloc.reset_peak()
        clf = Classifier.load(path)
        held, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return clf, (held - base) / 2**20, (peak - base) / 2**20


def _former_work(m: int, n_de: int, de: Any) -> dict[str, Any]:
    return {"col": np.empty(m * n_de, F32), "slope": np.empty(m * n_de, F32), "fu": np.empty_like(de),
            "lo": np.empty_like(de), "g": np.empty_like(de), "node": np.empty(de.shape, np.intp),
            "row_offset": (np.arange(m) * n_de).astype(F32)[:, None]}


def former_rows_dr_major(axes: tuple[Any, Any], by_dr: Any, de: Any, dr: Any, out: Any, work: dict[str, Any],
                         log1p: bool = True) -> None:
    """A frozen copy of the runtime's filters' path as it was before issue 17 (a float32 table
    held dr-major, uniform log1p axes, ``np.log1p`` per pair), or with ``log(1 + d)``
    (``log1p=False``, the adopted arithmetic): the baseline of the ``lut.form`` and ``lut.log`` rows."""
    def coord(axis: int, d: Any, u: Any, lo: Any) -> None:
        t = np.log1p(np.asarray(axes[axis], dtype=np.float64))
        t0, inv_h, n = F32(t[0]), F32(1.0 / np.diff(t).mean()), t.size
        np.fmax(d, F32(0.0), out=u)
        if log1p:
            np.log1p(u, out=u)
        else:
            u += F32(1.0)
            np.log(u, out=u)
        u -= t0
        u *= inv_h
        np.clip(u, F32(0.0), F32(n - 1), out=u)
        np.floor(u, out=lo)
        np.minimum(lo, F32(n - 2), out=lo)
        u -= lo
    k, n_de = de.shape[0], by_dr.shape[1]
    v, lo_dr = np.empty(k, dtype=F32), np.empty(k, dtype=F32)
    coord(1, dr.reshape(k), v, lo_dr)
    iv = lo_dr.astype(np.intp)
    col, slope = work["col"][:k * n_de].reshape(k, n_de), work["slope"][:k * n_de].reshape(k, n_de)
    np.take(by_dr, iv, axis=0, out=col, mode="clip")
    np.take(by_dr, iv + 1, axis=0, out=slope, mode="clip")
    slope -= col
    slope *= v[:, None]
    col += slope
    fc, fs = work["col"][:k * n_de], work["slope"][:k * n_de]
    np.subtract(fc[1:], fc[:-1], out=fs[:-1])
    slope[:, -1] = 0.0
    fu, lo, g, node = work["fu"], work["lo"], work["g"], work["node"]
    coord(0, de, fu, lo)
    lo += work["row_offset"][:k]
    node[...] = lo
    np.take(col.reshape(-1), node, out=out, mode="clip")
    np.take(slope.reshape(-1), node, out=g, mode="clip")
    g *= fu
    out += g


def uniform_lut(lut: Any) -> Any:
    """``lut``'s function on its fine grid as a float32 LUTClassifier with uniform axes."""
    from pathlib import Path

    from deeplocnet.runtime import Classifier

    de_f, dr_f, fine = fine_tables(lut)
    meta = {"schema": 1, "kind": "lut", "axis_transform": lut.transform, "max_error": None}
    path = Path(tempfile.mkdtemp(prefix="deeplocnet-uniform-")) / "lut.npz"
    return Classifier.load(_write_form(path, de_f, dr_f, fine.astype(F32), meta))


def form_rows(files: Any, lut: Any, rounds: int, m: int = 20, n: int = 3000) -> list[dict[str, Any]]:
    """Classifier forms side by side (issue 17): memory held and at the load's peak (tracemalloc),
    max error against the network, the filters' call (m x n) and the 1-D call (m n pairs), timed
    interleaved. ``today``: the former runtime (float32 2049 x 2049 held dr-major, log1p per pair)
    on the fine grid's table; ``u16_fine``: the same table kept uint16; ``u16_1025``: every other
    node of it (uniform, 2 MiB); ``runtime``: the runtime on the LUT in use."""
    from pathlib import Path

    from deeplocnet.export.lut import evaluate, random_points

    work_dir = Path(tempfile.mkdtemp(prefix="deeplocnet-forms-"))
    de_f, dr_f, fine = fine_tables(lut)
    q = np.rint(np.clip(fine, 0, 1) * 65535).astype(np.uint16)
    meta = {"schema": 1, "kind": "lut", "axis_transform": lut.transform, "max_error": None}
    paths = {"today": _write_form(work_dir / "f32.npz", de_f, dr_f, (q / 65535.0).astype(F32), meta),
             "u16_fine": _write_form(work_dir / "u16.npz", de_f, dr_f, q, meta),
             "u16_1025": _write_form(work_dir / "u16_1025.npz", de_f[::2], dr_f[::2], q[::2, ::2], meta),
             "runtime": files.lut}
    loaded = {k: _loaded(p) for k, p in paths.items()}
    clfs = {k: v[0] for k, v in loaded.items()}
    # error: fresh random pairs over the LUT domain (half uniform in metres, half in log1p) and a
    # sample of the fine grid's cell centres (where bilinear error peaks), against network D
    from deeplocnet.runtime import Classifier
    net = Classifier.load(files.model)
    rde, rdr = random_points(float(lut.de_axis[-1]), float(lut.dr_axis[-1]), 20_000, 17)
    rng = np.random.default_rng(17)
    i, j = rng.integers(0, de_f.size - 1, 20_000), rng.integers(0, dr_f.size - 1, 20_000)
    cde = np.expm1(0.5 * (np.log1p(de_f[i]) + np.log1p(de_f[i + 1])))
    cdr = np.expm1(0.5 * (np.log1p(dr_f[j]) + np.log1p(dr_f[j + 1])))
    x_de, x_dr = np.concatenate([rde, cde]), np.concatenate([rdr, cdr])
    truth = evaluate(lambda a, b: net.p_los(a.astype(F32), b.astype(F32)), x_de, x_dr)
    err = {k: float(np.abs(c.predict_proba(x_de, x_dr)[:, 0] - truth).max()) for k, c in clfs.items()}
    # the filters' call; "today" through the frozen former path on its float32 table
    r = np.random.default_rng(9)
    de = (r.random((m, n)) * 40).astype(F32)
    drs = (r.random((64, m, 1)) * 40).astype(F32)
    out = np.empty_like(de)
    t = clfs["today"]
    by_dr = np.ascontiguousarray(t.stored.T)
    work = _former_work(m, de_f.size, de)
    for c in clfs.values():
        c.reserve(m * n, m)
    calls = {"today": lambda i: former_rows_dr_major((de_f, dr_f), by_dr, de, drs[i % 64], out, work)}
    calls.update({k: (lambda i, c=c: c.p_los(de, drs[i % 64], out=out))
                  for k, c in clfs.items() if k != "today"})
    rows_t = interleaved(calls, rounds)
    flat_de, flat_dr = de.ravel(), np.repeat(drs[0].ravel(), n)
    out1 = np.empty(m * n, F32)
    flat_t = interleaved({k: (lambda _i, c=c: c.p_los(flat_de, flat_dr, out=out1)) for k, c in clfs.items()},
                         max(10, rounds // 4))
    rows = []
    for k in ("u16_fine", "u16_1025", "runtime"):
        shape = "x".join(str(s) for s in clfs[k].stored.shape)
        rows.append({"id": f"lut.form.{k}", "what": f"{shape} {clfs[k].stored.dtype} vs today's float32",
                     "runtime_ms": rows_t["today"], "candidate_ms": rows_t[k],
                     "speedup": rows_t["today"] / rows_t[k], "flat_ms_runtime": flat_t["today"],
                     "flat_ms": flat_t[k], "held_mib_runtime": loaded["today"][1], "held_mib": loaded[k][1],
                     "load_peak_mib_runtime": loaded["today"][2], "load_peak_mib": loaded[k][2],
                     "max_err_runtime": err["today"], "max_err": err[k],
                     "nbytes_mib": clfs[k].nbytes / 2**20})
    return rows


def log_rows(lut: Any, rounds: int, m: int = 20, n: int = 3000) -> list[dict[str, Any]]:
    """The former filters' path with ``np.log1p`` per pair vs the same with ``log(1 + d)``."""
    de_f, dr_f, fine = fine_tables(lut)
    by_dr = np.ascontiguousarray(fine.T, dtype=F32)
    r = np.random.default_rng(9)
    de = (r.random((m, n)) * 40).astype(F32)
    drs = (r.random((64, m, 1)) * 40).astype(F32)
    outs = {True: np.empty_like(de), False: np.empty_like(de)}
    work = _former_work(m, de_f.size, de)
    diff = 0.0
    for i in range(64):
        for flag in (True, False):
            former_rows_dr_major((de_f, dr_f), by_dr, de, drs[i], outs[flag], work, log1p=flag)
        diff = max(diff, float(np.abs(outs[True] - outs[False]).max()))
    def call(flag: bool) -> Callable[[int], None]:
        return lambda i: former_rows_dr_major((de_f, dr_f), by_dr, de, drs[i % 64], outs[flag], work,
                                              log1p=flag)
    times = interleaved({f: call(f) for f in (True, False)}, rounds)
    return [{"id": f"lut.log.m{m}.n{n}", "what": f"filters' p_los on {m} x {n}: np.log1p -> log(1 + d)",
             "runtime_ms": times[True], "candidate_ms": times[False], "speedup": times[True] / times[False],
             "max_abs_diff": diff}]


def mask_rows(m: int, n: int, rounds: int) -> list[dict[str, Any]]:
    """The LOS mask: subtract + heaviside (the runtime) vs greater_equal into the float buffer."""
    p = np.random.default_rng(7).random((m, n)).astype(F32)
    t = np.empty_like(p)

    def heaviside(_i: int) -> None:
        np.subtract(p, F32(0.5), out=t)
        np.heaviside(t, F32(1.0), out=t)
    heaviside(0)
    same = bool(np.array_equal(t, np.greater_equal(p, F32(0.5)).astype(F32)))
    times = interleaved({"runtime": heaviside,
                         "greater_equal": lambda _i: np.greater_equal(p, F32(0.5), out=t)}, rounds)
    return [_row(f"mask.m{m}.n{n}.greater_equal", f"hc mask on {m} x {n}", times, "greater_equal",
                 same_values=same)]


def chunk_rows(lut: Any, rounds: int) -> list[dict[str, Any]]:
    """FastSLAM's range update in one piece (CHUNK_PAIRS unbounded) vs in chunks of AP rows (the
    runtime), two filters stepped alternately on the same scans."""
    from deeplocnet.bench.scenario import make_scenario
    from deeplocnet.bench.suite_filters import make_filter
    from deeplocnet.runtime import fastslam

    rows = []
    for m, dim in ((20, 2), (45, 3)):
        sc = make_scenario(m, dim)
        chunked = make_filter("fs", sc, 3000, "sc", lut)
        saved, fastslam.CHUNK_PAIRS = fastslam.CHUNK_PAIRS, 10**12
        try:
            whole = make_filter("fs", sc, 3000, "sc", lut)
        finally:
            fastslam.CHUNK_PAIRS = saved

        def step(f: Any, sc: Any = sc) -> Callable[[int], None]:
            def run(i: int) -> None:
                delta, rssi = sc.step(i)
                f.predict(delta)
                f.update(rssi)
            return run
        times = interleaved({"runtime": step(whole), "chunked": step(chunked)}, rounds)
        rows.append(_row(f"fs.chunk.sc.{dim}d.n3000.m{m}", f"FastSLAM step, one piece -> chunks of "
                         f"{len(chunked._pair[0])} AP rows", times, "chunked",
                         nbytes_mib_runtime=whole.nbytes / 2**20, nbytes_mib=chunked.nbytes / 2**20))
    return rows


def step_rows(kind: str, n: int, m: int, dim: int, lut: Any, rounds: int, mode: str = "sc"
              ) -> list[dict[str, Any]]:
    """One filter, its measurement config swapped between steps: the same buffers for every variant.

    ``sc``: the runtime's per-pair dn draw against ``per_ap``; ``mix``: the fixed
    q against the classifier's learned NLOS range model. Also the median ESS
    after an update with each config (60 steps, not interleaved).
    """
    from deeplocnet.bench.scenario import make_scenario
    from deeplocnet.bench.suite_filters import make_filter

    sc = make_scenario(m, dim)
    f = make_filter(kind, sc, n, mode, lut)
    if mode == "sc":
        name, what, cfg = "per_ap", "dn per AP", replace(f.measurement, nlos_draw="per_ap")
    else:
        name, what = "learned_q", "learned NLOS q"
        cfg = replace(f.measurement, nlos_model="learned", nlos_range=lut.nlos_range)
    configs = {"runtime": f.measurement, name: cfg}

    def variant(cfg: Any, g: Any = f) -> Callable[[int], None]:
        def step(i: int) -> None:
            g.measurement = cfg
            delta, rssi = sc.step(i)
            g.predict(delta)
            g.update(rssi)
        return step
    times = interleaved({k: variant(c) for k, c in configs.items()}, rounds)
    ess = {}
    for k, c in configs.items():
        fresh = make_filter(kind, sc, n, mode, lut)
        values = []
        for i in range(60):
            variant(c, fresh)(i)
            values.append(fresh.ess)
        ess[k] = float(np.median(values))
    cid = f"{kind}.{mode}.{dim}d.n{n}.m{m}"
    return [_row(f"step.{cid}.{name}", f"{cid} step, {what}", times, name,
                 ess_runtime=ess["runtime"], ess_candidate=ess[name])]


def run(configs: list[tuple[str, int, int, int]], lut: Any, rounds: int = 100, files: Any = None,
        ) -> list[dict[str, Any]]:
    rows = form_rows(files, lut, rounds) if files is not None else []
    rows += log_rows(lut, rounds)
    rows += lut_size_rows(files, lut, rounds) if files is not None else []
    for m, n in ((20, 3000), (20, 10_000)):
        rows += lut_rows(lut, m, n, rounds)
    uniform = uniform_lut(lut)          # the former layout's baseline needs uniform axes
    for m, n in ((20, 500), (20, 3000), (45, 3000)):
        rows += layout_rows(uniform, m, n, rounds)
    rows += mask_rows(20, 3000, rounds)
    rows += chunk_rows(lut, rounds)
    for kind, n, m, dim in configs:
        rows += step_rows(kind, n, m, dim, lut, rounds)
    if getattr(lut, "nlos_range", None) is not None:
        for kind in ("pf", "fs"):
            rows += step_rows(kind, 3000, 20, 2, lut, rounds, mode="mix")
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m deeplocnet.bench.candidates",
                                description=__doc__.splitlines()[0])
    p.add_argument("--json", action="store_true")
    p.add_argument("--rounds", type=int, default=100, help="timed calls per variant (interleaved)")
    args = p.parse_args(argv)

    def main_run() -> int:      # not `run`: that is the module's function, called below
        from deeplocnet.bench.context import Context

        ctx = Context(quick=False, threads=1, workdir=tempfile.mkdtemp(prefix="deeplocnet-cand-"))
        configs = [("pf", 3000, 20, 2), ("fs", 3000, 20, 2), ("pf", 3000, 45, 3), ("fs", 3000, 45, 3)]
        rows = run(configs, ctx.lut, rounds=args.rounds, files=ctx.files)
        if args.json:
            print(json.dumps(rows, indent=1))
            return 0
        print(f"{'id':40} {'runtime':>10} {'candidate':>10} {'speed-up':>9}")
        for r in rows:
            extra = f"  same values: {r['same_values']}" if "same_values" in r else ""
            if "max_err" in r:
                extra = (f"  table {r['table_mib_runtime']:.2f} -> {r['table_mib']:.2f} MiB, max err "
                         f"{r['max_err_runtime']:.4f} -> {r['max_err']:.4f}")
            if "held_mib" in r:
                extra = (f"  1-D {r['flat_ms_runtime']:.3f} -> {r['flat_ms']:.3f} ms, held "
                         f"{r['held_mib_runtime']:.2f} -> {r['held_mib']:.2f} MiB, load peak "
                         f"{r['load_peak_mib_runtime']:.2f} -> {r['load_peak_mib']:.2f} MiB, max err "
                         f"{r['max_err_runtime']:.5f} -> {r['max_err']:.5f}")
            if "nbytes_mib" in r:
                extra = f"  nbytes {r['nbytes_mib_runtime']:.2f} -> {r['nbytes_mib']:.2f} MiB"
            if "max_abs_diff" in r:
                extra = f"  max |p difference| {r['max_abs_diff']:.2e}"
            if "ess_runtime" in r:
                extra = f"  median ESS {r['ess_runtime']:.0f} -> {r['ess_candidate']:.0f}"
            print(f"{r['id']:40} {r['runtime_ms']:8.3f}ms {r['candidate_ms']:8.3f}ms "
                  f"{r['speedup']:8.2f}x{extra}")
        return 0

    return guarded(p.prog, main_run)


if __name__ == "__main__":
    sys.exit(main())
