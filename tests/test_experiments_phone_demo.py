"""The phone demo's shipped data (experiments/phone_demo_data/) and its part of ``deeplocnet demo``.

Measured on the shipped files (seed 1, 1000 particles, 12 waypoints after the first):
mean waypoint error PDR alone 5.11 m, WKNN 7.64 m, PF (PDR + floor map + AP map) 4.05 m
(seeds 0 and 2: 3.90 / 4.27 m; at 67734a6, `phone_demo run --seed N`). The bounds below
are about 1.3x those, and the filter must beat PDR alone and WKNN.
"""

from __future__ import annotations

import fnmatch
import gzip
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from deeplocnet.experiments import phone_demo as pd
from deeplocnet.experiments.wknn import WKNN
from deeplocnet.runtime.fingerprints import REST_COLUMN

ROOT = Path(__file__).resolve().parents[1]


def test_shipped_files_load():
    from deeplocnet.runtime.apmap import APMap
    from deeplocnet.sites.floorplans import floor_map_from_geojson, read_geojson_floor
    from deeplocnet.sites.phone_trace import load_trace

    d = pd.DATA_DIR
    for name in pd.FILES:
        assert (d / name).is_file(), name
    total = sum((d / n).stat().st_size for n in pd.FILES)
    assert total < 420_000, f"{total} bytes shipped"           # 410,615 measured (was 1.14 MB)
    tr = load_trace(d / pd.TRACE)
    assert tr.waypoints.shape == (13, 3) and tr.wifi.n_scans == 35 and tr.bad_lines == 0
    assert 60 <= tr.duration_s <= 120 and tr.accel.shape[0] > 1000 and tr.gyro.shape[0] > 1000
    assert tr.magnet.shape[0] == 0 and not tr.skipped          # the dropped line types
    # the rotation vector only as far as the gyro heading's compass offset reads it
    assert 0 < tr.rotvec[-1, 0] - tr.gyro[0, 0] <= pd.ALIGN_S + pd.ROTATION_MARGIN_S
    heard = pd.fresh_bssids(tr)
    amap = APMap.load(d / pd.APMAP)
    assert amap.n_aps > 300 and bool(amap.usable.all()) and amap.floor == "site1/F1"
    assert set(amap.bssids) <= heard                            # only APs the trace hears
    assert amap.meta["left_out"] == "5dd9e7b29191710006b5705b"
    assert amap.meta["left_out"] not in amap.meta["trace_ids"]  # leave-one-out
    wk = WKNN.load(d / pd.FINGERPRINTS)
    assert wk.fingerprints.shape == (1600, len(wk.vocab)) and len(wk.vocab) > 400
    assert wk.vocab[-1] == REST_COLUMN and set(wk.vocab[:-1]) <= heard
    with np.load(d / pd.FINGERPRINTS) as z:
        assert z["rssi_dbm"].dtype == np.int8 and z["heard_bits"].dtype == np.uint8
        assert z["rest_sq_db2"].shape == (1600,) and int(z["rest_sq_db2"].max()) > 0
        assert "5dd9e7b29191710006b5705b" not in [b.decode() for b in z["survey_traces"].tolist()]
    fm = floor_map_from_geojson(d)
    floor = read_geojson_floor(d)
    assert fm.n_free > 100_000 and floor.width > 0
    with gzip.open(d / pd.TRACE, "rb") as fh:          # lines kept verbatim: types of the demo only
        types = {ln.split(b"\t")[1] for ln in fh.read().splitlines() if not ln.startswith(b"#")}
    assert types == {t.encode() for t in pd.KEPT_TYPES}
    assert "MIT License" in (d / "LICENSE").read_text()
    assert "indoor-location-competition-20" in (d / "README.md").read_text()


def test_fingerprint_file_round_trip(tmp_path):

    rng = np.random.default_rng(0)
    fp = rng.integers(-95, -30, (20, 7)).astype(float)
    fp[rng.random(fp.shape) < 0.5] = np.nan
    fp[:, 0] = -40.0                                         # every row hears something
    wk = WKNN(fp, rng.uniform(0, 50, (20, 2)), [f"aa:bb:cc:dd:ee:{i:02x}" for i in range(7)], k=3)
    wk.save(tmp_path / "a.npz", ["x", "y"])
    wk.save(tmp_path / "b.npz", ["x", "y"])
    assert (tmp_path / "a.npz").read_bytes() == (tmp_path / "b.npz").read_bytes()   # deterministic
    back = WKNN.load(tmp_path / "a.npz")
    assert back.vocab == wk.vocab and back.k == 3
    np.testing.assert_array_equal(back.fingerprints, wk.fingerprints)
    np.testing.assert_allclose(back.positions, wk.positions, atol=1e-5)
    q = rng.integers(-90, -30, (5, 7)).astype(float)
    np.testing.assert_allclose(back.locate(q), wk.locate(q), atol=1e-4)
    # kept columns only: for queries that hear no other BSSID, the same neighbours and positions
    wk.save(tmp_path / "c.npz", ["x", "y"], keep=set(wk.vocab[:4]))
    part = WKNN.load(tmp_path / "c.npz")
    assert part.vocab == [*wk.vocab[:4], REST_COLUMN]
    q[:, 4:] = np.nan
    q_part = np.column_stack([q[:, :4], np.full(5, np.nan)])
    np.testing.assert_allclose(part.locate(q_part), back.locate(q), atol=1e-9)
    # the rest column is what keeps them: the kept columns alone give other positions
    cut = WKNN(fp[:, :4], part.positions, wk.vocab[:4], k=3)
    assert np.abs(cut.locate(q[:, :4]) - back.locate(q)).max() > 0.1


def test_pick_trace_rule():
    d = {"a": 30.0, "b": 61.0, "c": 70.0, "d": 80.0, "e": 90.0, "f": 130.0}
    assert pd.pick_trace(d) == "c"               # lower median of b, c, d, e
    assert pd.pick_trace({"x": 100.0}) == "x"
    with pytest.raises(ValueError, match="60-120 s"):
        pd.pick_trace({"x": 10.0})


def test_phone_demo_runs_and_the_filter_wins(tmp_path):
    res = pd.run_phone_demo(seed=1, plot=tmp_path / "phone.png")
    m = res["methods"]
    assert set(m) == {"pdr", "wknn", "pf", pd.NO_TAP}
    for s in m.values():
        assert s["n"] == 12 and all(math.isfinite(s[k]) for k in ("mean_m", "median_m", "p90_m"))
    assert m["pf"]["mean_m"] <= 5.2            # measured 4.03 m
    assert m["pdr"]["mean_m"] <= 6.6           # 5.11 m (deterministic)
    assert m["wknn"]["mean_m"] <= 9.9          # 7.64 m (deterministic)
    assert m["pf"]["mean_m"] < m["pdr"]["mean_m"] and m["pf"]["mean_m"] < m["wknn"]["mean_m"]
    assert m[pd.NO_TAP]["mean_m"] <= 9.1      # measured 6.99 m (one walk; seeds 2, 3: 5.00, 4.39)
    assert res["particles_no_tap"] == 10 * res["particles"]
    assert (tmp_path / "phone.png").stat().st_size > 10_000
    table = pd.phone_table(res)
    assert "PF: PDR + floor map + AP map" in table and "PF without a start tap (fingerprints)" in table


def test_demo_command_has_the_phone_rows(tmp_path, capsys):
    from deeplocnet.cli_support import run_command
    from deeplocnet.experiments import cli_demo

    out = tmp_path / "demo.png"
    rc = run_command("deeplocnet demo", cli_demo.__name__,
                     ["--trials", "1", "--particles", "100", "--out", str(out), "--json"], "demo")
    assert rc in (0, 1)                          # 1: no shipped classifier (NC only)
    res = json.loads(capsys.readouterr().out)
    phone = res["phone"]
    assert phone["trace"] == "5dd9e7b29191710006b5705b"
    assert set(phone["methods"]) == {"pdr", "wknn", "pf", pd.NO_TAP}
    assert Path(phone["plot"]) == (tmp_path / "demo_phone.png").resolve() and Path(phone["plot"]).is_file()
    args = ["--trials", "1", "--particles", "100", "--out", str(out), "--json", "--no-phone"]
    run_command("deeplocnet demo", cli_demo.__name__, args, "demo")
    assert json.loads(capsys.readouterr().out)["phone"] is None


def test_track_on_the_shipped_folder_writes_csv_and_tum(tmp_path, capsys):
    from deeplocnet.experiments import cli_track

    d = pd.DATA_DIR
    rc = cli_track.main(["--floor", str(d), "--apmap", str(d / pd.APMAP), "--trace", str(d / pd.TRACE),
                         "--particles", "300", "--out", str(tmp_path / "t.csv"), "--json"])
    assert rc == 0
    res = json.loads(capsys.readouterr().out)
    assert res["out"].endswith("t.csv") and res["tum"].endswith("t.tum")
    rows = (tmp_path / "t.csv").read_text().splitlines()
    tum = (tmp_path / "t.tum").read_text().splitlines()
    assert rows[0] == "t_s,x_m,y_m,heading_rad" and len(rows) - 1 == len(tum) == res["estimates"]
    assert len(tum[0].split()) == 8
    assert cli_track.main(["--floor", str(d), "--apmap", str(d / pd.APMAP), "--trace", str(d / pd.TRACE),
                           "--out", str(tmp_path / "t.tum")]) == 2
    assert "must end in .csv" in capsys.readouterr().err


def test_package_data_lists_the_shipped_files():
    if sys.version_info >= (3, 11):
        import tomllib
    else:
        import tomli as tomllib
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    pats = cfg["tool"]["setuptools"]["package-data"]["deeplocnet.experiments"]
    rel = pd.DATA_DIR.relative_to(ROOT / "experiments")
    for name in pd.FILES:
        assert any(fnmatch.fnmatch(f"{rel}/{name}", p) for p in pats), name
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert all(f'"{name}"' in ci for name in pd.FILES)


def test_trimmed_trace_is_the_shipped_one_and_reads_the_same(shared_data, tmp_path):
    """trim_trace on the full source trace gives the shipped bytes; check_trimmed passes on
    it and fails when the rotation vector is cut inside the gyro heading's alignment window."""
    from deeplocnet.runtime.apmap import APMap
    from deeplocnet.sites.phone_trace import load_trace

    src = shared_data / "ilc2020/site1/F1/path_data_files/5dd9e7b29191710006b5705b.txt.gz"
    if not src.is_file():
        pytest.skip(f"{src} not found")
    d = pd.DATA_DIR
    full = load_trace(src)
    read = set(APMap.load(d / pd.APMAP).bssids) | set(WKNN.load(d / pd.FINGERPRINTS).vocab[:-1])
    until = float(full.gyro[0, 0]) + pd.ALIGN_S + pd.ROTATION_MARGIN_S
    out = tmp_path / "t.txt.gz"
    pd.trim_trace(src, out, bssids=read, rotation_until_s=until)
    assert out.read_bytes() == (d / pd.TRACE).read_bytes()
    pd.check_trimmed(full, load_trace(out), sorted(read))
    pd.trim_trace(src, out, bssids=read, rotation_until_s=until - pd.ALIGN_S)
    with pytest.raises(ValueError, match="steps"):
        pd.check_trimmed(full, load_trace(out), sorted(read))
