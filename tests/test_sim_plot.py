"""show-layout's picture: the default AP stands inside the building, --ap counts from 1."""

from __future__ import annotations

import numpy as np
import pytest

from deeplocnet.cli import main
from deeplocnet.sim.layout import load_layout
from deeplocnet.sim.office import office_files
from deeplocnet.sim.plot import default_ap, rssi_map


def test_the_default_ap_has_a_los_region() -> None:
    lay = load_layout(*office_files())
    ap = default_ap(lay)
    assert lay.ap_names[ap] == "AP2"  # AP1 stands outside the Office (y = -1 m)
    assert not rssi_map(lay, ap=0, resolution=0.5)[3].any()
    assert rssi_map(lay, ap=ap, resolution=0.5)[3].any()


@pytest.mark.parametrize(("ap", "expect"), [("0", "count from 1"), ("10", "has APs 1..9")])
def test_ap_is_numbered_as_in_the_figure(ap: str, expect: str, tmp_path, capsys) -> None:
    lay, ini = office_files()
    assert main(["show-layout", "--layout", lay, "--ini", ini, "--out", str(tmp_path / "o.png"),
                 "--ap", ap]) == 2
    assert expect in capsys.readouterr().err


def test_show_layout_draws_the_named_ap(tmp_path, capsys) -> None:
    lay, ini = office_files()
    assert main(["show-layout", "--layout", lay, "--ini", ini, "--out", str(tmp_path / "o.png"),
                 "--ap", "3", "--resolution", "0.5"]) == 0
    assert "heat map of AP3" in capsys.readouterr().err
    assert (tmp_path / "o.png").stat().st_size > 10_000
    assert np.isfinite(rssi_map(load_layout(lay, ini), ap=2, resolution=1.0)[2]).any()
