"""The real-data filter step (issue 13): pose state + floor map + dB likelihood, against the plain step.

    run(ctx)    # rows real.pf.sc.2d.n3000.m20 (and .fs), with x_plain = plain / this step

One step is ``predict(delta)`` then ``update(rssi)`` on the scenario of
suite_filters (60 m x 40 m, every AP heard), with the filter built as
``replay --map`` builds it: ``pose=True``, a ``FloorMap`` of that floor at
0.2 m with interior walls every 10 m (2 m doors; 300 x 200 cells) and a soft
wall penalty, ``likelihood="db"`` with the device offset marginalised
(Student-t, 4 dof). The plain filter of the same size is timed interleaved
with it, so ``x_plain`` survives a change of load. The walk of the scenario
crosses walls now and then: those steps pay the penalty and the resampling
it triggers, as in a building.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from deeplocnet.bench.context import Context
from deeplocnet.bench.scenario import FLOOR_M, Scenario, make_scenario
from deeplocnet.bench.suite_filters import FILTER_KW, _stepper, make_filter
from deeplocnet.bench.timing import time_interleaved

CONFIGS = [("pf", 3000, 20, "sc"), ("fs", 3000, 20, "sc")]
RESOLUTION_M = 0.2


def config_id(kind: str, n: int, m: int, mode: str) -> str:
    return f"real.{kind}.{mode}.2d.n{n}.m{m}"


def ids() -> list[str]:
    return [config_id(*c) for c in CONFIGS]


def floor_map() -> Any:
    """The scenario's floor with walls every 10 m in x and y, a 2 m door in the middle of each."""
    from deeplocnet.runtime import FloorMap

    w, h = (int(round(v / RESOLUTION_M)) for v in FLOOR_M[:2])
    occ = np.zeros((h, w), dtype=bool)
    door = int(round(2.0 / RESOLUTION_M))
    for x in range(int(10 / RESOLUTION_M), w, int(10 / RESOLUTION_M)):
        occ[:, x] = True
        for y0 in range(0, h, int(10 / RESOLUTION_M)):
            mid = y0 + int(5 / RESOLUTION_M)
            occ[mid - door // 2: mid + door // 2, x] = False
    for y in range(int(10 / RESOLUTION_M), h, int(10 / RESOLUTION_M)):
        occ[y, :] = True
        for x0 in range(0, w, int(10 / RESOLUTION_M)):
            mid = x0 + int(5 / RESOLUTION_M)
            occ[y, mid - door // 2: mid + door // 2] = False
    return FloorMap(occ, resolution=RESOLUTION_M)


def make_real_filter(kind: str, sc: Scenario, n: int, mode: str, classifier: Any, fm: Any) -> Any:
    from deeplocnet.runtime import FastSLAM, ParticleFilter

    kw = dict(FILTER_KW, n_particles=n, mode=mode, classifier=classifier, initial_position=sc.start,
              pose=True, heading_std=0.05, floor_map=fm, wall_penalty=10.0, likelihood="db",
              ref_dbm=-40.0, path_loss_exponent=2.0, db_std=7.0, db_dof=4.0, device_offset="marginal",
              offset_std_db=20.0)
    if kind == "fs":
        return FastSLAM(sc.aps, ap_std=3.0, **kw)
    return ParticleFilter(sc.aps, **kw)


def run(ctx: Context) -> None:
    fm = None
    for kind, n, m, mode in CONFIGS:
        cid = config_id(kind, n, m, mode)
        if not ctx.wanted(cid):
            continue
        sc = make_scenario(m, 2)
        fm = fm or floor_map()
        steps: dict[str, Callable[[int], None]] = {}
        try:
            steps[cid] = _stepper(make_real_filter(kind, sc, n, mode, ctx.lut, fm), sc)
            steps["plain"] = _stepper(make_filter(kind, sc, n, mode, ctx.lut), sc)
            ctx.log(f"step {cid} + the plain {kind}")
            stats = time_interleaved(steps, {cid: ctx.plan, "plain": ctx.plan})
        except Exception as exc:  # a runtime bug must not hide the other rows
            ctx.record(cid, group="real", label=cid, skipped=f"raised {type(exc).__name__}: {exc}")
            continue
        name = "ParticleFilter" if kind == "pf" else "FastSLAM"
        row = ctx.record(cid, group="real", kind=kind, mode=mode, particles=n, aps=m,
                         label=f"{name} {mode} 2D, {n} x {m} APs, pose + floor map + dB likelihood",
                         **stats[cid].as_dict())
        row["plain_cpu_median_ms"] = stats["plain"].cpu_median_ms
        row["x_plain"] = stats["plain"].cpu_median_ms / row["cpu_median_ms"]
