"""Dataset generation, labels and pictures: seeded, loadable, labelled, agreeing, drawn."""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from deeplocnet.runtime.ranging import RangingModel
from deeplocnet.sim.dataset import load_pairs
from deeplocnet.sim.geometry import los_exact
from deeplocnet.sim.labels import OccupancyGrid, label_agreement
from deeplocnet.sim.layout import Layout, load_layout, shared_layouts
from deeplocnet.sim.simulate import simulate_dataset, simulate_pairs
from deeplocnet.sim.trajectory import random_positions


@pytest.fixture(scope="module")
def layouts(shared_data: Path) -> dict[str, Layout]:
    return {lay.stem: load_layout(lay, ini) for lay, ini in shared_layouts(shared_data / "layouts")}


def test_pairs_are_consistent(layouts: dict[str, Layout]) -> None:
    lay = layouts["TA-Office"]
    p = simulate_pairs(lay, 5000, np.random.default_rng(0), dim=3)
    assert len(p) == 5000
    np.testing.assert_allclose(p.de, np.linalg.norm(p.rx - p.ap, axis=1))
    np.testing.assert_array_equal(p.ap, lay.ap_pos[p.ap_index])
    rm = RangingModel(tx_power_dbm=0.0, frequency_mhz=2462.0)
    np.testing.assert_allclose(p.dr, rm.distance(p.rssi_dbm))
    assert np.all(p.rssi_dbm == np.round(p.rssi_dbm)) and np.all(p.rssi_dbm >= -95)
    np.testing.assert_array_equal(p.los, los_exact(lay, p.rx, p.ap, pairwise=False))
    assert 0.05 < p.los.mean() < 0.95
    # LOS ranging is unbiased in the median; NLOS reads farther.
    assert np.median(p.dr[p.los] / p.de[p.los]) == pytest.approx(1.0, abs=0.1)
    assert np.median(p.dr[~p.los] / p.de[~p.los]) > 1.5
    near = simulate_pairs(lay, 2000, np.random.default_rng(1), max_range_m=15.0)
    assert near.de.max() <= 15.0
    walk = simulate_pairs(lay, 800, np.random.default_rng(2), sampler="walk")
    assert len(walk) == 800
    bres = simulate_pairs(lay, 1000, np.random.default_rng(3), labels="bresenham")
    grid = OccupancyGrid(lay)
    np.testing.assert_array_equal(bres.los, grid.los_pairs(bres.rx, bres.ap))


def test_dataset_reproducible_from_the_seed_whatever_the_workers(
    layouts: dict[str, Layout]
) -> None:
    lays = [layouts["defstr"], layouts["homeK_vf"], layouts["Luebbers"]]
    a, ra = simulate_dataset(lays, 30_001, seed=11, workers=1, progress=False)
    b, _ = simulate_dataset(lays, 30_001, seed=11, workers=2, progress=False)
    c, _ = simulate_dataset(lays, 30_001, seed=12, workers=1, progress=False)
    for f in ("rx", "ap_index", "de", "dr", "rssi_dbm", "los", "layout"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    assert not np.array_equal(a.rx, c.rx)
    assert len(a) == 30_001 and set(a.layout.tolist()) == {"defstr", "homeK_vf", "Luebbers"}
    assert set(ra["layouts"]) == {"defstr", "homeK_vf", "Luebbers"}  # type: ignore[arg-type]


def test_layouts_without_aps_or_walls_are_skipped(layouts: dict[str, Layout]) -> None:
    empty = load_layout(layouts["defstr"].lay_path)           # .ini found beside it: copy it
    empty.ap_pos = np.zeros((0, 3))
    empty.ap_tx_dbm = np.zeros(0)
    empty.ap_freq_mhz = np.zeros(0)
    empty.name = "no-aps"
    pairs, report = simulate_dataset([empty, layouts["defstr"]], 100, seed=0, workers=1,
                                     progress=False)
    assert report["skipped"] == {"no-aps": "no access points"}
    assert set(pairs.layout.tolist()) == {"defstr"}
    with pytest.raises(ValueError, match="no usable layout.*no access points"):
        simulate_dataset([empty], 100, seed=0, progress=False)
    with pytest.raises(ValueError, match="dim == 5"):
        simulate_pairs(layouts["defstr"], 10, np.random.default_rng(0), dim=5)


# Share of pairs whose Bresenham label differs from the exact one, as measured with the seeds
# below (rng 4, 1500 receivers each; 0.25 m cells): the test allows 1.3x these (issue 18: it
# allowed 5 %, several times what is measured, so a grid that had got worse passed).
MEASURED_DISAGREEMENT = {"TA-Office": 0.0094, "homeK_vf": 0.0301, "defstr": 0.0091,
                         "11Dbibli voxels": 0.0167, "11Dbibli plan": 0.269}


def test_exact_and_bresenham_agree_mostly(layouts: dict[str, Layout]) -> None:
    rng = np.random.default_rng(4)
    for name in ("TA-Office", "homeK_vf", "defstr"):
        lay = layouts[name]
        stats = label_agreement(lay, random_positions(lay, 1500, rng))
        assert 1 - stats["agreement"] <= 1.3 * MEASURED_DISAGREEMENT[name], (name, stats)
    # Voxels: 3D data in a two-storey plan agree far better than with the plan view.
    bib = layouts["11Dbibli"]
    rx3 = random_positions(bib, 1500, rng, dim=3)
    plan, vox = (label_agreement(bib, rx3, dim=d)["agreement"] for d in (2, 3))
    assert 1 - vox <= 1.3 * MEASURED_DISAGREEMENT["11Dbibli voxels"]
    assert 1 - plan >= MEASURED_DISAGREEMENT["11Dbibli plan"] / 1.3   # the plan view misses floors
    g3 = OccupancyGrid(bib, dim=3)
    assert g3.los_pairs([[3.0, 2.0, 1.2]], [[3.0, 5.0, 1.2]]).tolist() == [True]
    assert g3.los_pairs([[3.0, 2.0, 1.2]], [[3.0, 2.0, 5.0]]).tolist() == [False]   # the floor
    # A ray straight through a wall is blocked on the grid too; along a free line it is not.
    office = layouts["TA-Office"]
    g = OccupancyGrid(office)
    assert g.los_pairs([[2.5, 7.5, 1.2], [2.5, 2.5, 1.2]], [[30.0, 7.5, 1.2], [2.5, 12.5, 1.2]]
                       ).tolist() == [True, False]


def test_simulate_cli_writes_a_pickle_free_npz(tmp_path: Path, shared_data: Path) -> None:
    out = tmp_path / "data.npz"
    d = shared_data / "layouts"
    r = subprocess.run(
        [sys.executable, "-m", "deeplocnet.cli", "simulate", "--layout", str(d / "defstr.lay"),
         "--ini", str(d / "defstr.ini"), "--samples", "3000", "--seed", "5", "--dim", "3",
         "--out", str(out), "--json", "--jobs", "1"],
        capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)
    assert report["samples"] == 3000 and report["dim"] == 3
    assert 0 < report["layouts"]["defstr"]["los_share"] < 1
    assert report["layouts"]["defstr"]["agreement_exact_bresenham"] > 0.9
    with zipfile.ZipFile(out) as z:
        names = {n.removesuffix(".npy") for n in z.namelist()}
    assert {"rx", "ap", "ap_index", "de", "dr", "rssi_dbm", "los", "layout"} <= names
    with np.load(out, allow_pickle=False) as z:
        assert z["rx"].shape == (3000, 3) and z["ap"].shape == (3000, 3)
        assert z["los"].dtype == bool and z["layout"].dtype.kind == "U"
    pairs = load_pairs(out)
    assert len(pairs) == 3000 and set(pairs.layout.tolist()) == {"defstr"}


def test_simulate_cli_folder_and_show_layout(tmp_path: Path, shared_data: Path) -> None:
    out = tmp_path / "all.npz"
    r = subprocess.run(
        [sys.executable, "-m", "deeplocnet.cli", "simulate", "--layouts",
         str(shared_data / "layouts"), "--samples", "22000", "--out", str(out), "--json",
         "--agreement-pairs", "500"],
        capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)
    assert len(report["layouts"]) >= 10 and report["workers"] == 2
    png = tmp_path / "office.png"
    d = shared_data / "layouts"
    r = subprocess.run(
        [sys.executable, "-m", "deeplocnet.cli", "show-layout", "--layout",
         str(d / "TA-Office.lay"), "--ini", str(d / "TA-Office.ini"), "--out", str(png),
         "--ap", "1"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    r = subprocess.run(
        [sys.executable, "-m", "deeplocnet.cli", "show-layout", "--layout",
         str(d / "TA-Office.lay"), "--out", str(png), "--ap", "42"],
        capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "--ap == 42" in r.stderr


def test_simulate_cli_slab_loss_override(tmp_path: Path, shared_data: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    from deeplocnet.cli import main

    lay = str(shared_data / "layouts" / "TA-Office.lay")
    base = ["simulate", "--layout", lay, "--samples", "4000", "--quiet", "--jobs", "1",
            "--agreement-pairs", "0", "--seed", "3", "--json", "--sensitivity", "-300"]
    assert main([*base, "--out", str(tmp_path / "a.npz")]) == 0
    assert main([*base, "--out", str(tmp_path / "b.npz"), "--slab-loss", "PARTITION=9"]) == 0
    a, b = load_pairs(tmp_path / "a.npz"), load_pairs(tmp_path / "b.npz")
    np.testing.assert_array_equal(a.los, b.los)                  # same receivers, same labels
    nl = ~a.los
    assert np.median(b.dr[nl] / b.de[nl]) > np.median(a.dr[nl] / a.de[nl]) * 1.5   # heavier walls
    capsys.readouterr()
    assert main([*base, "--out", str(tmp_path / "c.npz"), "--slab-loss", "NOPE=1"]) == 2
    assert "NOPE" in capsys.readouterr().err
