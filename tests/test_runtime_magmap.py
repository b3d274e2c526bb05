"""runtime/magmap.py: the magnitude map against a brute-force kernel regression and a planted
field, the offset-marginalised evidence against the joint Gaussian and a per-particle loop, the
windows against a loop, the file's round trip and its refusals."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from deeplocnet.runtime.magmap import (
    MagEvidence,
    MagMap,
    load_magmap,
    save_magmap,
    window_magnitude,
)


def planted(xy: np.ndarray) -> np.ndarray:
    return 45.0 + 8.0 * np.sin(xy[:, 0] / 5.0) * np.cos(xy[:, 1] / 7.0)


def test_map_matches_a_brute_force_kernel_regression() -> None:
    rng = np.random.default_rng(0)
    xy = rng.uniform([0, 0], [12, 9], (300, 2))
    v = rng.normal(45.0, 5.0, 300)
    mm = MagMap.from_samples(xy, v, cell_m=0.5, bandwidth_m=1.0)
    ij = np.floor((xy - mm.origin) / 0.5).astype(int)       # each sample's cell
    r = 6                                                    # 3 bandwidths in cells
    for a in range(0, mm.shape[0], 5):
        for b in range(0, mm.shape[1], 4):
            d = ij - [a, b]
            near = (np.abs(d) <= r).all(axis=1)              # the separable kernel is cut per axis
            w = np.exp(-0.5 * ((d[near] * 0.5) ** 2).sum(axis=1) / 1.0)
            want_m = (w @ v[near] + v.mean()) / (w.sum() + 1.0)
            assert math.isclose(float(mm.mean[a, b]), want_m, rel_tol=1e-5)
            assert math.isclose(float(mm.weight[a, b]), w.sum() / (w.sum() + 1.0), rel_tol=1e-5, abs_tol=1e-7)
    assert math.isclose(mm.field_mean, float(v.mean())) and math.isclose(mm.field_var, float(v.var()))


def test_map_recovers_a_planted_field_where_surveyed() -> None:
    rng = np.random.default_rng(1)
    xy = rng.uniform([0, 0], [60, 40], (40000, 2))
    mm = MagMap.from_samples(xy, planted(xy) + rng.normal(0, 2.0, xy.shape[0]))
    q = rng.uniform([5, 5], [55, 35], (500, 2))
    m, w = mm.at(q)
    # a 2 m kernel on a 5-7 m field: about 8 % smoothing bias at the peaks (0.7 uT), noise 2 uT
    assert np.abs(m - planted(q)).max() < 1.2
    assert np.abs(m - planted(q)).mean() < 0.4
    assert (w > 0.95).all()
    far_m, far_w = mm.at(np.array([[500.0, 500.0], [-100.0, 3.0]]))
    assert (far_w == 0).all() and np.allclose(far_m, mm.field_mean)


def test_evidence_equals_the_joint_gaussian_with_the_offset_marginalised() -> None:
    """Weight 1 everywhere: the sequential predictive densities multiply to the marginal of
    y - m = b + e (b ~ N(0, tau^2), e ~ N(0, std^2) per window), per particle."""
    rng = np.random.default_rng(2)
    mm = MagMap(mean=rng.normal(45, 6, (20, 20)), weight=np.ones((20, 20)), origin=np.zeros(2),
                cell_m=1.0, field_mean=45.0, field_var=36.0)
    n, t, std, tau = 7, 9, 4.0, 10.0
    paths = rng.uniform(0, 20, (t, n, 2))
    y = rng.normal(50, 5, t)
    ev = MagEvidence(mm, n_particles=n, std_ut=std, offset_std_ut=tau)
    total = np.zeros(n)
    for k in range(t):
        total += ev.log_likelihood(paths[k], y[k])
    cov = std**2 * np.eye(t) + tau**2 * np.ones((t, t))
    for p in range(n):
        r = y - mm.at(paths[:, p])[0]
        _, logdet = np.linalg.slogdet(cov)
        want = -0.5 * (r @ np.linalg.solve(cov, r) + logdet)   # without the 2 pi constants
        assert math.isclose(total[p], want, rel_tol=1e-9, abs_tol=1e-9)


def test_evidence_matches_a_loop_with_partial_coverage_and_follows_resampling() -> None:
    rng = np.random.default_rng(3)
    mm = MagMap(mean=rng.normal(45, 6, (10, 10)), weight=rng.uniform(0, 1, (10, 10)),
                origin=np.array([-1.0, 2.0]), cell_m=2.0, field_mean=44.0, field_var=30.0)
    n, std, tau = 5, 5.0, 10.0
    ev = MagEvidence(mm, n_particles=n, std_ut=std, offset_std_ut=tau)
    s, cnt = [0.0] * n, [0] * n
    for _ in range(6):
        xy = rng.uniform(-1, 19, (n, 2))
        y = float(rng.normal(47, 5))
        got = ev.log_likelihood(xy, y)
        for p in range(n):
            i, j = int((xy[p, 0] + 1) // 2), int((xy[p, 1] - 2) // 2)
            inside = 0 <= i < 10 and 0 <= j < 10
            m = float(mm.mean[i, j]) if inside else 44.0
            w = float(mm.weight[i, j]) if inside else 0.0
            prec = 1 / tau**2 + cnt[p] / std**2
            var = std**2 + (1 - w) * 30.0 + 1 / prec
            want = -0.5 * ((y - m - s[p] / prec) ** 2 / var + math.log(var))
            assert math.isclose(got[p], want, rel_tol=1e-6)
            s[p] += (y - m) / std**2
            cnt[p] += 1
        idx = rng.integers(0, n, n)
        ev.follow(idx)
        s, cnt = [s[q] for q in idx], [cnt[q] for q in idx]
    np.testing.assert_allclose(ev.s, s)
    ev.reset()
    assert not ev.s.any() and not ev.n.any()


def test_window_magnitude_matches_a_loop() -> None:
    rng = np.random.default_rng(4)
    t = np.sort(rng.uniform(0, 10.3, 400))
    t[:5] = [0.0, 0.0, 0.5, 1.0, 1.5]                  # a sample exactly at a window's end
    t = np.sort(t)
    b = rng.normal(0, 30, (400, 3))
    ends, y = window_magnitude(t, b, window_s=1.0)
    mag = np.linalg.norm(b, axis=1)
    want_e, want_y = [], []
    for k in range(11):
        lo, hi = t[0] + k, t[0] + k + 1
        sel = (t > lo) & (t <= hi) if k else (t >= lo) & (t <= hi)
        if sel.any():
            want_e.append(hi)
            want_y.append(mag[sel].mean())
    np.testing.assert_allclose(ends, want_e)
    np.testing.assert_allclose(y, want_y)
    e0, y0 = window_magnitude(np.zeros(0), np.zeros((0, 3)))
    assert e0.size == 0 and y0.size == 0


def test_file_round_trip_and_refusals(tmp_path) -> None:
    rng = np.random.default_rng(5)
    xy = rng.uniform(0, 30, (2000, 2))
    mm = MagMap.from_samples(xy, planted(xy))
    p = tmp_path / "magmap.npz"
    save_magmap(mm, p, source="test")
    got = load_magmap(p)
    np.testing.assert_array_equal(got.mean, mm.mean)
    np.testing.assert_array_equal(got.weight, mm.weight)
    assert got.cell_m == mm.cell_m and got.field_var == mm.field_var
    assert got.meta["source"] == "test" and got.meta["bandwidth_m"] == 2.0
    q = rng.uniform(0, 30, (50, 2))
    np.testing.assert_array_equal(got.at(q)[0], mm.at(q)[0])

    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="bad.npz: not an .npz"):
        load_magmap(bad)
    with pytest.raises(FileNotFoundError):
        load_magmap(tmp_path / "none.npz")
    fields = dict(np.load(p))
    for key, value, msg in (("weight", None, "field 'weight' missing"),
                            ("origin", np.zeros(3), "field 'origin'"),
                            ("meta", np.array(json.dumps({"kind": "other", "schema": 1})), "field 'meta'"),
                            ("weight", np.full(mm.mean.shape, 2.0, np.float32), "weight has values outside")):
        f = dict(fields)
        if value is None:
            del f[key]
        else:
            f[key] = value
        q = tmp_path / f"m_{key}.npz"
        np.savez(q, **f)
        with pytest.raises(ValueError, match=msg):
            load_magmap(q)


def test_bad_arguments_name_the_parameter() -> None:
    mm = MagMap.from_samples(np.array([[0.0, 0.0], [1.0, 1.0]]), np.array([40.0, 50.0]))
    for kw, msg in (({"n_particles": 0}, "n_particles"), ({"n_particles": 3, "std_ut": -1.0}, "std_ut"),
                    ({"n_particles": 3, "offset_std_ut": math.inf}, "offset_std_ut")):
        with pytest.raises(ValueError, match=msg):
            MagEvidence(mm, **kw)
    ev = MagEvidence(mm, n_particles=3)
    with pytest.raises(ValueError, match="xy has shape"):
        ev.log_likelihood(np.zeros((2, 2)), 40.0)
    with pytest.raises(ValueError, match="y_ut"):
        ev.log_likelihood(np.zeros((3, 2)), math.nan)
    with pytest.raises(ValueError, match="index"):
        ev.follow(np.array([0, 1, 3]))
    with pytest.raises(ValueError, match="xy has 1 samples"):
        MagMap.from_samples(np.zeros((1, 2)), np.zeros(1))
    with pytest.raises(ValueError, match="bandwidth_m"):
        MagMap.from_samples(np.zeros((2, 2)), np.zeros(2), bandwidth_m=0.0)
    with pytest.raises(ValueError, match="window_s"):
        window_magnitude(np.zeros(2), np.zeros((2, 3)), window_s=0.0)
