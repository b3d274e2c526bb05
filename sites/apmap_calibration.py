"""AP-map calibration: fit every BSSID's position and log-distance parameters from survey walks.

    from deeplocnet.sites.apmap_calibration import CalibrationConfig, calibrate_floor
    amap = calibrate_floor("site1/F1", trace_ids=None, config=CalibrationConfig())   # an APMap
    amap.save("apmap.json")

Or from traces already loaded (``deeplocnet.sites.phone_trace.load_trace``):

    readings = survey_readings(traces)            # SurveyReadings: one row per fresh reading
    amap = fit_apmap(readings, CalibrationConfig(), floor="site1/F1")
    res = residuals(amap, held_out_readings)       # (R,) dB, NaN where the map lacks the BSSID

What is fitted, per BSSID ``j`` (the model of ``runtime/apmap.py``):

    rssi = A_j - 10 n_j log10(max(|p - q_j|, 1 m))      q_j = AP position (x, y), m

* Positions ``p`` of the phone at each scan: the waypoints interpolated
  linearly in time at the scan's time; scans before the first or after the
  last waypoint are dropped (no extrapolation). Only fresh readings (the
  reader's ``cached`` flag off) are used: a cached line repeats an old
  reading from somewhere else along the walk.
* All BSSIDs are fitted at once: each Gauss-Newton / Levenberg-Marquardt
  iteration builds every AP's 4x4 normal equations with ``np.bincount`` over
  the readings and solves them as one batched ``np.linalg.solve``; a step is
  kept per AP only if it lowers that AP's robust cost (else its damping
  grows). Cost is O(readings x iterations): a 100-trace floor (~0.5 M
  readings, ~2000 BSSIDs) takes a few seconds.
* NLOS robustness: iteratively reweighted least squares with a Huber loss
  (default; "cauchy" and plain "ls" are there for the measurement in
  docs: ``python -m deeplocnet.sites.apmap_calibration --floor DIR``), the
  residual scale per AP re-estimated every iteration as 1.4826 x the median
  absolute residual. A wall makes a reading weaker than the model, so the
  loss can be made asymmetric (``nlos_k`` < ``k``): residuals below the
  model are cut off sooner.
* Weak priors keep an AP with few or one-sided readings solvable:
  ``n ~ N(2.5, 1.0^2)``, ``A ~ N(-40, 15^2)`` dBm (a few readings' worth),
  and the position is clipped to the survey's box padded by
  ``max_outside_m``.
* Start: each AP's power-weighted centroid of its reading positions
  (weights ``10^((rssi - max)/10)``: the strongest readings dominate), then
  the linear least-squares ``A, n`` at that position.

Quality flags (``runtime.apmap.QUALITY_FLAGS``), first that applies:
``few_readings`` (fewer than ``min_readings``), ``exponent`` (outside
``exponent_range``), ``edge`` (the position is more than ``edge_distance_m``
from every reading of the AP, or at the clip box: the walks did not bracket
it), ``poor_fit`` (residual std above ``max_residual_std_db``), else ``ok``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from deeplocnet.cli_support import guarded
from deeplocnet.progress import bar as progress_bar
from deeplocnet.runtime.apmap import APMap, normalise_bssid
from deeplocnet.runtime.fingerprints import Fingerprints

LOSSES = ("huber", "cauchy", "ls")
LN10 = math.log(10.0)
# the fit keeps n in this range (a file needs n > 0); outside exponent_range it is flagged anyway
EXPONENT_CLIP = (0.3, 10.0)
FRAME = "floor image metres: x east, y north, origin at the image's lower-left corner (ILC floor_info frame)"


@dataclass(frozen=True)
class CalibrationConfig:
    """Every choice of the fit, declared once (argparse and the JSON ``meta`` read it)."""

    loss: str = "huber"
    k: float = 1.345             # Huber / Cauchy constant, in robust-scale units (Huber's 95 % efficiency)
    nlos_k: float | None = None  # cut-off for residuals below the model (weaker readings); None = k
    iterations: int = 40
    n_starts: int = 6            # the power-weighted centroid and the 5 strongest readings' positions
    min_readings: int = 10
    exponent_range: tuple[float, float] = (1.0, 6.0)
    edge_distance_m: float = 15.0
    max_outside_m: float = 10.0
    max_residual_std_db: float = 9.0
    prior_exponent: float = 2.5
    prior_exponent_std: float = 1.0
    prior_ref_dbm: float = -40.0
    prior_ref_std_db: float = 15.0
    min_std_db: float = 1.0      # floor on the residual scale (RSSI is reported in whole dB)
    fresh_only: bool = True

    def check(self) -> CalibrationConfig:
        if self.loss not in LOSSES:
            raise ValueError(f"loss == {self.loss!r}, must be one of {', '.join(LOSSES)}")
        for name in ("k", "edge_distance_m", "max_outside_m", "max_residual_std_db", "prior_exponent_std",
                     "prior_ref_std_db", "min_std_db"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} == {v!r}, must be finite and > 0")
        if self.nlos_k is not None and not (math.isfinite(self.nlos_k) and self.nlos_k > 0):
            raise ValueError(f"nlos_k == {self.nlos_k!r}, must be finite and > 0 (or None)")
        if not (isinstance(self.iterations, int) and self.iterations >= 1):
            raise ValueError(f"iterations == {self.iterations!r}, must be an integer >= 1")
        if not (isinstance(self.n_starts, int) and self.n_starts >= 1):
            raise ValueError(f"n_starts == {self.n_starts!r}, must be an integer >= 1")
        if not (isinstance(self.min_readings, int) and self.min_readings >= 1):
            raise ValueError(f"min_readings == {self.min_readings!r}, must be an integer >= 1")
        lo, hi = self.exponent_range
        if not 0 < lo < hi:
            raise ValueError(f"exponent_range == {self.exponent_range!r}, must be 0 < low < high")
        return self


@dataclass
class SurveyReadings:
    """Fresh readings of a survey, one row each, with the phone's position at the scan.

    ``xy`` (R, 2) m; ``ap`` (R,) index into ``bssids``; ``rssi`` (R,) dBm;
    ``freq`` (R,) MHz; ``trace`` (R,) index into ``trace_ids``; ``scan`` (R,)
    the scan's running number over the survey; ``t`` (R,) s.
    """

    bssids: list[str]
    xy: NDArray[np.float64]
    ap: NDArray[np.intp]
    rssi: NDArray[np.float64]
    freq: NDArray[np.float64]
    trace: NDArray[np.intp]
    scan: NDArray[np.intp]
    t: NDArray[np.float64]
    trace_ids: list[str] = field(default_factory=list)

    @property
    def n(self) -> int:
        return int(self.rssi.shape[0])


def interpolate_positions(waypoints: NDArray[np.float64], t: NDArray[np.float64]
                          ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Positions ``(S, 2)`` at times ``t`` from waypoints ``(K, 3) [t, x, y]``, and ``(S,)`` valid.

    Linear in time between waypoints; times outside the waypoints' span are
    not valid (their rows hold the nearest waypoint, for callers that clamp).
    A single waypoint is valid only at its own time.
    """
    wp = np.asarray(waypoints, dtype=np.float64)
    tt = np.asarray(t, dtype=np.float64)
    if wp.ndim != 2 or wp.shape[1] != 3 or wp.shape[0] == 0:
        raise ValueError(f"waypoints has shape {wp.shape}, must be (K, 3) [t, x, y] with K >= 1")
    order = np.argsort(wp[:, 0], kind="stable")
    wp = wp[order]
    xy = np.stack([np.interp(tt, wp[:, 0], wp[:, 1]), np.interp(tt, wp[:, 0], wp[:, 2])], axis=-1)
    valid = (tt >= wp[0, 0]) & (tt <= wp[-1, 0])
    return xy, valid


def survey_readings(traces: Sequence[Any], *, fresh_only: bool = True,
                    trace_ids: Sequence[str] | None = None) -> SurveyReadings:
    """Stack the (fresh) readings of ``traces`` (``PhoneTrace``-like) with positions at scan times.

    A trace needs ``.waypoints (K, 3)`` and ``.wifi`` with ``t (S,)``,
    ``bssids``, and per-reading ``scan``, ``bssid`` (index into ``bssids``),
    ``rssi``, ``freq``, ``cached`` arrays.
    """
    vocab: dict[str, int] = {}
    parts: list[tuple[NDArray[np.float64], NDArray[np.intp], NDArray[np.float64], NDArray[np.float64],
                      NDArray[np.intp], NDArray[np.intp], NDArray[np.float64]]] = []
    scan_offset = 0
    ids = list(trace_ids) if trace_ids is not None else [
        str(getattr(tr, "trace_id", getattr(tr, "id", i))) for i, tr in enumerate(traces)]
    for ti, tr in enumerate(traces):
        w = tr.wifi
        n_scans = int(np.asarray(w.t).shape[0])
        if n_scans == 0 or np.asarray(tr.waypoints).shape[0] == 0:
            scan_offset += n_scans
            continue
        pos, valid = interpolate_positions(tr.waypoints, np.asarray(w.t, dtype=np.float64))
        scan = np.asarray(w.scan, dtype=np.intp)
        keep = valid[scan]
        if fresh_only:
            keep &= ~np.asarray(w.cached, dtype=bool)
        local = np.array([vocab.setdefault(normalise_bssid(b), len(vocab)) for b in w.bssids], dtype=np.intp)
        sc = scan[keep]
        parts.append((pos[sc], local[np.asarray(w.bssid, dtype=np.intp)[keep]],
                      np.asarray(w.rssi, dtype=np.float64)[keep], np.asarray(w.freq, dtype=np.float64)[keep],
                      np.full(sc.shape[0], ti, dtype=np.intp), sc + scan_offset,
                      np.asarray(w.t, dtype=np.float64)[sc]))
        scan_offset += n_scans
    bssids = list(vocab)
    if not parts:
        z = np.zeros(0)
        zi = np.zeros(0, dtype=np.intp)
        return SurveyReadings(bssids, np.zeros((0, 2)), zi, z, z.copy(), zi.copy(), zi.copy(), z.copy(), ids)
    cat = [np.concatenate([p[i] for p in parts]) for i in range(7)]
    # keep only BSSIDs with at least one kept reading (a BSSID heard only in cached lines has none)
    used, ap = np.unique(cat[1].astype(np.intp), return_inverse=True)
    bssids = [bssids[i] for i in used]
    cat[1] = ap.reshape(-1)
    return SurveyReadings(bssids, cat[0].reshape(-1, 2), cat[1].astype(np.intp), cat[2], cat[3],
                          cat[4].astype(np.intp), cat[5].astype(np.intp), cat[6], ids)


# -- the fit ---------------------------------------------------------------------

def _group_median(values: NDArray[np.float64], group: NDArray[np.intp], m: int) -> NDArray[np.float64]:
    """Median of ``values`` per group (lower median), NaN for empty groups: one lexsort."""
    order = np.lexsort((values, group))
    counts = np.bincount(group, minlength=m)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    out = np.full(m, np.nan)
    has = counts > 0
    lo = values[order[starts[has] + (counts[has] - 1) // 2]]
    hi = values[order[starts[has] + counts[has] // 2]]
    out[has] = 0.5 * (lo + hi)
    return out


def _predict(q: NDArray[np.float64], a: NDArray[np.float64], n: NDArray[np.float64],
             xy: NDArray[np.float64], ap: NDArray[np.intp]
             ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Prediction per reading and what the Jacobian needs: (pred, log10 d, dx, dy) with d clamped at 1 m."""
    dx = q[ap, 0] - xy[:, 0]
    dy = q[ap, 1] - xy[:, 1]
    d = np.maximum(np.hypot(dx, dy), 1.0)
    logd = np.log10(d)
    pred = a[ap] - 10.0 * n[ap] * logd
    near = d <= 1.0  # inside the clamp the model is flat in position
    dx = np.where(near, 0.0, dx / (d * d))
    dy = np.where(near, 0.0, dy / (d * d))
    return pred, logd, dx, dy


def _robust_weights(e: NDArray[np.float64], scale: NDArray[np.float64], cfg: CalibrationConfig
                    ) -> NDArray[np.float64]:
    """IRLS weights for residuals ``e`` (reading minus model) with per-reading ``scale``."""
    if cfg.loss == "ls":
        return np.ones_like(e)
    k_pos = cfg.k
    k_neg = cfg.k if cfg.nlos_k is None else cfg.nlos_k
    kk = np.where(e < 0, k_neg, k_pos) * scale
    u = np.abs(e)
    if cfg.loss == "huber":
        return np.where(u <= kk, 1.0, kk / np.maximum(u, 1e-12))
    return 1.0 / (1.0 + (u / kk) ** 2)  # cauchy


def _rho(e: NDArray[np.float64], scale: NDArray[np.float64], cfg: CalibrationConfig) -> NDArray[np.float64]:
    """The robust loss per reading (the cost an LM step must lower), in units of scale^2."""
    if cfg.loss == "ls":
        return e * e
    k_neg = cfg.k if cfg.nlos_k is None else cfg.nlos_k
    kk = np.where(e < 0, k_neg, cfg.k) * scale
    u = np.abs(e)
    if cfg.loss == "huber":
        return np.where(u <= kk, u * u, 2.0 * kk * u - kk * kk)
    return kk * kk * np.log1p((u / kk) ** 2)


def fit_apmap(readings: SurveyReadings, config: CalibrationConfig | None = None, *, floor: str = "",
              bounds: NDArray[np.float64] | None = None) -> APMap:
    """Fit every BSSID of ``readings`` at once; returns an :class:`APMap` (every BSSID, flagged).

    ``bounds`` ``[[xmin, ymin], [xmax, ymax]]`` caps the positions (default:
    the survey positions' box padded by ``max_outside_m``).
    """
    cfg = (config or CalibrationConfig()).check()
    t0 = time.perf_counter()
    m = len(readings.bssids)
    if readings.n == 0 or m == 0:
        raise ValueError("the survey holds no usable readings (no fresh WiFi reading between two waypoints)")
    xy, ap, r = readings.xy, readings.ap, readings.rssi
    cnt = np.bincount(ap, minlength=m).astype(np.float64)
    if bounds is None:
        lo = xy.min(axis=0) - cfg.max_outside_m
        hi = xy.max(axis=0) + cfg.max_outside_m
    else:
        b = np.asarray(bounds, dtype=np.float64)
        lo, hi = b[0], b[1]

    def bsum(v: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.bincount(ap, weights=v, minlength=m)

    # start: power-weighted centroid of each AP's reading positions
    rmax = np.full(m, -np.inf)
    np.maximum.at(rmax, ap, r)
    pw = 10.0 ** ((r - rmax[ap]) / 10.0)
    spw = bsum(pw)
    starts = [np.stack([bsum(pw * xy[:, 0]) / spw, bsum(pw * xy[:, 1]) / spw], axis=1)]
    # and the positions of each AP's strongest readings (an AP in a corner is not at the centroid)
    order = np.lexsort((-r, ap))
    first = np.concatenate([[0], np.cumsum(cnt.astype(np.intp))[:-1]])
    for c in range(cfg.n_starts - 1):
        pick = order[first + np.minimum(c, cnt.astype(np.intp) - 1)]
        starts.append(xy[pick].copy())
    scale = np.full(m, 6.0)
    best_c = np.full(m, np.inf)
    q = starts[0].copy()
    a = np.zeros(m)
    n = np.zeros(m)
    for qs in starts:
        # A, n at the start position: weighted linear least squares with the priors (a 2x2 per AP)
        a_s, n_s = _linear_an(qs, xy, ap, r, np.ones_like(r), m, cfg)
        n_s = np.clip(n_s, *EXPONENT_CLIP)
        c_s = bsum(_rho(r - _predict(qs, a_s, n_s, xy, ap)[0], scale[ap], cfg))
        better = c_s < best_c
        q[better], a[better], n[better], best_c[better] = qs[better], a_s[better], n_s[better], c_s[better]
    lam = np.full(m, 1e-2)
    prior_p = np.array([1.0 / cfg.prior_ref_std_db**2, 1.0 / cfg.prior_exponent_std**2])

    def cost(qq: NDArray[np.float64], aa: NDArray[np.float64], nn: NDArray[np.float64],
             sc: NDArray[np.float64]) -> NDArray[np.float64]:
        pred = _predict(qq, aa, nn, xy, ap)[0]
        c = bsum(_rho(r - pred, sc[ap], cfg))
        # the priors in the same units (scale^2 per reading): rho ~ e^2 near zero
        c += sc**2 * (((aa - cfg.prior_ref_dbm) ** 2) * prior_p[0]
                      + ((nn - cfg.prior_exponent) ** 2) * prior_p[1])
        return c

    for it in range(cfg.iterations):
        pred, logd, gx, gy = _predict(q, a, n, xy, ap)
        e = r - pred
        if it > 0 or cfg.loss == "ls":
            mad = _group_median(np.abs(e), ap, m)
            scale = np.maximum(1.4826 * np.nan_to_num(mad, nan=6.0), cfg.min_std_db)
        w = _robust_weights(e, scale[ap], cfg)
        # Jacobian of pred: d/dqx = -10 n (qx - px) / (d^2 ln10), d/dA = 1, d/dn = -10 log10 d
        jx = -10.0 * n[ap] * gx / LN10
        jy = -10.0 * n[ap] * gy / LN10
        jn = -10.0 * logd
        cols = (jx, jy, np.ones_like(r), jn)
        h = np.empty((m, 4, 4))
        g = np.empty((m, 4))
        for i in range(4):
            g[:, i] = bsum(w * cols[i] * e)
            for j in range(i, 4):
                h[:, i, j] = h[:, j, i] = bsum(w * cols[i] * cols[j])
        # priors (Gaussian, weighed against the readings through the robust scale)
        s2 = scale**2
        h[:, 2, 2] += s2 * prior_p[0]
        h[:, 3, 3] += s2 * prior_p[1]
        g[:, 2] -= s2 * prior_p[0] * (a - cfg.prior_ref_dbm)
        g[:, 3] -= s2 * prior_p[1] * (n - cfg.prior_exponent)
        c0 = cost(q, a, n, scale)
        accepted = np.zeros(m, dtype=bool)
        for _ in range(4):  # LM: up to 4 damping increases per iteration, per AP
            todo = ~accepted
            if not todo.any():
                break
            hd = h.copy()
            diag = np.einsum("mii->mi", hd)
            diag += lam[:, None] * (diag + 1e-6)
            step = np.linalg.solve(hd, g[:, :, None])[:, :, 0]
            qn = np.clip(q + step[:, :2], lo, hi)
            an = a + step[:, 2]
            nn = np.clip(n + step[:, 3], *EXPONENT_CLIP)
            c1 = cost(qn, an, nn, scale)
            ok = todo & (c1 <= c0)
            q[ok], a[ok], n[ok] = qn[ok], an[ok], nn[ok]
            lam[ok] = np.maximum(lam[ok] / 3.0, 1e-6)
            lam[todo & ~ok] *= 10.0
            accepted |= ok
        if not accepted.any():  # no AP could lower its cost: converged (or stuck) everywhere
            break
    pred = _predict(q, a, n, xy, ap)[0]
    e = r - pred
    resid_std = np.maximum(1.4826 * _group_median(np.abs(e), ap, m), cfg.min_std_db)
    # nearest own reading to each fitted position
    dist = np.hypot(q[ap, 0] - xy[:, 0], q[ap, 1] - xy[:, 1])
    nearest = np.full(m, np.inf)
    np.minimum.at(nearest, ap, dist)
    at_box = np.any(np.isclose(q, lo, atol=1e-6) | np.isclose(q, hi, atol=1e-6), axis=1)
    quality = np.full(m, "ok", dtype=object)
    lo_n, hi_n = cfg.exponent_range
    flags = [
        ("poor_fit", resid_std > cfg.max_residual_std_db),
        ("edge", (nearest > cfg.edge_distance_m) | at_box),
        ("exponent", (n < lo_n) | (n > hi_n)),
        ("few_readings", cnt < cfg.min_readings),
    ]
    for name, mask in flags:  # last assignment wins: the list runs from least to most basic
        quality[mask] = name
    freq = _group_median(readings.freq, ap, m)
    meta = {
        "fitted_by": "deeplocnet.sites.apmap_calibration.fit_apmap",
        "config": _config_json(cfg),
        "readings": readings.n,
        "traces": len(set(readings.trace.tolist())),
        "trace_ids": list(readings.trace_ids),
        "n_ok": int(np.sum(quality == "ok")),
        "in_sample_median_abs_residual_db": float(np.median(np.abs(e))),
        "seconds": round(time.perf_counter() - t0, 3),
    }
    return APMap(bssids=readings.bssids, positions=q, ref_dbm=a, exponent=n, residual_std_db=resid_std,
                 count=cnt, quality=[str(v) for v in quality], freq_mhz=np.nan_to_num(freq, nan=0.0),
                 floor=floor, frame=FRAME, min_distance_m=1.0, meta=meta)


def _linear_an(q: NDArray[np.float64], xy: NDArray[np.float64], ap: NDArray[np.intp], r: NDArray[np.float64],
               w: NDArray[np.float64], m: int, cfg: CalibrationConfig
               ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Weighted LS for (A, n) per AP at fixed positions, with the priors (scale 6 dB)."""
    logd = np.log10(np.maximum(np.hypot(q[ap, 0] - xy[:, 0], q[ap, 1] - xy[:, 1]), 1.0))
    x = -10.0 * logd

    def bs(v: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.bincount(ap, weights=v, minlength=m)

    s2 = 36.0
    pa, pn = s2 / cfg.prior_ref_std_db**2, s2 / cfg.prior_exponent_std**2
    h11 = bs(w) + pa
    h12 = bs(w * x)
    h22 = bs(w * x * x) + pn
    g1 = bs(w * r) + pa * cfg.prior_ref_dbm
    g2 = bs(w * x * r) + pn * cfg.prior_exponent
    det = h11 * h22 - h12 * h12
    a = (h22 * g1 - h12 * g2) / det
    n = (h11 * g2 - h12 * g1) / det
    return a, n


def residuals(amap: APMap, readings: SurveyReadings, *, usable_only: bool = True) -> NDArray[np.float64]:
    """Reading minus model ``(R,)`` dB on ``readings`` (held out, say); NaN where the map lacks the BSSID."""
    rows = amap.indices(readings.bssids)[readings.ap] if readings.n else np.zeros(0, dtype=np.intp)
    out = np.full(readings.n, np.nan)
    has = rows >= 0
    if usable_only:
        has &= np.where(has, amap.usable[np.maximum(rows, 0)], False)
    j = rows[has]
    d = np.maximum(np.hypot(amap.positions[j, 0] - readings.xy[has, 0],
                            amap.positions[j, 1] - readings.xy[has, 1]), amap.min_distance_m)
    mu = amap.ref_dbm[j] - 10.0 * amap.exponent[j] * np.log10(d / amap.min_distance_m)
    out[has] = readings.rssi[has] - mu
    return out


def _config_json(cfg: CalibrationConfig) -> dict[str, Any]:
    d = asdict(cfg)
    d["exponent_range"] = list(cfg.exponent_range)
    return d


# -- floors ------------------------------------------------------------------------

def trace_paths(floor_dir: str | Path, trace_ids: Iterable[str] | None = None) -> list[Path]:
    """The floor's trace files (``path_data_files/*.txt[.gz]``), or those named by ``trace_ids``."""
    from deeplocnet.sites.phone_trace import list_traces

    paths = [Path(p) for p in list_traces(floor_dir)]
    if trace_ids is None:
        return paths
    by_id = {_trace_id(p): p for p in paths}
    out = []
    for tid in trace_ids:
        key = _trace_id(Path(tid))
        if key not in by_id:
            raise ValueError(f"--traces: {tid!r} is not a trace of {floor_dir} "
                             f"({len(by_id)} traces in {Path(floor_dir) / 'path_data_files'})")
        out.append(by_id[key])
    return out


def _trace_id(p: Path) -> str:
    name = p.name
    for suffix in (".gz", ".txt"):
        if name.endswith(suffix):
            name = name[: -len(suffix)]
    return name


def floor_id(floor_dir: str | Path) -> str:
    """``site/floor`` from a folder like ``.../site1/F1``."""
    p = Path(floor_dir).resolve()
    return f"{p.parent.name}/{p.name}"


def calibrate_floor(floor_dir: str | Path, trace_ids: Iterable[str] | None = None,
                    config: CalibrationConfig | None = None, *, progress: bool = False) -> APMap:
    """Read the floor's traces (all, or ``trace_ids``) and fit the AP map."""
    paths, traces = read_floor_traces(floor_dir, trace_ids, progress=progress)
    return calibrate_traces(floor_dir, paths, traces, config)


def read_floor_traces(floor_dir: str | Path, trace_ids: Iterable[str] | None = None, *,
                      progress: bool = False) -> tuple[list[Path], list[Any]]:
    """The floor's trace files (all, or ``trace_ids``) and the traces read from them."""
    from deeplocnet.sites.phone_trace import load_trace

    paths = trace_paths(floor_dir, trace_ids)
    if not paths:
        raise ValueError(f"{floor_dir}: no traces found (expected path_data_files/*.txt or *.txt.gz)")
    pb = progress_bar(len(paths), desc="read traces", unit="trace") if progress else None
    traces = []
    for p in paths:
        traces.append(load_trace(p))
        if pb is not None:
            pb.update()
    if pb is not None:
        pb.close()
    return paths, traces


def survey_fingerprints(traces: Sequence[Any], *, k: int = 5, missing_dbm: float = -100.0,
                        cls: type[Fingerprints] = Fingerprints) -> Fingerprints:
    """The survey traces' WKNN fingerprints (``PhoneTrace``-like: ``.waypoints``, ``.wifi``): each
    scan's fresh readings over the traces' whole BSSID vocabulary, at the position the
    waypoints give at its time (scans outside their span, or with cached lines only, dropped)."""
    vocab = sorted({b.lower() for tr in traces for b in tr.wifi.bssids})
    rows, pos = [], []
    for tr in traces:
        if len(tr.wifi.t) == 0 or len(tr.waypoints) == 0:
            continue
        xy, ok = interpolate_positions(tr.waypoints, np.asarray(tr.wifi.t, dtype=np.float64))
        mat = tr.wifi.matrix(vocab, fresh_only=True)
        ok &= np.isfinite(mat).any(axis=1)  # a scan with only cached lines is no fingerprint
        rows.append(mat[ok])
        pos.append(xy[ok])
    if not rows:
        raise ValueError("no fingerprints: the survey has no fresh scan between two waypoints")
    return cls(np.concatenate(rows), np.concatenate(pos), vocab, k=k, missing_dbm=missing_dbm)


def calibrate_traces(floor_dir: str | Path, paths: list[Path], traces: list[Any],
                     config: CalibrationConfig | None = None) -> APMap:
    """The AP map fitted on ``traces`` (read from ``paths``) of the floor at ``floor_dir``."""
    cfg = config or CalibrationConfig()
    rd = survey_readings(traces, fresh_only=cfg.fresh_only, trace_ids=[_trace_id(p) for p in paths])
    return fit_apmap(rd, cfg, floor=floor_id(floor_dir))


def _main(argv: list[str] | None = None) -> int:
    """Measure the losses on held-out traces: ``python -m deeplocnet.sites.apmap_calibration --floor DIR``."""
    from deeplocnet.sites.phone_trace import load_trace

    ap_ = argparse.ArgumentParser(description=_main.__doc__)
    ap_.add_argument("--floor", required=True)
    ap_.add_argument("--folds", type=int, default=5)
    ap_.add_argument("--seed", type=int, default=0)
    ap_.add_argument("--losses", default="ls,huber,cauchy,huber-nlos0.5,cauchy-nlos0.7",
                     help="comma-separated; LOSS-nlosK sets nlos_k=K")
    args = ap_.parse_args(argv)

    def run() -> int:
        paths = trace_paths(args.floor)
        traces = [load_trace(p) for p in paths]
        ids = [_trace_id(p) for p in paths]
        rng = np.random.default_rng(args.seed)
        fold = rng.permutation(len(paths)) % args.folds
        out: dict[str, Any] = {}
        for name in args.losses.split(","):
            loss, _, nk = name.partition("-nlos")
            cfg = CalibrationConfig(loss=loss, nlos_k=float(nk) if nk else None)
            res_all, n_ok, secs = [], [], []
            for f in range(args.folds):
                tr = [t for t, k in zip(traces, fold, strict=True) if k != f]
                te = [t for t, k in zip(traces, fold, strict=True) if k == f]
                t0 = time.perf_counter()
                tr_ids = [i for i, k in zip(ids, fold, strict=True) if k != f]
                amap = fit_apmap(survey_readings(tr, trace_ids=tr_ids), cfg)
                secs.append(time.perf_counter() - t0)
                res = residuals(amap, survey_readings(te))
                res_all.append(res[np.isfinite(res)])
                n_ok.append(int(amap.usable.sum()))
            rr = np.concatenate(res_all)
            out[name] = {"held_out_median_abs_residual_db": float(np.median(np.abs(rr))),
                         "held_out_mean_residual_db": float(np.mean(rr)), "held_out_readings": int(rr.size),
                         "bssids_ok_per_fold": n_ok, "fit_seconds_mean": float(np.mean(secs))}
        print(json.dumps(out, indent=1))
        return 0

    return guarded("python -m deeplocnet.sites.apmap_calibration", run)


if __name__ == "__main__":
    sys.exit(_main())
