"""runtime/wallcount.py and the dB likelihood's multi-wall term (``wall_loss_db``).

The raster is checked against a slow per-segment loop over the same sub-steps (Python
floats, one point at a time) and against counts read off a hand-made map; the filter's
likelihood with the wall term against a per-particle float64 loop; ``wall_loss_db=0``
against a filter built without the option; memory and bad arguments. The learned loss
(``wall_loss_learn``, ``WallLoss``): the same loop with each particle's own loss, the off
switch, nbytes, bad arguments, and a planted loss recovered from simulated scans.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from deeplocnet.runtime import Classifier, FastSLAM, ParticleFilter
from deeplocnet.runtime.floormap import FloorMap
from deeplocnet.runtime.wallcount import WallCounts, WallLoss

RES = 0.1            # the hand map's cell (m)


def hand_map() -> FloorMap:
    """A 6 m x 4 m floor at 0.1 m: a vertical wall at x = 2.0-2.1 m with a door (y 1.0-1.8 m),
    a thick vertical wall at x = 4.0-4.3 m, a horizontal wall at y = 3.0-3.1 m for x < 2 m."""
    occ = np.zeros((40, 60), dtype=bool)
    occ[:, 20] = True
    occ[10:18, 20] = False                     # the door
    occ[:, 40:43] = True
    occ[30, :20] = True
    return FloorMap(occ, resolution=RES, origin=(1.0, -2.0))


def ref_count(clear: NDArray[np.uint8], a: tuple[float, float], c: tuple[float, float], s: float,
              cap: int) -> int:
    """Walls entered along a -> c (local metres), one point at a time: each step max(clearance
    - 1, s / RES) cells, the last point c itself (outside the map: open, clearance 1)."""
    h, w = clear.shape

    def at(u: float, v: float) -> int:
        col = int(min(max(math.floor(u / RES) + 1.0, 0.0), w + 1.0)) - 1
        row = int(min(max(math.floor(v / RES) + 1.0, 0.0), h + 1.0)) - 1
        return int(clear[row, col]) if 0 <= col < w and 0 <= row < h else 1

    du, dv = c[0] - a[0], c[1] - a[1]
    dist = math.hypot(du, dv)
    ux, uy = (du / dist, dv / dist) if dist > 0 else (0.0, 0.0)
    prev, n, t = at(a[0], a[1]) == 0, 0, 0.0
    while True:
        cl = at(a[0] + t * ux, a[1] + t * uy)
        o = cl == 0
        n += o and not prev
        prev = o
        if not t < dist:
            return min(n, cap)
        t = min(t + max(cl - 1.0, s / RES) * RES, dist)


@pytest.mark.parametrize("resolution, cap", [(0.5, 5), (0.3, 2)])
def test_raster_matches_per_segment_loop(resolution: float, cap: int) -> None:
    fm = hand_map()
    aps = np.array([[1.55, -1.45], [6.2, 1.0], [4.1, 0.5], [0.5, 3.0], [2.05, 2.55]])   # world
    wc = WallCounts(fm, aps, resolution_m=resolution, max_walls=cap)
    clear = np.asarray(fm.clearance)
    cu, cv = wc.centres()
    assert wc.counts.shape == (5, wc.rows, wc.cols) and wc.counts.dtype == np.uint8
    for j in range(len(aps)):
        a = (float(wc.aps_local[j, 0]), float(wc.aps_local[j, 1]))
        ref = [ref_count(clear, a, (float(u), float(v)), wc.substep_m, cap)
               for u, v in zip(cu, cv, strict=True)]
        np.testing.assert_array_equal(wc.counts[j].ravel(), ref)
    assert wc.counts.max() == min(cap, 3) and wc.counts.min() == 0     # three walls at most here


def test_hand_counts_read_off_the_map() -> None:
    fm = hand_map()                                   # world = local + (1, -2)
    wc = WallCounts(fm, [[1.5, -1.5]], resolution_m=0.25)
    # world points: beside the AP, past the first wall, past both, through the door, above y = 3
    pts = np.array([[2.0, -1.0], [4.0, -1.5], [6.0, -1.5], [4.0, 0.0], [1.6, 1.5], [3.0, 1.5]])
    np.testing.assert_array_equal(wc.count_at(pts[:, 0], pts[:, 1])[0], [0, 1, 2, 0, 1, 2])
    wc.reserve(4)
    wc.locate(pts[:4, 0], pts[:4, 1])
    out = np.ones((1, 4), dtype=np.float32)
    wc.add_loss(np.array([0]), 2.5, out)
    np.testing.assert_array_equal(out[0], [1.0, 3.5, 6.0, 1.0])


def test_max_distance_caps_far_cells_and_rotation_is_followed() -> None:
    fm = hand_map()
    full = WallCounts(fm, [[1.5, -1.5]], resolution_m=0.5)
    near = WallCounts(fm, [[1.5, -1.5]], resolution_m=0.5, max_distance_m=2.0)
    pf = make_pf(scene(), "nc", wall_loss_db=1.0, wall_count_resolution_m=0.5, wall_count_range_m=2.0)
    assert pf.db is not None and pf.db.walls is not None and pf.db.walls.max_distance_m == 2.0
    cu, cv = full.centres()
    far = np.hypot(cu - 0.5, cv - 0.5) > 2.0
    np.testing.assert_array_equal(near.counts[0].ravel()[~far], full.counts[0].ravel()[~far])
    assert np.all(near.counts[0].ravel()[far] == near.max_walls)
    # the same map turned by 90 degrees about its origin: the same counts at the turned points
    rot = FloorMap(np.asarray(fm.occupied), resolution=RES, origin=(1.0, -2.0), rotation=math.pi / 2)
    x, y = np.array([2.0, 4.0, 6.0, 4.0]), np.array([-1.0, -1.5, -1.5, 0.0])

    def turn(px: Any, py: Any) -> tuple[Any, Any]:
        return 1.0 - (np.asarray(py) + 2.0), -2.0 + (np.asarray(px) - 1.0)

    wr = WallCounts(rot, np.array(turn([1.5], [-1.5])).T, resolution_m=0.25)
    np.testing.assert_array_equal(wr.count_at(*turn(x, y))[0], [0, 1, 2, 0])


class StepClassifier(Classifier):
    """p_LOS = 0.8 where dr < 1.3 de, else 0.3 (an easy classifier to write a loop for)."""

    meta: dict[str, Any] = {"kind": "step"}

    def p_los(self, de: NDArray[Any], dr: NDArray[Any], out: NDArray[np.float32] | None = None,
              ) -> NDArray[np.float32]:
        p = np.where(np.asarray(dr) < 1.3 * np.asarray(de), 0.8, 0.3).astype(np.float32)
        if out is None:
            return p
        out[...] = p
        return out


def scene() -> dict[str, Any]:
    rng = np.random.default_rng(3)
    aps = np.array([[1.5, -1.5], [6.5, 1.5], [4.6, -0.2], [2.0, 1.6]])
    return {"aps": aps, "ref": np.array([-40.0, -42.0, -38.0, -41.0]), "expo": np.array([2.0, 2.4, 2.2, 1.9]),
            "std": np.array([3.0, 4.0, 3.5, 5.0]),
            "rssi": np.array([-55.0, -72.0, -60.0, np.nan]) + rng.normal(0, 1, 4)}


def ll_loop(particles: NDArray[Any], w_prev: NDArray[Any], sc: dict[str, Any], wc: WallCounts,
            mode: str, loss: Any, l_nlos: float, std_nlos: float) -> NDArray[np.float64]:
    """The PF's weights after one scan, float64, one particle and one AP at a time."""
    clear = np.asarray(hand_map().clearance)
    r = sc["rssi"]
    heard = [j for j in range(len(r)) if math.isfinite(r[j])]
    logw = np.log(w_prev)
    for i, x in enumerate(particles):
        # the particle's raster cell (local = world - origin here), its centre, the loop count
        col = min(max(math.floor((x[0] - 1.0) / wc.resolution_m), 0), wc.cols - 1)
        row = min(max(math.floor((x[1] + 2.0) / wc.resolution_m), 0), wc.rows - 1)
        centre = ((col + 0.5) * wc.resolution_m, (row + 0.5) * wc.resolution_m)
        for j in heard:
            a = (sc["aps"][j, 0] - 1.0, sc["aps"][j, 1] + 2.0)
            n_walls = ref_count(clear, a, centre, wc.substep_m, wc.max_walls)
            de = math.dist(x, sc["aps"][j])
            li = float(loss[i]) if isinstance(loss, np.ndarray) else loss     # learned: per particle
            mu = sc["ref"][j] - 10 * sc["expo"][j] * math.log10(max(de, 1.0)) - li * n_walls
            e, var = r[j] - mu, sc["std"][j] ** 2
            if mode == "nc":
                logw[i] += -e * e / (2 * var)
                continue
            dr = 10 ** ((sc["ref"][j] - r[j]) / (10 * sc["expo"][j]))
            p = 0.8 if dr < 1.3 * de else 0.3
            logw[i] += math.log(p * math.exp(-e * e / (2 * var)) / math.sqrt(var)
                                + (1 - p) * math.exp(-(e + l_nlos) ** 2 / (2 * std_nlos**2)) / std_nlos)
    w = np.exp(logw - logw.max())
    return np.asarray(w / w.sum())


def make_pf(sc: dict[str, Any], mode: str, cls: type[ParticleFilter] = ParticleFilter,
            **kw: Any) -> ParticleFilter:
    return cls(sc["aps"], n_particles=300, mode=mode, likelihood="db",
               classifier=StepClassifier() if mode != "nc" else None, ref_dbm=sc["ref"],
               path_loss_exponent=sc["expo"], db_std=sc["std"], nlos_loss_db=4.0, nlos_db_std=7.0,
               device_offset="none", floor_map=hand_map(), wall_penalty=1.0,
               bounds=[[1.0, -2.0], [7.0, 2.0]], temper_scans=0,
               resample_threshold=1e-9, seed=5, **kw)


@pytest.mark.parametrize("mode", ["nc", "mix"])
def test_pf_wall_term_matches_per_particle_loop(mode: str) -> None:
    sc = scene()
    pf = make_pf(sc, mode, wall_loss_db=3.5, wall_count_resolution_m=0.4)
    pf.update(sc["rssi"] + 2.0)                       # non-uniform weights first
    w_prev, particles = pf.w.copy(), pf.particles.copy()
    assert pf.update(sc["rssi"]) == 3
    walls = pf.db.walls if pf.db is not None else None
    assert walls is not None
    ref = ll_loop(particles, w_prev, sc, walls, mode, 3.5, 4.0, 7.0)
    np.testing.assert_allclose(pf.w, ref, rtol=3e-4, atol=1e-7 * ref.max())
    off = ll_loop(particles, w_prev, sc, walls, mode, 0.0, 4.0, 7.0)
    assert np.max(np.abs(off - ref)) > 1e-2 * ref.max()          # the wall term matters here


def walk_together(sc: dict[str, Any], steps: int, *filters: Any) -> None:
    """The same moves and scans for every filter."""
    for step in range(steps):
        for f in filters:
            f.predict([0.3, 0.1 * (step % 3 - 1)])
            f.update(sc["rssi"] + 0.5 * step)


def assert_same_state(a: Any, b: Any) -> None:
    np.testing.assert_array_equal(a.particles, b.particles)
    np.testing.assert_array_equal(a.w, b.w)
    assert a.nbytes == b.nbytes


@pytest.mark.parametrize("cls", [ParticleFilter, FastSLAM])
def test_wall_loss_zero_is_bit_identical(cls: type[ParticleFilter]) -> None:
    sc = scene()
    extra: dict[str, Any] = {"ap_std": 0.5} if cls is FastSLAM else {}
    a = make_pf(sc, "mix", cls, **extra)
    b = make_pf(sc, "mix", cls, wall_loss_db=0.0, wall_count_resolution_m=0.7, wall_count_max=3, **extra)
    c = make_pf(sc, "mix", cls, wall_loss_db=2.0, **extra)
    assert b.db is not None and b.db.walls is None
    walk_together(sc, 6, a, b, c)
    assert_same_state(a, b)
    assert not np.array_equal(a.w, c.w)


def test_nbytes_counts_the_rasters() -> None:
    sc = scene()
    base = make_pf(sc, "nc")
    pf = make_pf(sc, "nc", wall_loss_db=3.0, wall_count_resolution_m=0.25)
    walls = pf.db.walls if pf.db is not None else None
    assert walls is not None
    assert walls.counts.nbytes == 4 * walls.rows * walls.cols == 4 * 16 * 24
    assert walls.nbytes == (walls.counts.nbytes + 300 * (8 + 1 + 4 + 16)    # cell, row, float row, 2 x f64
                            + 4 * (walls.max_walls + 1))                     # the loss per count, float32
    assert pf.nbytes == base.nbytes + walls.nbytes
    # 20 APs over a 240 m x 180 m floor at 0.5 m: 20 x 480 x 360 bytes
    big = FloorMap(np.zeros((900, 1200), dtype=bool), resolution=0.2)
    wc = WallCounts(big, np.array([[10.0, 10.0], [200.0, 150.0]] * 10), max_distance_m=1.0)
    assert wc.counts.shape == (20, 360, 480) and wc.counts.nbytes == 3_456_000


@pytest.mark.parametrize("kw, name", [
    ({"wall_loss_db": -1.0}, "wall_loss_db"),
    ({"wall_loss_db": math.nan}, "wall_loss_db"),
    ({"wall_count_resolution_m": 0.0}, "wall_count_resolution_m"),
    ({"wall_count_resolution_m": -0.5}, "wall_count_resolution_m"),
    ({"wall_count_max": 0}, "wall_count_max"),
    ({"wall_count_max": 256}, "wall_count_max"),
    ({"wall_count_max": 2.5}, "wall_count_max"),
    ({"wall_count_range_m": 0.0}, "wall_count_range_m"),
    ({"wall_loss_learn": True, "wall_loss_min_db": -1.0}, "wall_loss_min_db"),
    ({"wall_loss_learn": True, "wall_loss_max_db": math.nan}, "wall_loss_max_db"),
    ({"wall_loss_learn": True, "wall_loss_min_db": 5.0, "wall_loss_max_db": 2.0}, "wall_loss_max_db"),
    ({"wall_loss_learn": True, "wall_loss_jitter_db": -0.1}, "wall_loss_jitter_db"),
    ({"wall_loss_learn": False, "wall_loss_jitter_db": math.inf}, "wall_loss_jitter_db"),
    ({"wall_loss_learn": "yes"}, "wall_loss_learn"),
    ({"wall_loss_learn": True, "wall_loss_db": 3.0}, "wall_loss_db"),
])
def test_bad_arguments_name_the_parameter(kw: dict[str, Any], name: str) -> None:
    with pytest.raises(ValueError, match=name):
        make_pf(scene(), "nc", **kw)


def test_wall_term_needs_a_map_and_the_db_likelihood() -> None:
    sc = scene()
    with pytest.raises(ValueError, match="wall_loss_db.*floor_map"):
        ParticleFilter(sc["aps"], n_particles=10, likelihood="db", wall_loss_db=3.0)
    with pytest.raises(ValueError, match="wall_loss_db.*likelihood='db'"):
        ParticleFilter(sc["aps"], n_particles=10, floor_map=hand_map(), wall_loss_db=3.0)
    for kw, name in (({"resolution_m": 0.0}, "resolution_m"), ({"max_walls": 0}, "max_walls"),
                     ({"substep_m": -1.0}, "substep_m"), ({"max_distance_m": 0.0}, "max_distance_m")):
        with pytest.raises(ValueError, match=name):
            WallCounts(hand_map(), sc["aps"], **kw)
    with pytest.raises(ValueError, match="floor_map"):
        WallCounts(np.zeros((3, 3), dtype=bool), sc["aps"])   # type: ignore[arg-type]


def test_realistic_preset_passes_the_wall_term_when_asked(shared_data: Any) -> None:
    from deeplocnet.experiments.localize import WALL_TERM, LocalizeConfig, filter_extras, make_world

    assert LocalizeConfig.from_preset("realistic").wall_loss_db == 0.0      # fixed: measured, not adopted
    walls = LocalizeConfig.from_preset("realistic-walls")                  # the opt-in preset
    assert walls == LocalizeConfig.from_preset("realistic", **WALL_TERM).with_(preset="realistic-walls")
    cfg = LocalizeConfig.from_preset("realistic", algo="pf", mode="hc", dim=2, n_particles=200,
                                     **WALL_TERM)
    lay = shared_data / "layouts"
    world = make_world(lay / "TA-Office.lay", lay / "TA-Office.ini", cfg)
    kw = filter_extras(world, cfg)
    assert kw["wall_loss_db"] == cfg.wall_loss_db > 0 and kw["wall_count_max"] == cfg.wall_count_max
    pf = ParticleFilter(world.ap_true, n_particles=200, ranging=world.ranging, seed=1, **kw)
    assert pf.db is not None and pf.db.walls is not None and pf.db.walls.n_aps == world.ap_true.shape[0]
    assert "wall_loss_db" not in filter_extras(world, cfg.with_(wall_loss_db=0.0))
    with pytest.raises(ValueError, match="wall_loss_db"):
        LocalizeConfig.from_preset("realistic", floor_map=False, **WALL_TERM)
    with pytest.raises(ValueError, match="wall_count_max"):
        LocalizeConfig.from_preset("realistic", wall_count_max=0)


def test_build_temporaries_do_not_grow_with_the_number_of_aps() -> None:
    """A phone floor has a thousand APs: the build walks them in chunks of about
    BUILD_BLOCK_CELLS pairs, so its peak is the raster plus a fixed working set. All pairs at
    once (the first build): 2,000 APs x 4,489 cells here peaked at 649 MiB; chunked, the peak
    is the 9 MB raster plus 44 MB (168 bytes per pair of one chunk; both measured 2026-12-16),
    and the counts are the same as a one-AP build's."""
    import tracemalloc

    from deeplocnet.runtime import wallcount

    occ = np.zeros((200, 200), dtype=bool)
    occ[100, :150] = True                         # one long wall
    fm = FloorMap(occ, resolution=0.1, origin=(0.0, 0.0))
    aps = np.random.default_rng(3).uniform(0.0, 20.0, size=(2000, 2))
    tracemalloc.start()
    wc = WallCounts(fm, aps, resolution_m=0.3)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    n_cells = wc.rows * wc.cols
    assert 2000 * n_cells > 8 * wallcount.BUILD_BLOCK_CELLS       # the case needs several chunks
    assert peak < wc.counts.nbytes + 220 * wallcount.BUILD_BLOCK_CELLS, peak     # ~1.3x measured
    one = np.stack([WallCounts(fm, aps[j : j + 1], resolution_m=0.3).counts[0] for j in (0, 777, 1999)])
    assert np.array_equal(one, wc.counts[[0, 777, 1999]])


# ---------------------------------------------------------------- the learned loss (WallLoss)

LEARN = {"wall_loss_learn": True, "wall_loss_min_db": 1.0, "wall_loss_max_db": 12.0,
         "wall_loss_jitter_db": 0.2, "wall_count_resolution_m": 0.4}


@pytest.mark.parametrize("mode", ["nc", "mix"])
def test_pf_learned_loss_matches_per_particle_loop(mode: str) -> None:
    sc = scene()
    pf = make_pf(sc, mode, **LEARN)
    state = pf._wall_loss
    assert state is not None and pf.db is not None and pf.db.walls is not None
    assert pf.db.walls.learned is state
    drawn = state.loss.copy()
    assert drawn.min() >= 1.0 and drawn.max() <= 12.0 and drawn.std() > 2.0      # the prior's spread
    pf.update(sc["rssi"] + 2.0)                       # non-uniform weights first
    w_prev, particles = pf.w.copy(), pf.particles.copy()
    assert pf.update(sc["rssi"]) == 3
    used = state.loss.copy()                          # after this scan's walk (no resampling here)
    assert 0.0 < np.abs(used - drawn).max() < 2.0 and used.min() >= 1.0 and used.max() <= 12.0
    np.testing.assert_array_equal(state.loss32, used.astype(np.float32))
    ref = ll_loop(particles, w_prev, sc, pf.db.walls, mode, used, 4.0, 7.0)
    np.testing.assert_allclose(pf.w, ref, rtol=3e-4, atol=1e-7 * ref.max())
    fixed = ll_loop(particles, w_prev, sc, pf.db.walls, mode, float(used.mean()), 4.0, 7.0)
    assert np.max(np.abs(fixed - ref)) > 1e-2 * ref.max()        # the per-particle loss matters
    mean, std = pf.estimate_wall_loss() or (math.nan, math.nan)
    assert mean == pytest.approx(float(pf.w @ used)) and std > 0.0


@pytest.mark.parametrize("cls", [ParticleFilter, FastSLAM])
def test_learned_loss_off_is_bit_identical_and_follows_resampling(cls: type[ParticleFilter]) -> None:
    sc = scene()
    extra: dict[str, Any] = {"ap_std": 0.5} if cls is FastSLAM else {}
    a = make_pf(sc, "mix", cls, **extra)
    b = make_pf(sc, "mix", cls, wall_loss_learn=False, wall_loss_min_db=2.0, wall_loss_max_db=3.0,
                wall_loss_jitter_db=0.5, **extra)
    c = make_pf(sc, "mix", cls, **{**LEARN, **extra})
    assert b._wall_loss is None and b.estimate_wall_loss() is None
    c.resample_threshold = 0.9                         # resample often: the loss must follow
    state = c._wall_loss
    assert state is not None
    walk_together(sc, 8, a, b, c)
    assert_same_state(a, b)
    assert c.n_resamples > 0
    c.mark_ancestry()
    before = state.loss.copy()
    c._resample()
    np.testing.assert_array_equal(state.loss, before[c.ancestry])       # gathered with the particles
    c.reset()
    assert np.all((state.loss >= 1.0) & (state.loss <= 12.0)) and state.loss.std() > 2.0   # drawn again


def test_learned_loss_nbytes() -> None:
    sc = scene()
    fixed = make_pf(sc, "nc", wall_loss_db=3.0, wall_count_resolution_m=0.4)
    learned = make_pf(sc, "nc", **LEARN)
    assert learned._wall_loss is not None
    assert learned._wall_loss.nbytes == 300 * (8 + 8 + 8 + 4) == 8400
    assert learned.nbytes == fixed.nbytes + 8400
    assert WallLoss(1000, low_db=0.0, high_db=5.0, jitter_db=0.0).nbytes == 28_000


def test_learned_loss_needs_a_map_and_the_db_likelihood() -> None:
    sc = scene()
    for on in ({"wall_loss_learn": True}, {"wall_loss_db": 3.0}):     # learned or fixed: the same rule
        name = next(iter(on))
        with pytest.raises(ValueError, match=f"{name}.*floor_map"):
            ParticleFilter(sc["aps"], n_particles=10, likelihood="db", **on)
        with pytest.raises(ValueError, match=f"{name}.*likelihood='db'"):
            ParticleFilter(sc["aps"], n_particles=10, floor_map=hand_map(), **on)
    for kw, name in (({"n": 0}, "n"), ({"low_db": -1.0}, "low_db"), ({"high_db": -1.0}, "high_db"),
                     ({"low_db": 3.0, "high_db": 1.0}, "high_db"), ({"jitter_db": -1.0}, "jitter_db")):
        args: dict[str, Any] = {"n": 5, "low_db": 0.0, "high_db": 10.0, "jitter_db": 0.1, **kw}
        with pytest.raises(ValueError, match=name):
            WallLoss(**args)
    wc = WallCounts(hand_map(), sc["aps"])
    wc.learned = WallLoss(5, low_db=0.0, high_db=1.0, jitter_db=0.0)
    wc.locate(np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError, match="learned"):
        wc.add_loss(np.array([0]), 0.0, np.zeros((1, 3), dtype=np.float32))


@pytest.mark.parametrize("planted", [2.5, 8.0])
def test_planted_loss_is_recovered(planted: float) -> None:
    """Scans simulated with ``planted`` dB per counted wall (2 dB Gaussian noise, the filter's
    own path-loss model, six APs around the hand map's walls) along a known back-and-forth
    walk: from the 0-15 dB prior the learned loss ends within 1 dB of the planted one, its
    spread below 1.5 dB (measured: 2.5 -> 2.22 +- 0.27, 8.0 -> 7.80 +- 0.26 dB; seeds 11-16 of
    the scans with filter seeds 2-7 all within 0.35 dB, the end position within 0.25 m)."""
    rng = np.random.default_rng(11)
    aps = np.array([[1.5, -1.5], [6.5, 1.5], [4.6, -0.2], [2.0, 1.6], [6.8, -1.8], [1.3, 1.8]])
    ref, expo = -40.0, 2.0
    fm = hand_map()
    truth = WallCounts(fm, aps, resolution_m=0.5)
    xs = np.concatenate([np.linspace(1.3, 6.7, 28), np.linspace(6.7, 1.3, 28)])
    ys = 0.6 * np.sin(np.linspace(0.0, 6.0, xs.size)) - 0.6
    pf = ParticleFilter(aps, n_particles=2000, mode="nc", likelihood="db", ref_dbm=ref,
                        path_loss_exponent=expo, db_std=2.0, device_offset="none", floor_map=fm,
                        wall_penalty=1.0, bounds=[[1.0, -2.0], [7.0, 2.0]], temper_scans=0,
                        initial_position=[xs[0], ys[0]], initial_std=0.2, motion_std=0.15,
                        wall_loss_learn=True, wall_loss_max_db=15.0, wall_loss_jitter_db=0.1,
                        wall_count_resolution_m=0.5, seed=2)
    for t in range(xs.size):
        if t:
            pf.predict([xs[t] - xs[t - 1], ys[t] - ys[t - 1]])
        d = np.maximum(np.hypot(aps[:, 0] - xs[t], aps[:, 1] - ys[t]), 1.0)
        count = truth.count_at([xs[t]], [ys[t]])[:, 0].astype(float)
        pf.update(ref - 10 * expo * np.log10(d) - planted * count + rng.normal(0.0, 2.0, len(aps)))
    mean, std = pf.estimate_wall_loss() or (math.nan, math.nan)
    assert abs(mean - planted) < 1.0 and std < 1.5, (mean, std)
    assert np.linalg.norm(pf.estimate()[0] - [xs[-1], ys[-1]]) < 1.0


def test_walls_explain_nlos_takes_counted_pairs_as_los() -> None:
    """``walls_explain_nlos``: p_LOS = 1 where a wall is counted, the classifier's elsewhere;
    so in hc a counted pair is kept whatever the classifier says. Measured, not adopted
    (docs/results/realistic/wall_learned.md)."""
    sc = scene()
    plain = make_pf(sc, "hc", wall_loss_db=3.0)
    expl = make_pf(sc, "hc", wall_loss_db=3.0, walls_explain_nlos=True)
    walls = expl.db.walls if expl.db is not None else None
    assert walls is not None and expl.walls_explain_nlos and not plain.walls_explain_nlos
    idx = np.array([0, 1, 2])
    walls.locate(expl._pos[0], expl._pos[1])
    mask = walls.counted(idx, np.empty((3, 300), dtype=np.float32))
    cnt = walls.count_at(expl._pos[0], expl._pos[1])[idx]
    np.testing.assert_array_equal(mask, (cnt > 0).astype(np.float32))
    assert 0 < mask.mean() < 1
    p = np.empty((3, 300), dtype=np.float32)
    de = np.ones((3, 300), dtype=np.float32)
    e = np.zeros((3, 300), dtype=np.float32)
    tmp = np.empty((3, 300), dtype=np.float32)
    inv_var = np.ones((3, 1), dtype=np.float32)
    plain.db.walls.locate(plain._pos[0], plain._pos[1])   # type: ignore[union-attr]
    plain._p_los(de, e, idx, sc["rssi"][idx], inv_var, p, tmp)
    q = np.empty_like(p)
    expl._p_los(de, e, idx, sc["rssi"][idx], inv_var, q, tmp)
    np.testing.assert_array_equal(q, np.where(mask > 0, 1.0, p))
    with pytest.raises(ValueError, match="walls_explain_nlos"):
        make_pf(sc, "hc", walls_explain_nlos=True)                  # no wall term
    with pytest.raises(ValueError, match="walls_explain_nlos"):
        make_pf(sc, "hc", wall_loss_db=3.0, walls_explain_nlos=1)


def test_learned_preset_passes_the_learned_loss(shared_data: Any) -> None:
    from deeplocnet.experiments.localize import (
        NO_WALL_TERM,
        REALISTIC_FILTER,
        WALL_LEARNED,
        LocalizeConfig,
        filter_extras,
        make_world,
    )

    # the learned loss is the realistic default; "realistic-walls-learned" (its measured name) the same,
    # "realistic-noterm" the former default (no term, NLOS 6 / 8 dB)
    assert all(REALISTIC_FILTER[k] == v for k, v in WALL_LEARNED.items())
    assert LocalizeConfig.from_preset("realistic-walls-learned").with_(preset="realistic") == \
        LocalizeConfig.from_preset("realistic")
    old = LocalizeConfig.from_preset("realistic-noterm")
    assert not old.wall_loss_learn and old.wall_loss_db == 0.0
    assert (old.nlos_loss_db, old.nlos_db_std) == (6.0, 8.0)
    assert old == LocalizeConfig.from_preset("realistic", **NO_WALL_TERM).with_(preset="realistic-noterm")
    cfg = LocalizeConfig.from_preset("realistic-walls-learned", algo="fastslam", mode="sc", dim=2,
                                     n_particles=200)
    assert cfg == LocalizeConfig.from_preset("realistic", algo="fastslam", mode="sc", dim=2,
                                             n_particles=200, **WALL_LEARNED).with_(
                                                 preset="realistic-walls-learned")
    assert cfg.wall_loss_learn and cfg.wall_loss_db == 0.0
    lay = shared_data / "layouts"
    world = make_world(lay / "TA-Office.lay", lay / "TA-Office.ini", cfg)
    kw = filter_extras(world, cfg)
    assert kw["wall_loss_learn"] is True and "wall_loss_db" not in kw
    assert (kw["wall_loss_min_db"], kw["wall_loss_max_db"]) == (0.0, 15.0)
    fs = FastSLAM(world.ap_true, n_particles=200, ranging=world.ranging, seed=1, **kw)
    assert fs._wall_loss is not None and fs.estimate_wall_loss() is not None
    assert "wall_loss_learn" not in filter_extras(world, cfg.with_(wall_loss_learn=False))
    for bad in ({"wall_loss_db": 3.0}, {"floor_map": False},
                {"wall_loss_min_db": 5.0, "wall_loss_max_db": 1.0}, {"wall_loss_jitter_db": -1.0}):
        with pytest.raises(ValueError, match="wall_loss"):
            LocalizeConfig.from_preset("realistic-walls-learned", **bad)
