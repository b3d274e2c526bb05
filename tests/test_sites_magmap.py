"""sites/magmap.py: the magnetic map from survey walks over a planted field, traces without a
magnetometer, the CLI; and the unknown start's use of it in experiments/trace_filters.py."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from deeplocnet.runtime.magmap import load_magmap
from deeplocnet.sites.magmap import fit_magmap, magnet_samples, main


def field(xy: np.ndarray) -> np.ndarray:
    return 48.0 + 10.0 * np.exp(-((xy[:, 0] - 20.0) ** 2 + (xy[:, 1] - 10.0) ** 2) / 72.0)


def walk(rng: np.random.Generator, y0: float, offset_ut: float = 0.0) -> SimpleNamespace:
    """A straight walk along x at height y0 (1.2 m/s, waypoints every 5 s, 50 Hz magnetometer in
    a random orientation: only the magnitude is planted)."""
    t = np.arange(0.0, 30.0, 0.02)
    xy = np.stack([1.2 * t, np.full(t.size, y0)], axis=1)
    u = rng.normal(size=(t.size, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    mag = field(xy) + offset_ut + rng.normal(0, 0.5, t.size)
    wp_t = np.arange(0.0, 30.0, 5.0)
    return SimpleNamespace(waypoints=np.stack([wp_t, 1.2 * wp_t, np.full(wp_t.size, y0)], axis=1),
                           magnet=np.column_stack([t, u * mag[:, None], np.full(t.size, 3.0)]))


def test_fit_magmap_recovers_the_planted_field_along_the_walks() -> None:
    rng = np.random.default_rng(0)
    mm = fit_magmap([walk(rng, y) for y in np.arange(0.0, 20.1, 1.0)])
    assert mm is not None and mm.meta["n_traces"] == 21
    q = np.stack([rng.uniform(5, 30, 300), rng.uniform(2, 18, 300)], axis=1)
    m, w = mm.at(q)
    assert np.abs(m - field(q)).max() < 1.5      # a 2 m kernel on a 6 m bump lowers its peak by 1 uT
    assert np.abs(m - field(q)).mean() < 0.4
    assert (w > 0.9).all()


def test_traces_without_magnetometer_add_nothing() -> None:
    rng = np.random.default_rng(1)
    bare = SimpleNamespace(waypoints=np.array([[0.0, 0.0, 0.0], [5.0, 6.0, 0.0]]), magnet=np.zeros((0, 5)))
    one_wp = walk(rng, 0.0)
    one_wp.waypoints = one_wp.waypoints[:1]
    assert magnet_samples(bare)[1].size == 0 and magnet_samples(one_wp)[1].size == 0
    assert fit_magmap([bare, one_wp]) is None
    assert fit_magmap([]) is None
    with pytest.raises(ValueError, match="sample_hz"):
        fit_magmap([walk(rng, 0.0)], sample_hz=0.0)


def test_cli_writes_a_map_of_real_traces(tmp_path, capsys) -> None:
    from pathlib import Path

    f1 = Path(__file__).resolve().parents[2] / "shared" / "data" / "ilc2020" / "site1" / "F1"
    if not f1.is_dir():
        f1 = Path("/work/shared/data/ilc2020/site1/F1")
    from deeplocnet.sites.apmap_calibration import _trace_id, trace_paths

    ids = [_trace_id(p) for p in trace_paths(f1)[:3]]
    out = tmp_path / "magmap.npz"
    assert main(["--floor", str(f1), "--traces", *ids, "--out", str(out)]) == 0
    mm = load_magmap(out)
    assert mm.meta["n_traces"] == 3 and 20.0 < mm.field_mean < 80.0
    assert main(["--floor", str(tmp_path / "none"), "--out", str(out)]) == 2
    assert "error:" in capsys.readouterr().err


def test_unknown_start_weighs_the_magnetometer_and_the_known_start_does_not(monkeypatch) -> None:
    """filter_track: with a magnetic map on the survey, the unknown start weighs one window a
    second (after steps and scans at the same time) and the known start never."""
    from deeplocnet.experiments import trace_filters as tf
    from deeplocnet.runtime.magmap import MagEvidence

    rng = np.random.default_rng(2)
    tr = walk(rng, 5.0)
    tr.wifi = SimpleNamespace(t=np.zeros(0), n_scans=0, matrix=lambda vocab, fresh_only: np.zeros((0, 1)))
    from deeplocnet.runtime.apmap import APMap
    amap = APMap(bssids=["a"], positions=np.array([[10.0, 5.0]]), ref_dbm=np.array([-40.0]),
                 exponent=np.array([2.0]), residual_std_db=np.array([4.0]), count=np.array([50]),
                 quality=["ok"], freq_mhz=np.array([2437.0]), floor="F", frame="map", min_distance_m=1.0)
    survey = SimpleNamespace(amap=amap, wknn=None, floor_map=None,
                             bounds=np.array([[0.0, 0.0], [40.0, 20.0]]),
                             magmap=fit_magmap([walk(rng, y) for y in np.arange(0.0, 20.1, 2.0)]))
    steps = np.stack([np.arange(0.5, 30.0, 0.5), np.full(59, 0.6), np.zeros(59)], axis=1)
    calls: list[int] = []
    orig = MagEvidence.log_likelihood

    def spy(self, xy, y):
        calls.append(xy.shape[0])
        return orig(self, xy, y)

    monkeypatch.setattr(MagEvidence, "log_likelihood", spy)
    track, _ = tf.filter_track(tr, steps, survey, algo="pf", start="unknown", start_xy=None,
                               n_particles=20, rng=np.random.default_rng(0))
    assert len(calls) == 30 and set(calls) == {20 * tf.UNKNOWN_PARTICLE_FACTOR}
    assert track.t.size == 59 + 30 + 1
    calls.clear()
    known, _ = tf.filter_track(tr, steps, survey, algo="pf", start="known", start_xy=np.array([0.0, 5.0]),
                               n_particles=20, rng=np.random.default_rng(0))
    survey.magmap = None
    again, _ = tf.filter_track(tr, steps, survey, algo="pf", start="known", start_xy=np.array([0.0, 5.0]),
                               n_particles=20, rng=np.random.default_rng(0))
    assert not calls
    np.testing.assert_array_equal(known.xy, again.xy)


def test_build_survey_makes_a_magnetic_map_only_when_asked() -> None:
    """Not adopted (experiments/trace_filters.py): evaluate-traces' surveys carry none."""
    from pathlib import Path

    from deeplocnet.experiments.traces import TraceEvalConfig, build_survey, floor_bounds
    from deeplocnet.runtime.magmap import MagMap
    from deeplocnet.sites.apmap_calibration import _trace_id, trace_paths
    from deeplocnet.sites.phone_trace import load_trace

    f1 = Path(__file__).resolve().parents[2] / "shared" / "data" / "ilc2020" / "site1" / "F1"
    if not f1.is_dir():
        f1 = Path("/work/shared/data/ilc2020/site1/F1")
    paths = trace_paths(f1)[:3]
    traces, ids = [load_trace(p) for p in paths], [_trace_id(p) for p in paths]
    cfg = TraceEvalConfig(folds=2, seed=0, start="unknown", methods=("pf",)).check()
    bounds = floor_bounds(f1)
    assert build_survey(traces, ids, cfg, bounds, None).magmap is None
    assert isinstance(build_survey(traces, ids, cfg, bounds, None, magnetic=True).magmap, MagMap)
