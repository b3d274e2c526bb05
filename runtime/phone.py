"""The real-phone filter's settings, declared once: the bridge and the trace experiments read them.

    from deeplocnet.runtime.phone import filter_kwargs, scan_readings, mode_mean
    amap = APMap.load("apmap.json").select(...usable...)
    flt = ParticleFilter(amap.positions, **filter_kwargs(amap, floor_map=fm, bounds=None,
                         start_xy=xy0, n_particles=1000, seed=0))
    groups = radio_groups(amap.bssids, amap.freq_mhz)      # once per map
    flt.predict_step(length, heading)                      # each PDR step
    flt.update(scan_readings(z, groups))                   # z: (M,) dBm in map order, NaN = not heard
    xy = mode_mean(flt.particles[:, :2], flt.w)            # the estimate

The filter (measured in ``experiments/trace_filters.py``'s docstring, whose numbers these
constants reproduce; chosen on site1/F1 folds 0-1, used unchanged on every floor): the dB
likelihood on a calibrated AP map (``runtime/apmap.py``) with each AP's residual std floored
at ``MIN_DB_STD`` and inflated ``DB_STD_SCALE`` (``UNKNOWN_DB_STD_SCALE`` after an unknown
start), Student-t with ``DB_DOF`` degrees of freedom; the pose states (compass offset, step
scale); a floor map's walls (``WALL_PENALTY``); per scan one reading per radio and the
``MAX_APS_PER_SCAN`` strongest; the estimate :func:`mode_mean`. Units: metres, dBm, radians.
Numpy and the standard library only (the phone carries it).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from deeplocnet.runtime._base import MIN_VALID_DBM  # a scan's levels: outside (it, 0) dBm no reading
from deeplocnet.runtime.apmap import APMap
from deeplocnet.runtime.floormap import FloorMap

__all__ = [
    "AP_STD_M", "DB_DOF", "DB_STD_SCALE", "HEADING_STD", "INITIAL_HEADING_STD", "INITIAL_SCALE_STD",
    "MAX_APS_PER_SCAN", "MIN_DB_STD", "MIN_VALID_DBM", "MODE_CELL_M", "MODE_RADIUS_M", "MOTION_STD_M",
    "START_STD_M",
    "UNKNOWN_DB_STD_SCALE", "WALL_PENALTY", "filter_kwargs", "filter_options", "mode_mean",
    "one_per_radio", "radio_groups", "scan_readings", "strongest",
]

MIN_DB_STD = 4.0        # dB: the fit's robust std of a well-sampled AP is 3-5 dB
DB_STD_SCALE = 6.0      # inflation for correlated errors within a scan (measured: trace_filters.py)
UNKNOWN_DB_STD_SCALE = 4.0  # the same after an unknown start: the cloud spans far-apart places
MAX_APS_PER_SCAN = 30   # the strongest mapped readings of a scan that an update uses
DB_DOF = 4.0            # Student-t: NLOS readings 15 dB low must not kill a particle
START_STD_M = 1.0       # m: the tapped first waypoint is a metre or so off
MOTION_STD_M = 0.15     # m per step, per axis
HEADING_STD = 0.03      # rad per sqrt(m): the compass offset wanders indoors (steel, escalators)
INITIAL_HEADING_STD = 0.25  # rad: the compass-to-map offset at the start (about 15 deg)
INITIAL_SCALE_STD = 0.1     # log-scale: step length varies about 10 % between walkers
WALL_PENALTY = 10.0     # log-weight lost for a step into a shop or across a wall
AP_STD_M = 3.0          # FastSLAM: prior std of a calibrated AP position
MODE_CELL_M = 2.0       # mode_mean: the bins, and the radius around the densest one it averages
MODE_RADIUS_M = 5.0


def filter_options(amap: APMap, db_std_scale: float = DB_STD_SCALE) -> dict[str, Any]:
    """The dB likelihood's per-AP arguments from a (usable-only) AP map; ``db_std_scale``
    inflates the per-AP std (``DB_STD_SCALE``, or ``UNKNOWN_DB_STD_SCALE`` after an unknown
    start)."""
    return {
        "likelihood": "db", "ref_dbm": amap.ref_dbm, "path_loss_exponent": amap.exponent,
        "db_std": np.maximum(amap.residual_std_db, MIN_DB_STD) * db_std_scale, "db_dof": DB_DOF,
        "db_min_distance_m": amap.min_distance_m,
    }


def filter_kwargs(amap: APMap, *, floor_map: FloorMap | None, bounds: Any,
                  start_xy: NDArray[np.float64] | None, n_particles: int,
                  seed: int | np.random.Generator | None) -> dict[str, Any]:
    """The keyword arguments of ``ParticleFilter(amap.positions, **kw)`` (FastSLAM: add
    ``ap_std=AP_STD_M``) for the real-phone filter over ``amap`` (usable APs only): a known
    start at ``start_xy`` (``START_STD_M`` spread), or, ``start_xy`` None, the unknown one
    (no position: uniform over the floor map's free cells or ``bounds``, the dB std inflated
    ``UNKNOWN_DB_STD_SCALE``). With a ``floor_map`` its walls (``WALL_PENALTY``) and no
    ``bounds``; without, ``bounds``."""
    known = start_xy is not None
    kw: dict[str, Any] = {
        **filter_options(amap, DB_STD_SCALE if known else UNKNOWN_DB_STD_SCALE),
        "n_particles": n_particles, "mode": "nc", "motion_std": MOTION_STD_M,
        "pose": True, "heading_std": HEADING_STD, "initial_heading_std": INITIAL_HEADING_STD,
        "initial_scale_std": INITIAL_SCALE_STD, "seed": seed,
        "initial_position": start_xy, "initial_std": START_STD_M if known else 0.0,
        # scan_readings passes at most this many: work arrays of 30 rows, not the map's M
        "max_readings": MAX_APS_PER_SCAN,
    }
    if floor_map is not None:
        kw.update(floor_map=floor_map, wall_penalty=WALL_PENALTY)
    else:
        kw["bounds"] = bounds
    return kw


def radio_groups(bssids: list[str], freq_mhz: NDArray[np.float64]) -> NDArray[np.intp]:
    """``(M,)`` group id: BSSIDs equal but for their first two hex digits, in the same band,
    are one radio (an AP's virtual BSSIDs: one per SSID, locally administered variants)."""
    keys: dict[tuple[str, bool], int] = {}
    return np.array([keys.setdefault((b.replace(":", "").lower()[2:], bool(f > 4000.0)), len(keys))
                     for b, f in zip(bssids, freq_mhz.tolist(), strict=True)], dtype=np.intp)


def one_per_radio(z: NDArray[np.float64], groups: NDArray[np.intp]) -> NDArray[np.float64]:
    """``z`` ``(S, M)`` keeping, per scan and radio group, only the strongest reading (the first
    column among equals); the others become NaN."""
    s, m = z.shape
    n_groups = int(groups.max()) + 1 if m else 0
    if n_groups == m or s == 0:
        return z
    best = np.full((s, n_groups), -np.inf)
    rows = np.broadcast_to(np.arange(s)[:, None], z.shape)
    heard = np.isfinite(z)
    np.maximum.at(best, (rows[heard], np.broadcast_to(groups, z.shape)[heard]), z[heard])
    cand = heard & (z == best[:, groups])
    first = np.full((s, n_groups), m, dtype=np.intp)
    cols = np.broadcast_to(np.arange(m), z.shape)
    np.minimum.at(first, (rows[cand], np.broadcast_to(groups, z.shape)[cand]), cols[cand])
    keep = cand & (first[:, groups] == cols)
    out: NDArray[np.float64] = np.where(keep, z, np.nan)
    return out


def strongest(z: NDArray[np.float64], k: int) -> NDArray[np.float64]:
    """``z`` ``(S, M)`` with all but each row's ``k`` strongest finite readings set to NaN."""
    if z.shape[1] <= k:
        return z
    filled = np.where(np.isfinite(z), z, -np.inf)
    # a stable sort: among equal levels the lower column wins, whatever the other columns hold
    # (argpartition's pick among ties changed with the map's column count)
    keep = np.argsort(-filled, axis=1, kind="stable")[:, :k]
    out = np.full_like(z, np.nan)
    rows = np.arange(z.shape[0])[:, None]
    out[rows, keep] = z[rows, keep]   # NaN stays NaN where a row has fewer than k readings
    return out


def scan_readings(z: NDArray[np.float64], groups: NDArray[np.intp]) -> NDArray[np.float64]:
    """What an update reads of one scan ``z`` ``(M,)`` (or scans ``(S, M)``): one reading per
    radio (:func:`one_per_radio`), then the ``MAX_APS_PER_SCAN`` strongest (:func:`strongest`)."""
    zz = np.asarray(z, dtype=np.float64)
    out = strongest(one_per_radio(np.atleast_2d(zz), groups), MAX_APS_PER_SCAN)
    return out[0] if zz.ndim == 1 else out


def mode_mean(xy: NDArray[np.float64], w: NDArray[np.float64]) -> NDArray[np.float64]:
    """The weighted mean of the particles within ``MODE_RADIUS_M`` of the densest place (the
    weights binned in ``MODE_CELL_M`` cells, summed over 3 x 3 cells): the weighted mean of a
    cloud split by a wall or a junction lies between its modes, often in a wall."""
    lo = xy.min(axis=0)
    ij = ((xy - lo) // MODE_CELL_M).astype(np.intp) + 1
    h, wd = int(ij[:, 0].max()) + 2, int(ij[:, 1].max()) + 2
    grid = np.bincount(ij[:, 0] * wd + ij[:, 1], weights=w, minlength=h * wd).reshape(h, wd)
    pad = np.pad(grid, 1)
    box = np.zeros_like(grid)
    for a in (0, 1, 2):
        for b in (0, 1, 2):
            box += pad[a : a + h, b : b + wd]
    i, j = np.unravel_index(int(np.argmax(box)), box.shape)
    centre = lo + (np.array([i, j], dtype=np.float64) - 0.5) * MODE_CELL_M
    near = ((xy - centre) ** 2).sum(axis=1) <= MODE_RADIUS_M**2
    wn = w[near]
    out: NDArray[np.float64] = wn @ xy[near] / wn.sum()
    return out
