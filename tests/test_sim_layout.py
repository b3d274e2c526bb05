"""Layout parsing: every shared plan, what the files really hold, and malformed files."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from deeplocnet.sim import materials as mat
from deeplocnet.sim.layout import LayoutError, load_layout, shared_layouts

SMALL_LAY = """[info]
format = cart
type = indoor

[points]
-1 = (0.0, 0.0)
-2 = (10.0, 0.0)
-3 = (10.0, 6.0)
-4 = (0.0, 6.0)
-5 = (5.0, 0.0)
-6 = (5.0, 2.5)
-7 = (5.0, 3.5)
-8 = (5.0, 6.0)

[segments]
1 = {'name': 'WALL', 'connect': [-1, -2], 'z': (0.0, 3.0)}
2 = {'name': 'WALL', 'connect': [-2, -3], 'z': (0.0, 3.0)}
3 = {'name': 'WALL', 'connect': [-3, -4], 'z': (0.0, 3.0)}
4 = {'name': 'WALL', 'connect': [-4, -1], 'z': (0.0, 3.0)}
5 = {'name': 'PARTITION', 'connect': [-5, -6], 'z': (0.0, 3.0)}
6 = {'name': 'AIR', 'connect': [-6, -7], 'z': (0.0, 3.0)}
7 = {'name': 'PARTITION', 'connect': [-7, -8], 'z': (0.0, 3.0)}

[slabs]
WALL = {'color': 'grey20', 'linewidth': 3, 'lthick': [0.1], 'lmatname': ['BRICK']}
AIR = {'color': 'white', 'linewidth': 1, 'lthick': [0.02], 'lmatname': ['AIR']}

[materials]
BRICK = {'mur': (1+0j), 'epr': (4.1+0j), 'roughness': 0.0, 'sigma': 0.3}
AIR = {'mur': (1+0j), 'epr': (1+0j), 'roughness': 0.0, 'sigma': 0.0}

[indoor]
zceil = 3
zfloor = 0
"""

SMALL_INI = """[layout]
filename = small.lay

[ap]
0 = {'name':'AP1','wstd':'ieee80211b','p':(2.0, 3.0, 1.5),'PtdBm':0,'chan':[11],'on':True}
1 = {'name':'AP2','wstd':'ieee80211b','p':(8.0, 3.0, 1.5),'PtdBm':3,'chan':[1],'on':True}
2 = {'name':'AP3','wstd':'ieee80211b','p':(8.0, 1.0, 1.5),'PtdBm':0,'chan':[6],'on':False}
"""


def write_small(tmp: Path, lay: str = SMALL_LAY, ini: str = SMALL_INI) -> tuple[Path, Path]:
    """A 10 x 6 m room split by a partition with a 1 m door gap (AIR) at x = 5.

    PARTITION is not defined in the file: it must come from slabDB.ini, which
    the shared data folder has and the test folder gets a copy of.
    """
    (tmp / "small.lay").write_text(lay)
    (tmp / "small.ini").write_text(ini)
    return tmp / "small.lay", tmp / "small.ini"


@pytest.fixture
def small(tmp_path: Path, shared_data: Path) -> tuple[Path, Path]:
    for db in ("slabDB.ini", "matDB.ini"):
        (tmp_path / db).write_text((shared_data / "layouts" / db).read_text())
    return write_small(tmp_path)


def test_every_shared_layout_parses(shared_data: Path) -> None:
    pairs = shared_layouts(shared_data / "layouts")
    names = {lay.stem for lay, _ in pairs}
    assert {"TA-Office", "defstr", "11Dbibli", "homeK_vf", "Luebbers", "TC1_METIS", "TC2_METIS",
            "edge", "testair0", "defdiff"} <= names
    for lay_path, ini_path in pairs:
        lay = load_layout(lay_path, ini_path)
        w = lay.n_walls
        assert w > 0 and lay.seg_xy.shape == (w, 2, 2) and lay.seg_z.shape == (w, 2)
        assert np.all(lay.seg_z[:, 1] >= lay.seg_z[:, 0])
        assert lay.is_opening.shape == (w,) and lay.is_opening.dtype == bool
        assert lay.n_aps > 0 and lay.ap_pos.shape == (lay.n_aps, 3)
        assert np.all(lay.ap_freq_mhz == 2462.0)          # every shared AP: 802.11b channel 11
        loss = lay.wall_loss_db(2462.0)
        assert loss.shape == (w,) and np.all(loss[lay.is_opening] == 0)
        assert np.all(loss[~lay.is_opening] > 0)
        assert lay.wall_loss_db(lay.ap_freq_mhz).shape == (lay.n_aps, w)
        assert np.all(np.diff(lay.levels.ravel()) >= 0)   # storeys ordered, not overlapping
        # APs are near the plan (after the documented x/y fix for defdiff/defsthdiff).
        (x0, y0), (x1, y1) = lay.bbox
        assert np.all((lay.ap_pos[:, 0] > x0 - 10) & (lay.ap_pos[:, 0] < x1 + 10))
        assert np.all((lay.ap_pos[:, 1] > y0 - 10) & (lay.ap_pos[:, 1] < y1 + 10))


def test_what_the_shared_files_hold(shared_data: Path) -> None:
    d = shared_data / "layouts"
    office = load_layout(d / "TA-Office.lay", d / "TA-Office.ini")
    assert office.n_walls == 87 and office.n_aps == 9 and int(office.is_door.sum()) == 16
    assert office.slab_loss_db("PARTITION", 2400.0) == pytest.approx(3.0)
    bib = load_layout(d / "11Dbibli.lay", d / "11Dbibli.ini")
    np.testing.assert_allclose(bib.levels, [[0.0, 3.0], [3.48, 6.78]])
    np.testing.assert_allclose(bib.floor_plates, [[3.0, 3.48]])
    defstr = load_layout(d / "defstr.lay", d / "defstr.ini")
    assert int(defstr.is_opening.sum()) == 1 and int(defstr.is_door.sum()) == 2   # wood door + gap
    air = load_layout(d / "testair0.lay", d / "testair0.ini")
    assert any("zceil" in n for n in air.notes)                                  # zceil == zfloor
    np.testing.assert_allclose(air.levels, [[0.0, 3.0]])
    diff = load_layout(d / "defdiff.lay", d / "defdiff.ini")
    assert any("swapped" in n for n in diff.notes)
    tc2 = load_layout(d / "TC2_METIS.lay", d / "TC2_METIS.ini")
    assert tc2.levels[0, 1] - tc2.levels[0, 0] <= 4.0                           # street level
    home = load_layout(d / "homeK_vf.lay", d / "homeK_vf.ini")
    assert home.is_opening[home.slab == "ABSORBENT"].all()                       # made of AIR


def test_small_layout_slab_from_slabdb_and_ap_fields(small: tuple[Path, Path]) -> None:
    lay = load_layout(*small)
    assert lay.n_walls == 7 and lay.slabs["PARTITION"].materials == ("PLASTER",)
    assert lay.is_opening.tolist() == [False] * 5 + [True, False]
    assert lay.n_aps == 2                                      # AP3 is switched off
    np.testing.assert_allclose(lay.ap_tx_dbm, [0.0, 3.0])
    np.testing.assert_allclose(lay.ap_freq_mhz, [2462.0, 2412.0])
    np.testing.assert_allclose(lay.bbox, [[0, 0], [10, 6]])


def test_overrides_and_doors_open(small: tuple[Path, Path]) -> None:
    lay = load_layout(*small, slab_loss_db={"PARTITION": 7.5})
    assert lay.wall_loss_db(2462.0)[4] == pytest.approx(7.5)
    with pytest.raises(ValueError, match="NOPE"):
        load_layout(*small, slab_loss_db={"NOPE": 1.0})


def test_materials_and_channels() -> None:
    assert mat.channel_frequency_mhz("ieee80211b", 1) == 2412.0
    assert mat.channel_frequency_mhz("ieee80211b", 14) == 2484.0
    assert mat.channel_frequency_mhz("ieee80211a", 36) == 5180.0
    with pytest.raises(ValueError, match="channel == 15"):
        mat.channel_frequency_mhz("ieee80211b", 15)
    with pytest.raises(ValueError, match="standard == 'lte'"):
        mat.channel_frequency_mhz("lte", 3)
    # P.2040 scaling: concrete loss grows as f^0.8095; brick (d = 0) does not change.
    c24, c5 = mat.material_loss_db("CONCRETE", np.array([2400.0, 5000.0]))
    assert c5 / c24 == pytest.approx((5000 / 2400) ** 0.8095)
    assert float(mat.material_loss_db("BRICK", 5000.0)) == pytest.approx(8.0)
    # Typical 2.4 GHz ranges (the numbers).
    at = {m: float(mat.material_loss_db(m, 2437.0)) for m in
          ("PLASTER", "BRICK", "CONCRETE", "GLASS", "WOOD")}
    assert 2 <= at["PLASTER"] <= 4 and 6 <= at["BRICK"] <= 10 and 10 <= at["CONCRETE"] <= 20
    assert 1.5 <= at["GLASS"] <= 3 and 2 <= at["WOOD"] <= 4
    # Unknown material: the P.2040 estimate from epr/sigma/thickness.
    est = float(mat.material_loss_db("MYSTERY", 2400.0, epr=5 + 0j, sigma=0.05, thickness_m=0.1))
    assert est == pytest.approx(1636 * 0.05 / np.sqrt(5) * 0.1 + 1.0)
    with pytest.raises(KeyError, match="MYSTERY"):
        mat.material_loss_db("MYSTERY", 2400.0)
    np.testing.assert_allclose(mat.floor_loss_db(np.array([0, 1, 2])),
                               [0.0, 18.3, 2 ** (4 / 3 - 0.46) * 18.3])


BAD_CASES = [
    # (replace this, with this, message fragments)
    ("-3 = (10.0, 6.0)", "-3 = (10.0, six)", ["[points]", "-3", "six", "not a Python literal"]),
    ("-3 = (10.0, 6.0)", "-3 = (10.0,)", ["[points]", "-3", "pair of numbers"]),
    ("'connect': [-2, -3]", "'connect': [-2, -33]", ["[segments]", "2 =", "-33", "not in [points]"]),
    ("'z': (0.0, 3.0)}\n3", "'z': (3.0, 0.0)}\n3", ["[segments]", "2 =", "zmax 0.0 < zmin 3.0"]),
    ("{'name': 'WALL', 'connect': [-3, -4]", "{'name': 'GRANITE', 'connect': [-3, -4]",
     ["[segments]", "3 =", "GRANITE", "slabDB.ini"]),
    ("[segments]", "[segmentz]", ["[segments]", "missing section"]),
    ("'lmatname': ['BRICK']", "'lmatname': 'BRICK'", ["[slabs]", "WALL", "lmatname"]),
    ("1 = {'name': 'WALL', 'connect': [-1, -2], 'z': (0.0, 3.0)}",
     "1 = {'name': 'WALL', 'connect': [-1, -2], 'z': (0.0, 3.0)}\n1 = {'name': 'WALL'}",
     ["[segments]", "1", "duplicate key"]),
]


@pytest.mark.parametrize(("old", "new", "parts"), BAD_CASES)
def test_malformed_layout_error_names_file_section_key_value(
    tmp_path: Path, old: str, new: str, parts: list[str], shared_data: Path
) -> None:
    assert old in SMALL_LAY
    (tmp_path / "slabDB.ini").write_text((shared_data / "layouts" / "slabDB.ini").read_text())
    lay, ini = write_small(tmp_path, lay=SMALL_LAY.replace(old, new, 1))
    with pytest.raises(LayoutError) as e:
        load_layout(lay, ini)
    msg = str(e.value)
    assert msg.startswith(str(lay)), msg
    for p in parts:
        assert p in msg, (p, msg)


@pytest.mark.parametrize(("old", "new", "parts"), [
    ("'chan':[11]", "'chan':[99]", ["[ap]", "0 =", "channel == 99"]),
    ("'p':(2.0, 3.0, 1.5)", "'p':'here'", ["[ap]", "0 =", "'p' must be"]),
    ("'PtdBm':3", "'PtdBm':None", ["[ap]", "1 =", "finite number"]),
])
def test_malformed_ini_error(tmp_path: Path, old: str, new: str, parts: list[str],
                             shared_data: Path) -> None:
    (tmp_path / "slabDB.ini").write_text((shared_data / "layouts" / "slabDB.ini").read_text())
    lay, ini = write_small(tmp_path, ini=SMALL_INI.replace(old, new, 1))
    with pytest.raises(LayoutError) as e:
        load_layout(lay, ini)
    assert str(e.value).startswith(str(ini))
    for p in parts:
        assert p in str(e.value), (p, str(e.value))


def test_cli_prints_one_line_not_a_traceback(tmp_path: Path) -> None:
    lay, _ = write_small(tmp_path, lay=SMALL_LAY.replace("-3 = (10.0, 6.0)", "-3 = (10.0, six)"))
    for cmd in (["simulate", "--layout", str(lay), "--samples", "10", "--out",
                 str(tmp_path / "o.npz"), "--quiet"],
                ["show-layout", "--layout", str(lay), "--out", str(tmp_path / "o.png")]):
        r = subprocess.run([sys.executable, "-m", "deeplocnet.cli", *cmd], capture_output=True,
                           text=True, timeout=120)
        assert r.returncode == 2
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in r.stderr
        assert "error:" in lines[0] and "[points] -3 = (10.0, six)" in lines[0]


def test_layout_without_walls_or_aps_is_skipped_with_a_reason(tmp_path: Path) -> None:
    from deeplocnet.sim.simulate import simulate_dataset

    empty = SMALL_LAY[:SMALL_LAY.index("[segments]") + len("[segments]\n")] + \
        SMALL_LAY[SMALL_LAY.index("[slabs]"):]
    lay_path, ini_path = write_small(tmp_path, lay=empty)
    lay = load_layout(lay_path, ini_path)
    assert lay.n_walls == 0 and "no walls" in lay.notes and lay.n_aps == 2
    with pytest.raises(ValueError, match=r"no usable layout \(small: no walls"):
        simulate_dataset([lay], 10, seed=0, progress=False)
    (tmp_path / "small.ini").write_text("[layout]\nfilename = small.lay\n")
    no_aps = load_layout(lay_path, tmp_path / "small.ini")
    assert no_aps.n_aps == 0 and any("no [ap]" in n for n in no_aps.notes)


def test_shipped_office_is_the_shared_one(shared_data: Path) -> None:
    from deeplocnet.sim.office import office_files

    for shipped in office_files():
        p = Path(shipped)
        assert p.read_bytes() == (shared_data / "layouts" / p.name).read_bytes()
    assert len(load_layout(*office_files()).ap_pos) > 0
