"""Classifier latency: LUT, numpy MLP, onnxruntime (1 and 2 threads), torch; batch 1, 64, 60,000.

    run(ctx)      # appends rows classifier.<backend>.b<batch> and paper.pair_call

60,000 pairs is one filter step of 3000 particles x 20 APs. Inputs are raw
metres, uniform in [0, 40) for ``de`` and ``dr``; ``lut_rows`` is the call
the filters make, ``de`` (k APs, N particles) against one ``dr`` per AP
(20 x 3000 for 60,000 pairs). The LUT's scratch is reserved first, as the
filters do. onnxruntime runs with
spinning off (a phone app must not burn a core waiting); torch uses
``--threads`` intra-op threads. Missing torch / onnxruntime skip their rows
with a note; the runtime itself never imports them.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from deeplocnet.bench.context import Context
from deeplocnet.bench.timing import Plan, time_calls

BATCHES = (1, 64, 60_000)
ROWS = {1: 1, 64: 4, 60_000: 20}   # lut_rows: the filters' (k APs, N particles) x (k, 1) call
BACKENDS = {
    "lut": "LUT (numpy, bilinear), 1-D pairs",
    "lut_rows": "LUT, filter call (k, N) x (k, 1)",
    "mlp": "numpy MLP (network D)",
    "ort1": "onnxruntime, 1 intra-op thread",
    "ort2": "onnxruntime, 2 intra-op threads",
    "torch": "torch (threads = --threads)",
}


def ids() -> list[str]:
    return [f"classifier.{b}.b{n}" for b in BACKENDS for n in BATCHES] + ["paper.pair_call"]


def _callers(ctx: Context, backend: str) -> Callable[[np.ndarray, np.ndarray], Callable[[], Any]]:
    """A factory: inputs (de, dr) -> a zero-argument call to time."""
    if backend.startswith("lut"):
        reserve = getattr(ctx.lut, "reserve", None)   # scratch sized up front, as the filters do

        def lut_call(de: np.ndarray, dr: np.ndarray) -> Callable[[], Any]:
            if backend == "lut_rows":
                k = ROWS[de.size]
                de, dr = de.reshape(k, -1), dr[:k, None]
            if callable(reserve):
                reserve(de.size, de.shape[0] if de.ndim == 2 else 0)
            out = np.empty_like(de)
            return lambda: ctx.lut.p_los(de, dr, out=out)
        return lut_call
    if backend == "mlp":
        return lambda de, dr: (lambda: ctx.mlp.p_los(de, dr))
    if backend.startswith("ort"):
        from deeplocnet.bench.models import ort_session

        sess = ort_session(ctx.files.arrays, threads=int(backend[3:]))

        def ort_call(de: np.ndarray, dr: np.ndarray) -> Callable[[], Any]:
            x = np.stack([de, dr], axis=1)
            return lambda: sess.run(["probs"], {"input": x})
        return ort_call
    import torch

    from deeplocnet.bench.models import torch_module

    torch.set_num_threads(ctx.threads)
    mod = torch_module(ctx.files.arrays)

    def torch_call(de: np.ndarray, dr: np.ndarray) -> Callable[[], Any]:
        x = torch.from_numpy(np.stack([de, dr], axis=1))

        def call() -> Any:
            with torch.inference_mode():
                return mod(x)
        return call
    return torch_call


def _plan(ctx: Context, batch: int, backend: str) -> Plan:
    if batch >= 10_000 and not backend.startswith("lut"):   # network D on 60k pairs: about a second in numpy
        if ctx.quick:   # one run; the backend is already warm from the smaller batches
            return Plan(warmup=0, min_runs=1, max_runs=1, min_time=0.0, max_time=60.0)
        return Plan(warmup=1, min_runs=5, max_runs=5, min_time=0.0, max_time=3.0)
    return ctx.plan


def run(ctx: Context) -> None:
    rng = np.random.default_rng(1)
    inputs = {n: (rng.random(n, dtype=np.float32) * 40, rng.random(n, dtype=np.float32) * 40)
              for n in BATCHES}
    for backend, label in BACKENDS.items():
        wanted = [n for n in BATCHES if ctx.wanted(f"classifier.{backend}.b{n}")]
        if not wanted:
            continue
        try:
            factory = _callers(ctx, backend)
        except ImportError as exc:
            for n in wanted:
                ctx.record(f"classifier.{backend}.b{n}", group="classifier", label=f"{label}, batch {n}",
                           skipped=f"not installed ({exc.name})")
            continue
        for n in wanted:
            ctx.log(f"classifier {backend} batch {n}")
            stats = time_calls(factory(*inputs[n]), _plan(ctx, n, backend))
            ctx.record(f"classifier.{backend}.b{n}", group="classifier", label=f"{label}, batch {n}",
                       pairs=n, per_pair_us=stats.median_ms * 1e3 / n, **stats.as_dict())
    if ctx.wanted("paper.pair_call"):
        from deeplocnet.bench.reference import paper_pair_call

        ctx.log("paper design: one network-D call per pair")
        de, dr = inputs[64]
        stats = time_calls(lambda: paper_pair_call(ctx.mlp, float(de[0]), float(dr[0])),
                           Plan(warmup=20, min_runs=200, max_runs=2000, min_time=0.2, max_time=1.0))
        ctx.record("paper.pair_call", group="classifier",
                   label="paper: network D (numpy) called for one pair", pairs=1, **stats.as_dict())
