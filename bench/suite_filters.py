"""Filter step latency: ParticleFilter and FastSLAM, predict + update, against both baselines.

    run(ctx)    # rows pf.<mode>.<dim>d.n<N>.m<M>, fs..., ref.pf..., ref.fs...

One step is ``predict(delta)`` then ``update(rssi)`` on a scan where every
AP is heard (see scenario.py), resampling included when the ESS asks for it
(so p90 shows it). The classifier is the LUT, as the runtime is meant to be
used. The runtime and its reference are timed interleaved (blocks of steps
in turn, see timing.py), so the ratio survives a change of load. Each
runtime row carries ``x_ref`` (reference / runtime, CPU-time medians) and,
for hc / sc, ``x_paper``: the paper's design, N x M network-D calls at the
measured per-pair CPU cost (``paper.pair_call``), over the runtime's. The
paper figure is an extrapolation from a sample of calls and a lower bound
(the filter's own arithmetic is left out).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

from deeplocnet.bench.context import Context
from deeplocnet.bench.reference import ReferenceFilter
from deeplocnet.bench.scenario import Scenario, make_scenario
from deeplocnet.bench.timing import Plan, time_interleaved

PARTICLES = (500, 1000, 3000, 10_000)
APS = (9, 20, 45)
DIMS = (2, 3)
MODES = ("nc", "hc", "sc")
KINDS = ("pf", "fs")
# quick mode: the budgeted configuration in every mode, plus the corners
QUICK = [(3000, 20, 2, m) for m in MODES] + [(3000, 45, 3, "sc"), (1000, 9, 2, "sc"), (10_000, 20, 2, "sc")]
FILTER_KW: dict[str, Any] = {"measurement_std": 5.0, "motion_std": 0.4, "initial_std": 1.0, "seed": 0}
AP_STD_M = 3.0


def config_id(kind: str, n: int, m: int, dim: int, mode: str) -> str:
    return f"{kind}.{mode}.{dim}d.n{n}.m{m}"


def grid(quick: bool) -> Iterator[tuple[int, int, int, str]]:
    if quick:
        yield from QUICK
        return
    for dim in DIMS:
        for m in APS:
            for n in PARTICLES:
                for mode in MODES:
                    yield n, m, dim, mode


def ids(quick: bool = False) -> list[str]:
    return [f"{pre}{config_id(k, *c)}" for c in grid(quick) for k in KINDS for pre in ("", "ref.")]


def make_filter(kind: str, sc: Scenario, n: int, mode: str, classifier: Any) -> Any:
    """The runtime filter for one configuration (LUT classifier, benchmark settings)."""
    from deeplocnet.runtime import FastSLAM, ParticleFilter

    kw = dict(FILTER_KW, n_particles=n, mode=mode, classifier=classifier, initial_position=sc.start)
    if kind == "fs":
        return FastSLAM(sc.aps, ap_std=AP_STD_M, **kw)
    return ParticleFilter(sc.aps, **kw)


def make_reference(kind: str, sc: Scenario, n: int, mode: str, classifier: Any) -> ReferenceFilter:
    return ReferenceFilter(sc.aps, n_particles=n, mode=mode, classifier=classifier, slam=kind == "fs",
                           ap_std=AP_STD_M, measurement_std=FILTER_KW["measurement_std"],
                           motion_std=FILTER_KW["motion_std"], initial_position=sc.start)


def _stepper(f: Any, sc: Scenario) -> Callable[[int], None]:
    def step(i: int) -> None:
        delta, rssi = sc.step(i)
        f.predict(delta)
        f.update(rssi)
    return step


def run(ctx: Context) -> None:
    scenarios: dict[tuple[int, int], Scenario] = {}
    ref_plan = Plan(warmup=2, min_runs=5, max_runs=100, min_time=0.2, max_time=1.0)
    if ctx.quick:
        ref_plan = ref_plan.scaled(0.5)
    pair = ctx.row("paper.pair_call")
    pair_ms = pair.get("cpu_median_ms") if pair else None
    for n, m, dim, mode in grid(ctx.quick):
        sc = scenarios.setdefault((m, dim), make_scenario(m, dim))
        for kind in KINDS:
            cid = config_id(kind, n, m, dim, mode)
            name = "ParticleFilter" if kind == "pf" else "FastSLAM"
            steps: dict[str, Callable[[int], None]] = {}
            plans: dict[str, Plan] = {}
            if ctx.wanted(cid):
                try:
                    steps[cid], plans[cid] = _stepper(make_filter(kind, sc, n, mode, ctx.lut), sc), ctx.plan
                except Exception as exc:  # a runtime bug must not hide the other rows
                    ctx.record(cid, group="filter", label=name, skipped=f"raised {type(exc).__name__}: {exc}")
            if ctx.wanted("ref." + cid):
                steps["ref." + cid] = _stepper(make_reference(kind, sc, n, mode, ctx.lut), sc)
                plans["ref." + cid] = ref_plan
            if not steps:
                continue
            ctx.log(f"step {' + '.join(steps)}")
            try:
                stats = time_interleaved(steps, plans)
            except Exception as exc:
                for sid in steps:
                    ctx.record(sid, group="filter", label=name, skipped=f"raised {type(exc).__name__}: {exc}")
                continue
            row = ref = None
            if cid in stats:
                row = ctx.record(cid, group="filter", label=f"{name} {mode} {dim}D, {n} x {m} APs",
                                 kind=kind, mode=mode, dim=dim, particles=n, aps=m, **stats[cid].as_dict())
                if pair_ms is not None and mode != "nc":
                    row["paper_ms"] = pair_ms * n * m
                    row["x_paper"] = row["paper_ms"] / row["cpu_median_ms"]
            if "ref." + cid in stats:
                ref = ctx.record("ref." + cid, group="reference",
                                 label=f"reference {name} {mode} {dim}D, {n} x {m}", kind=kind, mode=mode,
                                 dim=dim, particles=n, aps=m, **stats["ref." + cid].as_dict())
            if row is not None and ref is not None:
                row["x_ref"] = ref["cpu_median_ms"] / row["cpu_median_ms"]
