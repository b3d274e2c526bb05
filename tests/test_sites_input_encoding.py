"""Input files with a byte-order mark, and empty cells (issue 18): a BOM failed every CSV
and .ini (the first cell or section read as '\\ufeffcolumn' / '\\ufeff[layout]'); an
empty middle column in odom.csv was dropped, shifting the columns after it."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from deeplocnet.sim.layout import load_layout
from deeplocnet.sites.robot_trial import load_trial

BOM = "\ufeff"
APS = "column,name,bssid,x_m,y_m,z_m\n0,a,aa,0,0,0\n1,b,bb,5,0,0\n"
WIFI = "-50,0\n-60,-70\n"
ODOM = "0,0,0\n1,0,0.5\n"


def files(tmp: Path, bom: str, odom: str = ODOM) -> tuple[Path, Path, Path]:
    out = []
    for name, text in (("aps.csv", APS), ("wifi.csv", WIFI), ("odom.csv", odom)):
        p = tmp / name
        p.write_text(bom + text, encoding="utf-8")
        out.append(p)
    return out[0], out[1], out[2]


def test_csv_with_a_bom_reads_as_without(tmp_path: Path) -> None:
    (tmp_path / "plain").mkdir()
    (tmp_path / "bom").mkdir()
    plain = load_trial(*files(tmp_path / "plain", ""))
    marked = load_trial(*files(tmp_path / "bom", BOM))
    assert marked.bssids == plain.bssids
    np.testing.assert_array_equal(marked.ap_pos, plain.ap_pos)
    np.testing.assert_array_equal(marked.rssi, plain.rssi)
    np.testing.assert_array_equal(marked.odom, plain.odom)


def test_empty_middle_cell_is_an_error_trailing_comma_is_not(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"odom\.csv:2: empty cell in column 2"):
        load_trial(*files(tmp_path, "", odom="0,0,0\n1,,0.5\n"))
    t = load_trial(*files(tmp_path, "", odom="0,0,0,\n1,0,0.5,\n"))
    np.testing.assert_array_equal(t.odom[1], [1.0, 0.0, 0.5])


def test_ini_with_a_bom_reads_as_without(shared_data: Path, tmp_path: Path) -> None:
    d = shared_data / "layouts"
    for name in ("TA-Office.lay", "TA-Office.ini"):
        text = (d / name).read_text(encoding="utf-8", errors="replace")
        (tmp_path / name).write_text(BOM + text, encoding="utf-8")
    for extra in ("slabDB.ini", "matDB.ini"):
        if (d / extra).exists():
            shutil.copy(d / extra, tmp_path / extra)
    plain = load_layout(d / "TA-Office.lay", d / "TA-Office.ini")
    marked = load_layout(tmp_path / "TA-Office.lay", tmp_path / "TA-Office.ini")
    np.testing.assert_array_equal(marked.ap_pos, plain.ap_pos)
    np.testing.assert_array_equal(marked.seg_xy, plain.seg_xy)
    assert len(plain.ap_pos) > 0 and len(plain.seg_xy) > 0
