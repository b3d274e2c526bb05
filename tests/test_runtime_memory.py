"""Fixed-size filters: memory growth over 2000 steps and the construction budget, by tracemalloc.

numpy reports its data buffers to tracemalloc, so these figures include every
array the filters allocate. Everything the loop feeds the filters is built
before tracing starts, and the runs are seeded, so the numbers are
deterministic (they do not depend on timing or on other processes).
"""

from __future__ import annotations

import json
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from deeplocnet.runtime import Classifier, FastSLAM, ParticleFilter, RangingModel
from deeplocnet.runtime.floormap import FloorMap

KIB, MIB = 1024, 1024 * 1024


def make_lut(path: Path) -> Classifier:
    de_axis = np.expm1(np.linspace(0, np.log1p(60.0), 64))
    dr_axis = np.expm1(np.linspace(0, np.log1p(300.0), 96))
    z = 6.0 * (np.log1p(dr_axis[None, :]) - np.log1p(de_axis[:, None])) - 3.0
    np.savez(path, de_axis=de_axis, dr_axis=dr_axis, p_los=(1 / (1 + np.exp(z))).astype(np.float32),
             meta=np.str_(json.dumps({"schema": 1, "kind": "lut", "axis_transform": "log1p"})))
    return Classifier.load(path)


def stream(n_steps: int, m: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """APs, motion steps and scans of a random walk: varying sets of APs heard, some invalid readings."""
    rng = np.random.default_rng(seed)
    aps = rng.uniform(0, 40, (m, 2))
    steps = rng.normal(0, 0.7, (n_steps, 2))
    pos = 20 + np.cumsum(steps, axis=0)
    pos = 20 + (pos - 20) % 15                             # stay inside the building
    dist = np.linalg.norm(aps[None] - pos[:, None], axis=2)
    scans = RangingModel().rssi(dist) + rng.normal(0, 3, dist.shape) - 6 * (rng.random(dist.shape) < 0.3)
    scans[rng.random(dist.shape) < 0.25] = np.nan          # not heard
    scans[::97, 0] = 7.0                                   # an invalid reading now and then
    scans[::131] = np.nan                                  # an empty scan now and then
    scans[::53] = RangingModel().rssi(dist[::53])          # now and then every AP heard
    return aps, steps, scans


@pytest.mark.parametrize("cls", [ParticleFilter, FastSLAM])
def test_2000_steps_do_not_grow_memory(cls: type[ParticleFilter], tmp_path: Path) -> None:
    n_steps, warm = 2000, 20
    aps, steps, scans = stream(n_steps + warm, 20, seed=1)
    clf = make_lut(tmp_path / "lut.npz")
    f = cls(aps, n_particles=3000, mode="sc", classifier=clf, measurement_std=4.0, motion_std=0.3,
            initial_position=[20.0, 20.0], seed=0)
    for t in range(warm):
        f.predict(steps[t])
        f.update(scans[t])
        f.estimate()
    resamples = f.n_resamples
    tracemalloc.start()
    try:
        start = tracemalloc.get_traced_memory()[0]
        tracemalloc.reset_peak()
        for t in range(warm, warm + n_steps):
            f.predict(steps[t])
            f.update(scans[t])
            f.estimate()
        end, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    growth, transient = end - start, peak - start
    print(f"{cls.__name__} 3000x20 sc: nbytes {f.nbytes}, growth {growth} B over {n_steps} steps, "
          f"peak transient {transient} B")
    assert growth < 256 * KIB
    # nothing (M, N)-sized (240 KB here) is allocated per step, only small index arrays and cast buffers
    assert transient < 3000 * 20 * 4
    assert f.n_resamples > resamples and f.rejected_readings > 0
    assert np.all(np.isfinite(f.estimate()[0]))
    if isinstance(f, FastSLAM):  # 2000 float32 rank-1 downdates later, every AP covariance is still PSD
        means, covs = f.particle_maps()
        assert np.isfinite(means).all() and np.linalg.eigvalsh(covs).min() > 0


def test_fastslam_3d_45_aps_construction_budget(tmp_path: Path) -> None:
    clf = make_lut(tmp_path / "lut.npz")
    aps = np.random.default_rng(2).uniform(0, 50, (45, 3))
    tracemalloc.start()
    try:
        start = tracemalloc.get_traced_memory()[0]
        tracemalloc.reset_peak()
        fs = FastSLAM(aps, ap_std=1.0, n_particles=3000, mode="sc", classifier=clf, seed=0)
        end, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    print(f"FastSLAM 3000x45x3D sc: nbytes {fs.nbytes}, construction holds {end - start} B, "
          f"peak {peak - start} B")
    assert peak - start < 24 * MIB
    # nbytes accounts for what construction holds (the LUT table existed before)
    assert abs((end - start) - (fs.nbytes - clf.stored.nbytes)) < 64 * KIB
    # and a step on top of it stays within the budget too (scratch was reserved up front)
    rssi = RangingModel().rssi(np.linalg.norm(aps - 25.0, axis=1))
    tracemalloc.start()
    try:
        start = tracemalloc.get_traced_memory()[0]
        tracemalloc.reset_peak()
        fs.predict([0.1, 0.0, 0.0])
        fs.update(rssi)
        end, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert end - start < 64 * KIB and peak - start < 1 * MIB


def office_map() -> FloorMap:
    """40 m x 40 m at 0.2 m: outer walls and a cross of inner walls with 2 m doors."""
    occ = np.zeros((200, 200), dtype=bool)
    occ[[0, -1], :] = True
    occ[:, [0, -1]] = True
    occ[100, :] = occ[:, 100] = True
    occ[100, 40:50] = occ[100, 150:160] = occ[40:50, 100] = occ[150:160, 100] = False
    return FloorMap(occ, resolution=0.2, origin=(0.0, 0.0))


@pytest.mark.parametrize("cls, mode", [(ParticleFilter, "mix"), (FastSLAM, "mix")])
def test_pose_map_db_2000_steps_do_not_grow_memory(cls: type[ParticleFilter], mode: str,
                                                   tmp_path: Path) -> None:
    """Issue 13's filter (pose state, floor map, dB likelihood, a global start over the free
    cells, tempered) and all three predict forms: the same budgets as the paper's filter."""
    n_steps, warm = 2000, 20
    aps, steps, scans = stream(n_steps + warm, 20, seed=1)
    clf = make_lut(tmp_path / "lut.npz")
    fm = office_map()
    f = cls(aps, n_particles=3000, mode=mode, classifier=clf, likelihood="db", pose=True, floor_map=fm,
            motion_std=0.3, seed=0)
    bare = cls(aps, n_particles=3000, mode=mode, classifier=clf, likelihood="db", pose=True, seed=0)
    assert f.nbytes - bare.nbytes == fm.nbytes + 3000   # the map (raster, scratch), the blocked flags

    def step(t: int) -> None:
        dx, dy = steps[t]
        if t % 3 == 0:
            f.predict(steps[t])
        elif t % 3 == 1:
            f.predict_odometry(float(np.hypot(dx, dy)), 0.0, 0.05)
        else:
            f.predict_step(float(np.hypot(dx, dy)), float(np.arctan2(dy, dx)))
        f.update(scans[t])
        f.estimate()
        f.estimate_heading()

    for t in range(warm):
        step(t)
    resamples = f.n_resamples
    tracemalloc.start()
    try:
        start = tracemalloc.get_traced_memory()[0]
        tracemalloc.reset_peak()
        for t in range(warm, warm + n_steps):
            step(t)
        end, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    growth, transient = end - start, peak - start
    print(f"{cls.__name__} 3000x20 {mode} pose+map+db: nbytes {f.nbytes}, growth {growth} B over "
          f"{n_steps} steps, peak transient {transient} B")
    assert growth < 256 * KIB
    assert transient < 3000 * 20 * 4
    assert f.n_resamples > resamples and f.rejected_readings > 0
    assert np.all(np.isfinite(f.estimate()[0])) and np.isfinite(f.estimate_heading()[0])
    if isinstance(f, FastSLAM):
        means, covs = f.particle_maps()
        assert np.isfinite(means).all() and np.linalg.eigvalsh(covs).min() > 0


def test_pose_map_db_construction_holds_what_nbytes_says(tmp_path: Path) -> None:
    clf = make_lut(tmp_path / "lut.npz")
    aps = np.random.default_rng(2).uniform(0, 40, (20, 2))
    fm = office_map()
    held = fm.nbytes
    tracemalloc.start()
    try:
        start = tracemalloc.get_traced_memory()[0]
        fs = FastSLAM(aps, ap_std=1.0, n_particles=3000, mode="mix", classifier=clf, likelihood="db",
                      pose=True, floor_map=fm, seed=0)
        end = tracemalloc.get_traced_memory()[0]
    finally:
        tracemalloc.stop()
    # the map's raster existed before; its scratch was reserved by the filter
    assert fs.nbytes > held + clf.stored.nbytes
    assert abs((end - start) - (fs.nbytes - clf.stored.nbytes - held)) < 64 * KIB
