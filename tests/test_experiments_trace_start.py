"""experiments/trace_filters.py: the densest mode's mean, the fingerprint density, the unknown
start that begins over the whole floor and the smoothed track (a real F1 trace)."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from deeplocnet.experiments import trace_filters as tf
from deeplocnet.experiments.wknn import WKNN

F1 = Path(__file__).resolve().parents[2] / "shared" / "data" / "ilc2020" / "site1" / "F1"
if not F1.is_dir():
    F1 = Path("/work/shared/data/ilc2020/site1/F1")


def test_mode_mean_takes_the_heavier_mode_not_the_middle() -> None:
    rng = np.random.default_rng(0)
    a = rng.normal([10.0, 10.0], 1.0, (600, 2))
    b = rng.normal([30.0, 10.0], 1.0, (400, 2))
    xy = np.vstack([a, b])
    w = np.full(1000, 1e-3)
    got = tf.mode_mean(xy, w)
    assert np.hypot(*(got - a.mean(axis=0))) < 0.3          # the weighted mean is at x = 18
    w2 = np.where(np.arange(1000) < 600, 0.2, 0.8) / (600 * 0.2 + 400 * 0.8)
    assert np.hypot(*(tf.mode_mean(xy, w2) - b.mean(axis=0))) < 0.3   # weights decide, not counts
    one = rng.normal([5.0, -3.0], 1.0, (500, 2))              # one tight mode: the weighted mean
    wo = rng.random(500)
    wo /= wo.sum()
    np.testing.assert_allclose(tf.mode_mean(one, wo), wo @ one, atol=1e-9)


def test_fingerprint_density_peaks_at_the_neighbours_and_integrates_to_one() -> None:
    pos = np.array([[10.0, 10.0], [40.0, 40.0], [70.0, 10.0]])
    fp = np.array([[-50.0, -90.0, -60.0], [-70.0, -70.0, -60.0], [-90.0, -50.0, -60.0]])
    wk = WKNN(fp, pos, ["a", "b", "c"], k=3)
    scans = np.array([[-50.0, -90.0, -60.0], [-50.0, np.nan, np.nan]])   # scan 1: 1 AP, not placeable
    trace = SimpleNamespace(wifi=SimpleNamespace(n_scans=2, matrix=lambda vocab, fresh_only: scans))
    area = 100.0 * 60.0
    fd = tf.start_density(wk, trace, area)
    assert fd.placeable.tolist() == [True, False]
    g = np.stack(np.meshgrid(np.arange(0.25, 100, 0.5), np.arange(0.25, 60, 0.5)), axis=-1).reshape(-1, 2)
    dens = np.exp(fd.log_density(0, g))
    assert math.isclose(float(dens.sum()) * 0.25, 1.0, rel_tol=0.02)
    near = fd.log_density(0, np.array([[10.0, 10.0], [40.0, 40.0], [95.0, 55.0]]))
    assert near[0] > near[1] > near[2]                       # the exact match weighs most
    assert math.isclose(near[2], math.log(tf.FP_OUTLIER / area), rel_tol=1e-6)


def test_unknown_start_begins_over_the_floor_and_settles_on_the_first_scans_neighbours() -> None:
    """A real F1 trace, surveyed on the others: no estimate before the first placeable scan
    (NaN rows: the filter knows nothing yet), and at that scan the estimate is at its
    fingerprint neighbours (not the floor's middle), with 10x the particles."""
    from deeplocnet.experiments.traces import TraceEvalConfig, build_survey, floor_bounds, load_floor_map
    from deeplocnet.sites.apmap_calibration import _trace_id, trace_paths
    from deeplocnet.sites.phone_trace import load_trace

    paths = trace_paths(F1)[:12]
    traces = [load_trace(p) for p in paths]
    cfg = TraceEvalConfig(start="unknown", methods=("pf",))
    survey = build_survey(traces[1:], [_trace_id(p) for p in paths[1:]], cfg, floor_bounds(F1),
                          load_floor_map(F1))
    tr = traces[0]
    fd = tf.start_density(survey.wknn, tr, 1.0)
    s0 = int(np.flatnonzero(fd.placeable)[0])
    hood = fd.w[s0] @ fd.pos[s0]
    steps = np.zeros((0, 3))                                  # no motion: the start alone
    got, none = tf.filter_track(tr, steps, survey, algo="pf", start="unknown", start_xy=None,
                                n_particles=200, rng=np.random.default_rng(0))
    assert none is None
    spread = np.hypot(*(fd.pos[s0] - hood).T).max()
    at = int(np.flatnonzero(got.t == tr.wifi.t[s0])[-1])
    assert np.isnan(got.xy[:at]).all() and np.isfinite(got.xy[at:]).all()
    assert np.hypot(*(got.xy[at] - hood)) < spread + 2 * tf.FP_STD_M
    # smoothing leaves the online run alone, and its track differs (it sees the later scans)
    again, smoothed = tf.filter_track(tr, steps, survey, algo="pf", start="unknown", start_xy=None,
                                      n_particles=200, rng=np.random.default_rng(0), smooth=True)
    assert smoothed is not None
    np.testing.assert_array_equal(again.xy, got.xy)
    np.testing.assert_array_equal(smoothed.t, got.t)
    assert np.abs(smoothed.xy[at] - got.xy[at]).max() > 1e-6
    np.testing.assert_allclose(smoothed.xy[-1], got.xy[-1])   # at the end both are the final cloud


def test_unknown_start_uses_its_own_db_std_inflation() -> None:
    """The known start's filter inflates each AP's dB std by DB_STD_SCALE, the unknown start's
    by UNKNOWN_DB_STD_SCALE (both from the same floored per-AP std)."""
    from deeplocnet.runtime.apmap import APMap

    amap = APMap(bssids=["aa:00:00:00:00:01", "aa:00:00:00:00:02"], positions=[[5.0, 5.0], [15.0, 5.0]],
                 ref_dbm=[-40.0, -42.0], exponent=[2.5, 3.0], residual_std_db=[2.0, 5.0], count=[50, 60],
                 quality=["ok", "ok"], freq_mhz=[2437.0, 5180.0])
    floored = np.array([tf.MIN_DB_STD, 5.0])
    np.testing.assert_allclose(tf.filter_options(amap)["db_std"], floored * tf.DB_STD_SCALE)
    bounds = np.array([[0.0, 0.0], [20.0, 10.0]])
    for start_xy, scale in ((np.array([10.0, 5.0]), tf.DB_STD_SCALE), (None, tf.UNKNOWN_DB_STD_SCALE)):
        for algo in tf.ALGOS:
            flt = tf.make_filter(amap, algo=algo, floor_map=None, bounds=bounds, start_xy=start_xy,
                                 n_particles=50, rng=np.random.default_rng(0))
            assert flt.db is not None
            np.testing.assert_allclose(np.sqrt(flt.db.var), floored * scale, rtol=1e-6)
    assert tf.UNKNOWN_DB_STD_SCALE != tf.DB_STD_SCALE
