"""Optimisation candidates for the runtime, measured without editing it.

    python -m deeplocnet.bench.candidates            # table: step time with each candidate
    python -m deeplocnet.bench.candidates --json

The profile (``python -m deeplocnet.bench.profile pf``) puts two lines on top
of every sc step: the per-pair NLOS draw ``rng.standard_normal(out=t)``
(k x N float32 normals) and ``LUTClassifier.p_los``, whose ``dr`` coordinate
is computed on the broadcast (k, N) shape although ``dr`` has one value per
AP. Each candidate is plugged in through the filters' public parameters:

- ``ColumnLUT`` (a ``Classifier``): interpolate the table along ``dr`` once
  per AP (k rows of n_de nodes), then one linear interpolation along ``de``
  per pair: 2 gathers instead of 4, no (k, N) work on ``dr``. Bilinear
  interpolation is separable, so the result is the same to float32 rounding.
- ``PooledNormals`` (a ``Generator``): large float32 ``standard_normal``
  requests are served from a pool drawn once (4 x the request), at a random
  offset: a copy instead of a draw. (Drawing ``dn`` once per AP and scan
  instead, shared by all particles, costs k draws and also removes noise from
  the weights that says nothing about the particle; that changes the model,
  so it is the runtime owner's call. It is not measured here.)
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from collections.abc import Callable
from functools import partial
from typing import Any

import numpy as np
from deeplocnet.bench.timing import Plan, time_calls
from numpy.typing import NDArray

F32 = np.float32
POOL_MIN = 4096       # requests smaller than this are drawn as usual


class ColumnLUT:
    """p_LOS from a loaded ``LUTClassifier``, interpolating along ``dr`` per distinct ``dr`` row."""

    def __init__(self, lut: Any) -> None:
        self.lut, self.meta = lut, lut.meta
        self.table = np.ascontiguousarray(lut.table, dtype=F32)
        self.log = lut.transform == "log1p"
        tr = np.log1p if self.log else (lambda a: a)
        self.t0 = [float(tr(lut.de_axis[0])), float(tr(lut.dr_axis[0]))]
        self.inv = [1.0 / float(np.diff(tr(ax)).mean()) for ax in (lut.de_axis, lut.dr_axis)]

    def _rows(self, dr: NDArray[Any]) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """Per distinct dr: the table interpolated along dr (k, n_de) and its slope along de."""
        n_de, n_dr = self.table.shape
        v = np.fmax(np.asarray(dr, dtype=np.float64).ravel(), 0.0)
        v = (np.log1p(v) if self.log else v) - self.t0[1]
        v = np.clip(v * self.inv[1], 0.0, n_dr - 1)
        iv = np.minimum(np.floor(v), n_dr - 2).astype(np.intp)
        fv = (v - iv).astype(F32)[:, None]
        col = self.table[:, iv].T * (1 - fv) + self.table[:, iv + 1].T * fv      # (k, n_de)
        slope = np.zeros_like(col)
        slope[:, :-1] = col[:, 1:] - col[:, :-1]
        return np.ascontiguousarray(col), slope

    def p_los(self, de: NDArray[Any], dr: NDArray[Any], out: NDArray[np.float32] | None = None) -> Any:
        de, dr = np.asarray(de), np.asarray(dr)
        if de.ndim != 2 or dr.shape != (de.shape[0], 1):
            return self.lut.p_los(de, dr, out=out)        # only the filters' (k, N) x (k, 1) case
        n_de = self.table.shape[0]
        col, slope = self._rows(dr)
        u = np.fmax(de, F32(0.0), dtype=F32)
        if self.log:
            np.log1p(u, out=u)
        u -= F32(self.t0[0])
        u *= F32(self.inv[0])
        np.clip(u, F32(0.0), F32(n_de - 1), out=u)
        lo = np.floor(u)
        np.minimum(lo, F32(n_de - 2), out=lo)
        u -= lo
        lo += (np.arange(de.shape[0], dtype=F32) * F32(n_de))[:, None]     # row offset per AP
        node = lo.astype(np.intp)
        out = np.empty(de.shape, F32) if out is None else out
        np.take(col.ravel(), node, out=out, mode="clip")
        g = np.take(slope.ravel(), node, mode="clip")
        g *= u
        out += g
        return out

    def predict_proba(self, de: Any, dr: Any) -> Any:
        return self.lut.predict_proba(de, dr)


class PooledNormals(np.random.Generator):
    """A Generator whose large float32 ``standard_normal(out=...)`` copies from a pre-drawn pool."""

    def __init__(self, seed: int = 0) -> None:
        super().__init__(np.random.PCG64(seed))
        self._pool = np.empty(0, dtype=F32)

    def standard_normal(self, size: Any = None, dtype: Any = np.float64, out: Any = None) -> Any:
        if out is None or np.dtype(dtype) != F32 or out.size < POOL_MIN or not out.flags.c_contiguous:
            return super().standard_normal(size=size, dtype=dtype, out=out)
        if self._pool.size < 4 * out.size:
            self._pool = super().standard_normal(4 * out.size, dtype=F32)
        start = int(self.integers(0, self._pool.size - out.size + 1))
        np.copyto(out.reshape(-1), self._pool[start:start + out.size])
        return out


def _filter(kind: str, sc: Any, n: int, clf: Any, rng: np.random.Generator | None) -> Any:
    from deeplocnet.bench.suite_filters import make_filter

    f = make_filter(kind, sc, n, "sc", clf)
    if rng is not None:
        f.rng = rng          # the filters draw everything from self.rng
    return f


def _stepper(kind: str, sc: Any, n: int, clf: Any, gen: np.random.Generator | None) -> Callable[[int], None]:
    f = _filter(kind, sc, n, clf, gen)

    def step(i: int) -> None:
        delta, rssi = sc.step(i)
        f.predict(delta)
        f.update(rssi)
    return step


def interleaved(steps: dict[str, Callable[[int], None]], rounds: int, warmup: int = 5) -> dict[str, float]:
    """Median ms per variant, one step of each in turn, so a load change hits all alike."""
    samples: dict[str, list[int]] = {k: [] for k in steps}
    for i in range(warmup + rounds):
        for name, step in steps.items():
            t0 = time.perf_counter_ns()
            step(i)
            if i >= warmup:
                samples[name].append(time.perf_counter_ns() - t0)
    return {k: float(np.median(v)) / 1e6 for k, v in samples.items()}


def run(
    configs: list[tuple[str, int, int, int]], lut: Any, plan: Plan, rounds: int = 60,
) -> list[dict[str, Any]]:
    from deeplocnet.bench.scenario import make_scenario

    rows = []
    col = ColumnLUT(lut)
    for kind, n, m, dim in configs:
        sc = make_scenario(m, dim)
        rng = np.random.default_rng(5)
        de = (rng.random((m, n)) * 40).astype(F32)
        dr = (rng.random((m, 1)) * 40).astype(F32)
        base = lut.p_los(de, dr).copy()
        err = float(np.abs(col.p_los(de, dr) - base).max())
        cid = f"{kind}.sc.{dim}d.n{n}.m{m}"
        out = np.empty_like(de)
        t_lut = time_calls(partial(lut.p_los, de, dr, out=out), plan).median_ms
        t_col = time_calls(partial(col.p_los, de, dr, out=out), plan).median_ms
        rows.append({"id": f"lut.{cid}", "what": f"p_los on {m} x {n}", "runtime_ms": t_lut,
                     "candidate_ms": t_col, "speedup": t_lut / t_col, "max_abs_diff": err})
        variants = {"runtime": (lut, None), "ColumnLUT": (col, None), "PooledNormals": (lut, PooledNormals()),
                    "both": (col, PooledNormals())}
        times = interleaved({k: _stepper(kind, sc, n, *v) for k, v in variants.items()}, rounds)
        for name in ("ColumnLUT", "PooledNormals", "both"):
            rows.append({"id": f"step.{cid}.{name}", "what": f"{cid} step with {name}",
                         "runtime_ms": times["runtime"], "candidate_ms": times[name],
                         "speedup": times["runtime"] / times[name]})
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m deeplocnet.bench.candidates",
                                description=__doc__.splitlines()[0])
    p.add_argument("--json", action="store_true")
    p.add_argument("--rounds", type=int, default=60, help="timed steps per variant (interleaved)")
    args = p.parse_args(argv)
    from deeplocnet.bench.context import Context

    ctx = Context(quick=False, threads=1, workdir=tempfile.mkdtemp(prefix="deeplocnet-cand-"))
    configs = [("pf", 3000, 20, 2), ("fs", 3000, 20, 2), ("pf", 3000, 45, 3), ("fs", 3000, 45, 3)]
    rows = run(configs, ctx.lut, Plan(warmup=5, min_runs=30, max_runs=300, min_time=0.5, max_time=2.0),
               rounds=args.rounds)
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    print(f"{'id':40} {'runtime':>10} {'candidate':>10} {'speed-up':>9}")
    for r in rows:
        extra = f"  max |diff| {r['max_abs_diff']:.1e}" if "max_abs_diff" in r else ""
        print(f"{r['id']:40} {r['runtime_ms']:8.3f}ms {r['candidate_ms']:8.3f}ms {r['speedup']:8.2f}x{extra}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
