"""sites.phone_trace: the ILC 2020 trace reader on a synthetic trace with every line type,
on two real traces against grep-like counts, and on bad input."""

from __future__ import annotations

import gzip
import time
import zlib
from pathlib import Path

import numpy as np
import pytest

from deeplocnet.sites.phone_trace import (
    CACHED_AGE_S,
    TraceFormatError,
    list_traces,
    load_trace,
)

T0 = 1574559495000  # ms

SYNTH_LINES: list[bytes] = [
    b"#\tstartTime:1574559495000",
    b"#\tSiteID:S1\tSiteName:Test Mall\tFloorId:f1\tFloorName:F1",
    b"#\tBrand:ACME\tModel:X 1\tAndroidName:9\tAPILevel:28\t",
    b"#\ttype:1\tname:Acc\tvendor:V",
    b"1574559495010\tTYPE_WAYPOINT\t1.5\t2.5",
    b"1574559495020\tTYPE_ACCELEROMETER\t0.1\t0.2\t9.8\t3",
    b"1574559495040\tTYPE_ACCELEROMETER\t0.2\t0.3\t9.7\t3",
    b"1574559495060\tTYPE_ACCELEROMETER\tabc\t0.3\t9.7\t3",  # bad: not a number
    b"1574559495070\tTYPE_ACCELEROMETER\tNaN\t0.3\t9.7\t3",  # bad: not finite
    b"1574559495080\tTYPE_ACCELEROMETER\t0.3\t9.7\t3",  # bad: field count
    b"1574559495030\tTYPE_ACCELEROMETER\t0.15\t0.25\t9.75\t3\r",  # out of order, CRLF
    b"1574559495020\tTYPE_GYROSCOPE\t0.01\t0.02\t0.03\t3",
    b"1574559495020\tTYPE_MAGNETIC_FIELD\t30\t5\t-30\t3",
    b"1574559495020\tTYPE_ROTATION_VECTOR\t0.06\t0.08\t0.57\t3",
    b"1574559495040\tTYPE_ROTATION_VECTOR\t0.06\t0.08\t0.58\t3",
    b"1574559495020\tTYPE_ACCELEROMETER_UNCALIBRATED\t0.1\t0.2\t9.8\t0\t0\t0\t3",
    b"1574559495020\tTYPE_GYROSCOPE_UNCALIBRATED\t0.01\t0.02\t0.03\t0.001\t0.002\t0.003\t3",
    b"1574559495020\tTYPE_MAGNETIC_FIELD_UNCALIBRATED\t-18\t-75\t-322\t-47\t-81\t-292\t3",
    # scan 1 (t = T0 + 2000 ms): fresh, cached (10 s old), a duplicate BSSID (weaker, then stronger)
    b"1574559497000\tTYPE_WIFI\tFMI\tA8:0C:CA:03:9D:D7\t-49\t2422\t1574559496000",
    b"1574559497000\tTYPE_WIFI\tOld AP\t74:ee:2a:cd:eb:43\t-53\t2427\t1574559487000",
    b"1574559497000\tTYPE_WIFI\t\ta8:0c:ca:83:9d:d7\t-70\t5785\t1574559495000",  # 2.0 s: fresh
    b"1574559497000\tTYPE_WIFI\t\ta8:0c:ca:83:9d:d7\t-60\t5785\t1574559496600",
    # scan 0 (written later, stamped earlier): an SSID with a tab, a non-UTF-8 SSID
    b"1574559495500\tTYPE_WIFI\tMy\tCafe\ta8:0c:ca:03:9d:d7\t-55\t2422\t1574559495000",
    b"1574559495500\tTYPE_WIFI\t\xff\xfe caf\xe9\t04:33:89:79:fc:7c\t-80\t2412\t1574559494900",
    b"1574559495500\tTYPE_WIFI\tshort\t-80\t2412",  # bad: field count
    b"1574559495500\tTYPE_WIFI\tx\t04:33:89:79:fc:7d\t-8x\t2412\t1574559494900",  # bad: rssi
    b"1574559496436\tTYPE_BEACON\t9195B3AD\t0\t0\t-56\t-93\t45.0\tE0:78:A3:3D:B5:D6\t1574559496436",
    b"1574559495379\tTYPE_BLUE\t\t16:E5:41:F6:CC:67\t-95",
    b"1574559495406\tTYPE_BLUE\t\t6B:63:72:7B:48:B4\t-73",
    b"1574559495379\tTYPE_BLU4\t25000\t11257\t-95",
    b"1574559495260\tTYPE_DIST1\t19.3\t8.2\t-5.5",
    b"hello world",  # bad: no fields
    b"1574559495500\tNOT_A_TYPE\t1",  # bad: unknown record
    b"",  # blank: ignored
    b"1574559495010\tTYPE_WAYPOINT\tnan\t2.5",  # bad
    b"1574559498000\tTYPE_WAYPOINT\t4.5\t6.5",
    b"1574559497500\tTYPE_WAYPOINT\t3.5\t4.5",  # out of order
    b"#\tendTime:1574559498000",
]
SYNTH_BAD = 8


def write(path: Path, lines: list[bytes], gz: bool = False) -> Path:
    data = b"\n".join(lines) + b"\n"
    path.write_bytes(gzip.compress(data) if gz else data)
    return path


@pytest.mark.parametrize("gz", [False, True])
def test_synthetic_every_line_type(tmp_path: Path, gz: bool) -> None:
    p = write(tmp_path / ("t.txt.gz" if gz else "t.txt"), SYNTH_LINES, gz)
    tr = load_trace(p)
    assert tr.bad_lines == SYNTH_BAD
    assert tr.skipped == {"TYPE_BEACON": 1, "TYPE_BLUE": 2, "TYPE_BLU4": 1, "TYPE_DIST1": 1}
    assert (tr.site, tr.floor, tr.phone, tr.android) == ("S1", "F1", "ACME X 1", "9")
    assert tr.meta["SiteName"] == "Test Mall" and tr.meta["endTime"] == "1574559498000"
    assert tr.meta["sensor.1"] == "name:Acc\tvendor:V"
    assert "_truncated" not in tr.meta
    np.testing.assert_allclose(
        tr.waypoints, [[T0 / 1e3 + 0.010, 1.5, 2.5], [T0 / 1e3 + 2.5, 3.5, 4.5], [T0 / 1e3 + 3.0, 4.5, 6.5]]
    )
    np.testing.assert_allclose(tr.accel[:, 0] - T0 / 1e3, [0.020, 0.030, 0.040], atol=1e-6)
    np.testing.assert_allclose(
        tr.accel[:, 1:], [[0.1, 0.2, 9.8, 3], [0.15, 0.25, 9.75, 3], [0.2, 0.3, 9.7, 3]]
    )
    for name, n, width in [("gyro", 1, 5), ("magnet", 1, 5), ("rotvec", 2, 5), ("accel_uncal", 1, 8),
                           ("gyro_uncal", 1, 8), ("magnet_uncal", 1, 8)]:
        assert getattr(tr, name).shape == (n, width), name
    np.testing.assert_allclose(tr.magnet_uncal[0, 1:], [-18, -75, -322, -47, -81, -292, 3])

    w = tr.wifi
    np.testing.assert_allclose(w.t - T0 / 1e3, [0.5, 2.0], atol=1e-6)
    assert w.bssids == ["04:33:89:79:fc:7c", "74:ee:2a:cd:eb:43", "a8:0c:ca:03:9d:d7", "a8:0c:ca:83:9d:d7"]
    assert len(w.rssi) == 6
    assert w.scan.tolist() == [0, 0, 1, 1, 1, 1]
    assert [w.bssids[i] for i in w.bssid] == [
        "a8:0c:ca:03:9d:d7", "04:33:89:79:fc:7c",
        "a8:0c:ca:03:9d:d7", "74:ee:2a:cd:eb:43", "a8:0c:ca:83:9d:d7", "a8:0c:ca:83:9d:d7",
    ]
    assert w.cached.tolist() == [False, False, False, True, False, False]
    np.testing.assert_allclose(w.freq, [2422, 2412, 2422, 2427, 5785, 5785])
    np.testing.assert_allclose(w.last_seen[3], 1574559487.0)

    vocab = ["A8:0C:CA:83:9D:D7", "74:ee:2a:cd:eb:43", "a8:0c:ca:03:9d:d7", "00:00:00:00:00:00"]
    m = w.matrix(vocab)
    nan = np.nan
    np.testing.assert_array_equal(m, [[nan, nan, -55, nan], [-60, nan, -49, nan]])
    m_all = w.matrix(vocab, fresh_only=False)
    np.testing.assert_array_equal(m_all, [[nan, nan, -55, nan], [-60, -53, -49, nan]])
    assert w.matrix([]).shape == (2, 0)


def test_cached_threshold_is_the_declared_constant(tmp_path: Path) -> None:
    age_ms = [int(1000 * CACHED_AGE_S) - 10, int(1000 * CACHED_AGE_S) + 10]
    lines = [b"1574559495010\tTYPE_WAYPOINT\t1\t2"] + [
        f"1574559497000\tTYPE_WIFI\ts\t00:00:00:00:00:0{i}\t-50\t2412\t{1574559497000 - a}".encode()
        for i, a in enumerate(age_ms)
    ]
    tr = load_trace(write(tmp_path / "t.txt", lines))
    assert tr.wifi.cached.tolist() == [False, True]


def grep_counts(path: Path) -> dict[str, int]:
    """Independent of the reader: substring counts over the whole text, like grep -c."""
    text = gzip.decompress(path.read_bytes()).decode("utf-8", errors="replace")
    return {t: text.count(f"\t{t}\t") for t in (
        "TYPE_WAYPOINT", "TYPE_ACCELEROMETER", "TYPE_GYROSCOPE", "TYPE_MAGNETIC_FIELD",
        "TYPE_ROTATION_VECTOR",
        "TYPE_ACCELEROMETER_UNCALIBRATED", "TYPE_GYROSCOPE_UNCALIBRATED", "TYPE_MAGNETIC_FIELD_UNCALIBRATED",
        "TYPE_WIFI", "TYPE_BEACON", "TYPE_BLUE", "TYPE_BLU4")}


def wifi_reference(path: Path) -> tuple[int, int]:
    """Scan count and cached-reading count by a plain loop over the lines."""
    scans, cached = set(), 0
    for line in gzip.decompress(path.read_bytes()).decode("utf-8", errors="replace").splitlines():
        f = line.split("\t")
        if len(f) > 1 and f[1] == "TYPE_WIFI":
            scans.add(f[0])
            cached += int(f[0]) - int(f[-1]) > 1000 * CACHED_AGE_S
    return len(scans), cached


# (trace id, counts from `zcat | cut -f2 | sort | uniq -c` and the loop above, checked once by hand)
REAL = [
    ("5dd9e7aac5b77e0006b1732b", {"TYPE_WAYPOINT": 7, "TYPE_ACCELEROMETER": 1579, "TYPE_WIFI": 2398,
                                  "TYPE_BEACON": 37, "TYPE_BLUE": 225}, 16),
    ("5dd9ef979191710006b57086", {"TYPE_WAYPOINT": 17, "TYPE_ACCELEROMETER": 5755, "TYPE_WIFI": 8622,
                                  "TYPE_BEACON": 1, "TYPE_BLUE": 88}, 56),
]


@pytest.mark.parametrize(("trace_id", "known", "n_scans"), REAL)
def test_real_trace_counts(shared_data: Path, trace_id: str, known: dict[str, int], n_scans: int) -> None:
    path = shared_data / "ilc2020/site1/F1/path_data_files" / f"{trace_id}.txt.gz"
    c = grep_counts(path)
    for k, v in known.items():
        assert c[k] == v, k
    t0 = time.perf_counter()
    tr = load_trace(path)
    elapsed = time.perf_counter() - t0
    assert elapsed < 1.0, f"{elapsed:.2f} s"  # measured 0.04 / 0.16 s
    assert tr.bad_lines == 0
    assert len(tr.waypoints) == c["TYPE_WAYPOINT"]
    for name, typ in [("accel", "TYPE_ACCELEROMETER"), ("gyro", "TYPE_GYROSCOPE"),
                      ("magnet", "TYPE_MAGNETIC_FIELD"), ("rotvec", "TYPE_ROTATION_VECTOR"),
                      ("accel_uncal", "TYPE_ACCELEROMETER_UNCALIBRATED"),
                      ("gyro_uncal", "TYPE_GYROSCOPE_UNCALIBRATED"),
                      ("magnet_uncal", "TYPE_MAGNETIC_FIELD_UNCALIBRATED")]:
        assert len(getattr(tr, name)) == c[typ], name
    assert len(tr.wifi.rssi) == c["TYPE_WIFI"]
    assert tr.skipped["TYPE_BEACON"] == c["TYPE_BEACON"]
    assert tr.skipped["TYPE_BLUE"] == c["TYPE_BLUE"] and tr.skipped["TYPE_BLU4"] == c["TYPE_BLU4"]
    ref_scans, ref_cached = wifi_reference(path)
    assert tr.wifi.n_scans == ref_scans == n_scans
    assert int(tr.wifi.cached.sum()) == ref_cached
    for a in (tr.waypoints, tr.accel, tr.rotvec, tr.accel_uncal):
        assert np.all(np.diff(a[:, 0]) >= 0)
    assert np.all(np.diff(tr.wifi.t) > 0)
    assert (tr.floor, tr.phone, tr.android) == ("F1", "OPPO PBCM10", "8.1.0")
    if trace_id == REAL[0][0]:
        np.testing.assert_allclose(tr.waypoints[0], [1574559495.263, 81.317215, 93.31349])
        np.testing.assert_allclose(tr.waypoints[-1], [1574559525.978, 75.371765, 94.800575])
        m = tr.wifi.matrix(tr.wifi.bssids, fresh_only=False)
        pairs = set(zip(tr.wifi.scan.tolist(), tr.wifi.bssid.tolist(), strict=True))
        assert int(np.isfinite(m).sum()) == len(pairs)


def test_list_traces(shared_data: Path) -> None:
    floor = shared_data / "ilc2020/site1/F1"
    paths = list_traces(floor)
    assert len(paths) == 106 and paths == sorted(paths)
    assert list_traces(floor / "path_data_files") == paths
    with pytest.raises(FileNotFoundError, match="no such folder"):
        list_traces(floor / "missing")


def test_empty_trace(tmp_path: Path) -> None:
    p = tmp_path / "empty.txt"
    p.write_bytes(b"")
    with pytest.raises(TraceFormatError, match=r"empty\.txt: empty trace") as e:
        load_trace(p)
    assert "\n" not in str(e.value)
    for name, data in [("empty.txt.gz", gzip.compress(b"")), ("blank.txt", b"\n  \n\n")]:
        (tmp_path / name).write_bytes(data)
        with pytest.raises(TraceFormatError, match=f"{name}: empty trace"):
            load_trace(tmp_path / name)


def test_no_waypoints(tmp_path: Path) -> None:
    lines = [line for line in SYNTH_LINES if b"TYPE_WAYPOINT" not in line]
    p = write(tmp_path / "nowp.txt", lines)
    with pytest.raises(TraceFormatError, match=r"nowp\.txt: no waypoints"):
        load_trace(p)
    tr = load_trace(p, require_waypoints=False)
    assert tr.waypoints.shape == (0, 3) and len(tr.accel) == 3


def test_nothing_but_junk(tmp_path: Path) -> None:
    p = write(tmp_path / "junk.txt", [b"hello", b"1\tTYPE_WAYPOINT\tx\ty", b"1\tTYPE_BLUE\ta\tb\tc"])
    with pytest.raises(TraceFormatError, match=r"no waypoints .*2 bad lines"):
        load_trace(p)
    p = write(tmp_path / "wponly.txt", [b"1574559495010\tTYPE_WAYPOINT\t1\t2"])
    with pytest.raises(TraceFormatError, match="no sensor or WiFi lines"):
        load_trace(p)


def test_truncated_gz(shared_data: Path, tmp_path: Path) -> None:
    src = shared_data / "ilc2020/site1/F1/path_data_files" / f"{REAL[0][0]}.txt.gz"
    raw = src.read_bytes()
    cut = raw[: int(len(raw) * 0.6)]
    p = tmp_path / "cut.txt.gz"
    p.write_bytes(cut)
    with pytest.raises(EOFError):
        gzip.decompress(cut)  # really truncated
    tr = load_trace(p)
    assert tr.meta["_truncated"].startswith("gzip stream ends early")
    # what a streaming gunzip gets out of the prefix: complete lines are kept, the partial one is bad
    text = zlib.decompressobj(wbits=31).decompress(cut).decode("utf-8", errors="replace")
    complete = text[: text.rindex("\n") + 1]
    assert len(tr.accel) == complete.count("\tTYPE_ACCELEROMETER\t") < 1579
    assert tr.bad_lines == 1
    assert len(tr.waypoints) == complete.count("\tTYPE_WAYPOINT\t") >= 1

    p.write_bytes(raw[:40])
    with pytest.raises(TraceFormatError, match=r"cut\.txt\.gz: truncated \.gz, "):
        load_trace(p)


def test_non_utf8_ssid(tmp_path: Path) -> None:
    lines = [
        b"1574559495010\tTYPE_WAYPOINT\t1\t2",
        b"1574559497000\tTYPE_WIFI\t\xc0\xaf\xff\tAA:BB:CC:DD:EE:FF\t-50\t2412\t1574559496500",
        "1574559497000\tTYPE_WIFI\t大美和优\taa:bb:cc:dd:ee:00\t-60\t2412\t1574559496500".encode(),
    ]
    for gz in (False, True):
        tr = load_trace(write(tmp_path / ("u.txt.gz" if gz else "u.txt"), lines, gz))
        assert tr.bad_lines == 0
        assert tr.wifi.bssids == ["aa:bb:cc:dd:ee:00", "aa:bb:cc:dd:ee:ff"]
        np.testing.assert_array_equal(tr.wifi.matrix(["aa:bb:cc:dd:ee:ff"]), [[-50.0]])


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(TraceFormatError, match="cannot read"):
        load_trace(tmp_path / "nope.txt")
