"""Labelled (de, dr, LOS) datasets from one or many layouts, on every core.

    pairs = simulate_pairs(lay, 100_000, rng, dim=2)                 # one layout, one process
    pairs, report = simulate_dataset([lay1, lay2], 10_000_000, seed=0, workers=2)
    save_pairs("data.npz", pairs)                                    # deeplocnet.sim.dataset

Each receiver position (uniform over the plan, or the waypoints of the
paper's random walks with ``sampler="walk"``) is scanned against every AP
of its layout (``propagation.Propagator``); every heard AP (and, with
``max_range_m``, only those that close) gives one pair:

    de        true 3D distance receiver-AP (m)
    rssi_dbm  simulated reading (whole dBm)
    dr        distance from rssi_dbm through ``runtime.RangingModel`` with the
              AP's tx power and frequency and the model's exponent (FSPL by default)
    los       exact 3D label (or the paper's Bresenham label, ``labels="bresenham"``:
              plan-view grid for dim 2, voxels for dim 3)

Uniform receivers draw independent shadowing per link (their positions are
independent, so correlation would not show); walks see a correlated
``ShadowingField`` along each walk (one field per batch, each walk at its own
random far-away offset, so walks are unrelated). Work is split into fixed chunks, each with its
own child of ``SeedSequence(seed)``, so the result depends on the seed, not
on the number of workers.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from deeplocnet.executor import Executor, run_tasks
from deeplocnet.runtime.ranging import RangingModel
from deeplocnet.sim.dataset import LabelledPairs
from deeplocnet.sim.labels import OccupancyGrid, label_agreement
from deeplocnet.sim.layout import Layout
from deeplocnet.sim.propagation import PropagationParams, Propagator
from deeplocnet.sim.trajectory import (
    WalkGrid,
    random_positions,
    random_walks,
    rx_height_range,
)

__all__ = ["simulate_pairs", "simulate_dataset", "usable", "SAMPLERS", "LABELS"]

SAMPLERS = ("uniform", "walk")
LABELS = ("exact", "bresenham")
CHUNK_PAIRS = 250_000


def usable(lay: Layout) -> str | None:
    """Why ``lay`` cannot give data (None when it can)."""
    if lay.n_aps == 0:
        return "no access points"
    if lay.n_walls == 0 or not lay.blocks.any():
        return "no walls (every pair would be LOS)"
    return None


@dataclass
class _Chunk:
    rx: NDArray[np.float64]
    ap_index: NDArray[np.int64]
    de: NDArray[np.float64]
    dr: NDArray[np.float64]
    rssi: NDArray[np.float64]
    los: NDArray[np.bool_]
    drawn_links: int
    heard_links: int


def _check(dim: int, sampler: str, labels: str, max_range_m: float | None) -> None:
    if dim not in (2, 3):
        raise ValueError(f"dim == {dim!r}, must be 2 or 3")
    if sampler not in SAMPLERS:
        raise ValueError(f"sampler == {sampler!r}, must be one of {', '.join(SAMPLERS)}")
    if labels not in LABELS:
        raise ValueError(f"labels == {labels!r}, must be one of {', '.join(LABELS)}")
    if max_range_m is not None and not (math.isfinite(max_range_m) and max_range_m > 0):
        raise ValueError(f"max_range_m == {max_range_m!r}, must be > 0 or None")


def _chunk(
    lay: Layout, n_pairs: int, rng: np.random.Generator, params: PropagationParams, dim: int,
    sampler: str, labels: str, max_range_m: float | None,
) -> _Chunk:
    prop = Propagator(lay, params)
    occ = OccupancyGrid(lay, dim=dim) if labels == "bresenham" else None
    grid = WalkGrid(lay, z_range=rx_height_range(lay, dim=dim)) if sampler == "walk" else None
    goals = (random_positions(lay, 8, rng, dim=dim) if sampler == "walk" else None)
    k = lay.n_aps
    parts: list[tuple[NDArray[np.float64], ...]] = []
    have, drawn, heard, rate = 0, 0, 0, 0.5
    while have < n_pairs:
        need = n_pairs - have
        if sampler == "uniform":
            n_rx = int(min(max(64, 1.2 * need / (k * rate)), 1 << 16))
            rx = random_positions(lay, n_rx, rng, dim=dim)
            rssi, los = prop.scan(rx, rng)
        else:
            assert grid is not None and goals is not None
            target = max(8, int(1.2 * need / (k * rate)))
            walks: list[NDArray[np.float64]] = []
            n_wp, batch = 0, 64
            while n_wp < min(target, 1 << 15):
                walks += random_walks(lay, batch, rng, dim=dim, grid=grid, goals=goals)
                n_wp = sum(len(w) for w in walks)
                # the next batch: enough walks of the mean length so far, within reason
                batch = int(np.clip((target - n_wp) / max(n_wp / len(walks), 1.0), 16, 2048))
            rx = np.vstack(walks)
            # One stationary field for the batch, sampled at each walk's points shifted by
            # its own random offset (km away): correlated along a walk, unrelated between walks.
            shift = np.repeat(rng.uniform(-1e5, 1e5, (len(walks), 3)),
                              [len(w) for w in walks], axis=0)
            field = prop.shadowing_field(rng)
            links = prop.links(rx)
            rssi = prop.finish(links, rng, field(rx + shift))
            los = links.los
        if occ is not None:
            los = occ.los(rx, lay.ap_pos)
        diff = rx[:, None, :] - lay.ap_pos[None, :, :]
        de = np.sqrt(np.einsum("nkd,nkd->nk", diff, diff))
        keep = ~np.isnan(rssi)
        if max_range_m is not None:
            keep &= de <= max_range_m
        drawn += rssi.size
        heard += int((~np.isnan(rssi)).sum())
        i, j = np.nonzero(keep)                 # row-major: receiver by receiver, AP by AP
        parts.append((rx[i], j, de[i, j], rssi[i, j], los[i, j]))
        have += i.size
        rate = max(have / drawn, 1e-3)
        if drawn > 200 * max(n_pairs, 1000) and have == 0:
            raise ValueError(f"{lay.name}: no AP heard in {drawn} links "
                             f"(sensitivity {params.sensitivity_dbm} dBm, range {max_range_m})")
    if not parts:
        e = np.zeros(0)
        return _Chunk(np.zeros((0, 3)), np.zeros(0, dtype=np.int64), e, e.copy(), e.copy(),
                      np.zeros(0, dtype=bool), 0, 0)
    rx_all, j_all, de_all, rssi_all, los_all = (np.concatenate(c) for c in zip(*parts, strict=True))
    sl = slice(0, n_pairs)
    j_all = j_all[sl].astype(np.int64)
    rssi_all = rssi_all[sl]
    # dr: the ranging model a phone would use, with this pair's AP (tx power, frequency).
    dr = RangingModel(
        tx_power_dbm=prop.tx[j_all], path_loss_exponent=params.path_loss_exponent,
        frequency_mhz=lay.ap_freq_mhz[j_all], reference_loss_db=prop.pl0[j_all],
        reference_distance_m=params.reference_distance_m,
    ).distance(rssi_all)
    return _Chunk(rx_all[sl], j_all, de_all[sl], dr, rssi_all, los_all[sl].astype(bool), drawn,
                  heard)


def _to_pairs(lay: Layout, c: _Chunk) -> LabelledPairs:
    return LabelledPairs(
        de=c.de, dr=c.dr, los=c.los, rssi_dbm=c.rssi,
        layout=np.full(c.de.shape[0], lay.name), rx=c.rx, ap=lay.ap_pos[c.ap_index],
        ap_index=c.ap_index, units="m", source="deeplocnet simulate",
    )


def simulate_pairs(
    lay: Layout, n_pairs: int, rng: np.random.Generator, *, params: PropagationParams | None = None,
    dim: int = 2, sampler: str = "uniform", labels: str = "exact", max_range_m: float | None = None,
) -> LabelledPairs:
    """``n_pairs`` labelled pairs from one layout, in this process."""
    _check(dim, sampler, labels, max_range_m)
    why = usable(lay)
    if why:
        raise ValueError(f"{lay.name}: cannot simulate: {why}")
    if not (isinstance(n_pairs, int | np.integer) and n_pairs >= 0):
        raise ValueError(f"n_pairs == {n_pairs!r}, must be an integer >= 0")
    c = _chunk(lay, int(n_pairs), rng, params or PropagationParams(), dim, sampler, labels,
               max_range_m)
    return _to_pairs(lay, c)


# ----------------------------------------------------------------------------- many layouts

_LAYOUTS: list[Layout] = []


def _init_worker(layouts: list[Layout]) -> None:
    global _LAYOUTS
    _LAYOUTS = layouts
    os.environ.setdefault("OMP_NUM_THREADS", "1")


def _task(args: tuple[int, int, np.random.SeedSequence, PropagationParams, int, str, str,
                      float | None]) -> tuple[int, _Chunk]:
    li, n, ss, params, dim, sampler, labels, max_range = args
    rng = np.random.default_rng(ss)
    return li, _chunk(_LAYOUTS[li], n, rng, params, dim, sampler, labels, max_range)


def simulate_dataset(
    layouts: list[Layout],
    n_samples: int,
    *,
    seed: int,
    params: PropagationParams | None = None,
    dim: int = 2,
    sampler: str = "uniform",
    labels: str = "exact",
    max_range_m: float | None = None,
    workers: int | None = None,
    executor: Executor | None = None,
    progress: bool = True,
    agreement_pairs: int = 20_000,
) -> tuple[LabelledPairs, dict[str, object]]:
    """``n_samples`` pairs shared equally over the usable ``layouts``, on ``workers`` processes.

    Returns the pairs (layout by layout, in chunk order) and a report: time,
    samples per second, per-layout pairs, LOS share, heard share,
    exact-vs-Bresenham agreement (Bresenham on a grid of the data's ``dim``;
    on ``agreement_pairs`` fresh receivers x
    APs per layout) and the layouts skipped with their reasons.
    """
    _check(dim, sampler, labels, max_range_m)
    if not (isinstance(n_samples, int | np.integer) and n_samples > 0):
        raise ValueError(f"n_samples == {n_samples!r}, must be an integer > 0")
    params = params or PropagationParams()
    workers = workers if workers is not None else min(2, os.cpu_count() or 1)
    if workers < 1:
        raise ValueError(f"workers == {workers!r}, must be >= 1")
    if agreement_pairs < 0:
        raise ValueError(f"agreement_pairs == {agreement_pairs!r}, must be >= 0")
    skipped = {lay.name: why for lay in layouts if (why := usable(lay))}
    good = [lay for lay in layouts if lay.name not in skipped]
    if not good:
        reasons = "; ".join(f"{k}: {v}" for k, v in skipped.items()) or "no layouts given"
        raise ValueError(f"no usable layout ({reasons})")
    share = [n_samples // len(good) + (1 if i < n_samples % len(good) else 0)
             for i in range(len(good))]
    jobs: list[tuple[int, int]] = []
    for li, n in enumerate(share):
        jobs += [(li, min(CHUNK_PAIRS, n - s)) for s in range(0, n, CHUNK_PAIRS)]
    seeds = np.random.SeedSequence(seed).spawn(len(jobs) + len(good))
    tasks = [(li, n, seeds[t], params, dim, sampler, labels, max_range_m)
             for t, (li, n) in enumerate(jobs)]
    t0 = time.perf_counter()
    ex = executor or Executor(jobs=workers)
    ids = [f"{good[li].name} chunk {t}" for t, (li, _) in enumerate(jobs)]
    results = run_tasks(_task, tasks, ex, ids=ids, init=_init_worker, init_args=(good,), progress=progress,
                        desc="simulate", unit="pair", weights=[n for _, n in jobs])
    pairs = _concat([_to_pairs(good[li], c) for li, c in results])
    seconds = time.perf_counter() - t0
    per_layout: dict[str, dict[str, float]] = {}
    for li, lay in enumerate(good):
        cs = [c for i, c in results if i == li]
        n = sum(c.de.shape[0] for c in cs)
        per_layout[lay.name] = {
            "pairs": float(n),
            "los_share": float(sum(c.los.sum() for c in cs) / max(n, 1)),
            "heard_share": float(sum(c.heard_links for c in cs) / max(sum(c.drawn_links for c in cs), 1)),
        }
        if agreement_pairs > 0:
            rng = np.random.default_rng(seeds[len(jobs) + li])
            rx = random_positions(lay, max(1, agreement_pairs // lay.n_aps), rng, dim=dim)
            per_layout[lay.name]["agreement_exact_bresenham"] = \
                label_agreement(lay, rx, dim=dim)["agreement"]
    report: dict[str, object] = {
        "samples": len(pairs), "seconds": seconds, "samples_per_second": len(pairs) / seconds,
        "workers": workers, "executor": ex.describe(), "dim": dim, "sampler": sampler, "labels": labels,
        "los_share": float(pairs.los.mean()), "layouts": per_layout, "skipped": skipped,
    }
    return pairs, report


def _concat(parts: list[LabelledPairs]) -> LabelledPairs:
    cat = np.concatenate
    return LabelledPairs(
        de=cat([p.de for p in parts]), dr=cat([p.dr for p in parts]),
        los=cat([p.los for p in parts]), rssi_dbm=cat([p.rssi_dbm for p in parts]),
        layout=cat([p.layout for p in parts]).astype(np.str_), rx=cat([p.rx for p in parts]),
        ap=cat([p.ap for p in parts]), ap_index=cat([p.ap_index for p in parts]), units="m",
        source="deeplocnet simulate",
    )
