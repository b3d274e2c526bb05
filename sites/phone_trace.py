"""Phone traces of the Indoor Location Competition 2.0 (``.txt`` / ``.txt.gz``) as typed arrays.

Canonical call::

    from deeplocnet.sites.phone_trace import load_trace, list_traces
    tr = load_trace("site1/F1/path_data_files/5dd9e7aac5b77e0006b1732b.txt.gz")
    tr.waypoints                  # (K, 3) t_s, x_m, y_m   (ground truth, floor-image frame)
    tr.accel                      # (n, 5) t_s, ax, ay, az (m/s^2), accuracy
    tr.wifi.matrix(vocab)         # (S, len(vocab)) dBm, NaN = not heard, fresh readings only
    tr.bad_lines, tr.skipped      # what was not read, and why

Units: seconds (unix, from the file's millisecond stamps), metres, dBm, MHz.
Every array is sorted by time (stable; the files interleave WiFi lines stamped
at scan delivery with later sensor lines, and the last waypoint is often
written at the end). Values are ``SensorEvent.values`` as recorded.

Line handling (counts are exact and tested):

* ``#`` lines are metadata: ``key:value`` pairs separated by tabs go to
  ``meta``; the sensor-description lines (``type:1 name:... vendor:...``)
  go to ``meta["sensor.<type>"]`` as their raw text.
* Known data lines with the wrong field count or a field that is not a
  finite number are *bad lines*: dropped and counted in ``bad_lines``. So is
  an unrecognisable line (no tab-separated ``unix_ms TYPE``), and the
  partial last line of a truncated ``.gz``.
* Line types this reader does not keep (``TYPE_BEACON``, ``TYPE_BLUE``,
  ``TYPE_BLU4``, ``TYPE_DIST1``, ...) are counted by type in ``skipped``.
* A truncated ``.gz`` is read up to where it ends; ``meta["_truncated"]``
  says so. Bytes that are not UTF-8 (SSIDs) are decoded with
  ``errors="replace"``.
* :class:`TraceFormatError` (a ``ValueError``) only when nothing usable is
  left: an empty file, no waypoints (unless ``require_waypoints=False``),
  or neither sensor nor WiFi lines. Its message is one line naming the file.

WiFi: the lines of one scan share their first column (the scan's system
time). A reading is *cached* when its last-seen time is more than
``CACHED_AGE_S`` older than its scan: Android returns the previous scans'
results for APs not heard again.
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

# Age (scan time - last seen) above which a WiFi reading counts as cached.
# Measured on all 601,160 WiFi lines of site1/F1: fresh readings form a hump at
# 0.2-2.3 s (the scan sweeps channels for ~2 s before results are delivered),
# readings carried over from the previous scan (scans every ~2.3 s, median)
# start at ~2.7 s; the histogram's trough is 2.3-2.7 s (0.1 s bins: 1647, 980,
# 985, 1171 readings against 4-9 thousand on either side). 2.5 s is its middle.
CACHED_AGE_S = 2.5

# The line types kept, with the number of tab-separated fields (incl. time and type).
SENSOR3 = {
    "TYPE_ACCELEROMETER": "accel",
    "TYPE_GYROSCOPE": "gyro",
    "TYPE_MAGNETIC_FIELD": "magnet",
    "TYPE_ROTATION_VECTOR": "rotvec",
}
SENSOR6 = {
    "TYPE_ACCELEROMETER_UNCALIBRATED": "accel_uncal",
    "TYPE_GYROSCOPE_UNCALIBRATED": "gyro_uncal",
    "TYPE_MAGNETIC_FIELD_UNCALIBRATED": "magnet_uncal",
}
WAYPOINT = "TYPE_WAYPOINT"
WIFI = "TYPE_WIFI"
N_FIELDS = {**{k: 6 for k in SENSOR3}, **{k: 9 for k in SENSOR6}, WAYPOINT: 4}
WIFI_MIN_FIELDS = 7  # time, type, ssid, bssid, rssi, freq, last_seen (an SSID holding tabs makes more)

F64 = NDArray[np.float64]


class TraceFormatError(ValueError):
    """Nothing usable in a trace file; the message is one line naming the file."""


@dataclass
class WifiScans:
    """WiFi readings, one row per (scan, AP) line, grouped into scans by their scan time."""

    t: F64  # (S,) scan time, seconds (unix), sorted, unique
    bssids: list[str]  # vocabulary of this trace (sorted, lower case)
    scan: NDArray[np.intp]  # (R,) row -> scan index
    bssid: NDArray[np.intp]  # (R,) row -> index into bssids
    rssi: F64  # (R,) dBm
    freq: F64  # (R,) MHz
    last_seen: F64  # (R,) seconds (unix)
    cached: NDArray[np.bool_]  # (R,) t[scan] - last_seen > CACHED_AGE_S

    def matrix(self, vocab: Sequence[str], fresh_only: bool = True) -> F64:
        """``(S, len(vocab))`` dBm; NaN = not heard. Duplicates in a scan: the strongest kept.

        BSSIDs not in ``vocab`` are ignored; ``vocab`` is matched case-insensitively.
        """
        col_of = {b.lower(): i for i, b in enumerate(vocab)}
        out = np.full((len(self.t), len(vocab)), np.nan)
        if len(self.rssi) == 0 or not col_of:
            return out
        lut = np.array([col_of.get(b, -1) for b in self.bssids], dtype=np.intp)
        col = lut[self.bssid] if len(lut) else np.empty(0, np.intp)
        keep = col >= 0
        if fresh_only:
            keep &= ~self.cached
        # fmax ignores the NaN fill, so the first reading wins, later ones only if stronger
        np.fmax.at(out, (self.scan[keep], col[keep]), self.rssi[keep])
        return out

    @property
    def n_scans(self) -> int:
        return len(self.t)


@dataclass
class PhoneTrace:
    path: str
    site: str | None  # SiteID from the header
    floor: str | None  # FloorName ("F1")
    phone: str | None  # "Brand Model"
    android: str | None  # AndroidName ("8.1.0")
    meta: dict[str, str]
    waypoints: F64  # (K, 3) t_s, x_m, y_m
    accel: F64  # (n, 5) t_s, v0, v1, v2, accuracy
    gyro: F64
    magnet: F64
    rotvec: F64
    accel_uncal: F64  # (n, 8) t_s, v0..v5, accuracy
    gyro_uncal: F64
    magnet_uncal: F64
    wifi: WifiScans
    bad_lines: int
    skipped: dict[str, int] = field(default_factory=dict)

    @property
    def duration_s(self) -> float:
        """Time from the first to the last waypoint."""
        return float(self.waypoints[-1, 0] - self.waypoints[0, 0]) if len(self.waypoints) else 0.0


def list_traces(floor_dir: str | Path) -> list[Path]:
    """The trace files (``*.txt``, ``*.txt.gz``) of a floor folder, sorted by name.

    Looks in ``floor_dir/path_data_files`` if it exists, else in ``floor_dir`` itself.
    """
    d = Path(floor_dir)
    if (d / "path_data_files").is_dir():
        d = d / "path_data_files"
    if not d.is_dir():
        raise FileNotFoundError(f"{d}: no such folder")
    return sorted(p for p in d.iterdir() if p.is_file() and p.name.endswith((".txt", ".txt.gz")))


def _read_bytes(path: Path) -> tuple[bytes, bool]:
    """The file's bytes, gunzipped if it is gzip; True if a gzip stream ended early."""
    raw = path.read_bytes()
    if raw[:2] != b"\x1f\x8b":
        return raw, False
    parts: list[bytes] = []
    data = raw
    while data:
        d = zlib.decompressobj(wbits=31)  # 31: gzip header and trailer
        try:
            parts.append(d.decompress(data))
            parts.append(d.flush())
        except zlib.error:
            # corrupt past some point: keep what came out
            return b"".join(parts), True
        if not d.eof:
            return b"".join(parts), True
        data = d.unused_data  # a concatenated member (gzip allows several)
        if data[:2] != b"\x1f\x8b":
            break
    return b"".join(parts), False


def _parse_header(line: str, meta: dict[str, str]) -> None:
    fields = [f for f in line[1:].strip().split("\t") if f]
    if not fields:
        return
    if fields[0].startswith("type:"):
        meta["sensor." + fields[0][5:]] = "\t".join(fields[1:])
        return
    for f in fields:
        k, sep, v = f.partition(":")
        if sep:
            meta[k.strip()] = v.strip()


def _floats(rows: list[list[str]], cols: list[int] | None = None) -> F64:
    """String rows (or their columns ``cols``) as float64 ``(n, k)``; a field that does not
    parse makes its row NaN (so callers drop it with the non-finite rows)."""
    sel = rows if cols is None else [[r[c] for c in cols] for r in rows]
    try:
        return np.array(sel, dtype=np.float64)
    except ValueError:  # one bad number somewhere: convert row by row
        out = np.full((len(sel), len(sel[0])), np.nan)
        for i, r in enumerate(sel):
            try:
                out[i] = [float(v) for v in r]
            except ValueError:
                pass
        return out


def _to_array(rows: list[list[str]], width: int) -> tuple[F64, int]:
    """Split lines ``[t_ms, "0", v...]`` -> float64 ``(n, width)`` ``[t_s, v...]`` sorted by
    time; rows with a field that does not parse or is not finite are dropped and counted."""
    if not rows:
        return np.empty((0, width)), 0
    a = np.delete(_floats(rows), 1, axis=1)  # column 1 is the type field, set to "0"
    ok = np.all(np.isfinite(a), axis=1)
    bad = int(len(a) - ok.sum())
    if bad:
        a = a[ok]
    a[:, 0] *= 1e-3  # ms -> s (float64: 1e-7 s resolution at unix times)
    if len(a) > 1 and np.any(np.diff(a[:, 0]) < 0):
        a = a[np.argsort(a[:, 0], kind="stable")]
    return a, bad


def _wifi(rows: list[list[str]]) -> tuple[WifiScans, int]:
    """Split lines ``[t_ms, TYPE_WIFI, ssid, bssid, rssi, freq, last_seen_ms]`` -> WifiScans,
    bad-row count.

    A row is bad if a number does not parse or is not finite, or the BSSID is empty."""
    n = len(rows)
    if n == 0:
        e = np.empty(0)
        empty_i = np.empty(0, np.intp)
        return WifiScans(e, [], empty_i, empty_i.copy(), e.copy(), e.copy(), e.copy(), np.empty(0, bool)), 0
    # fields: t_ms, TYPE_WIFI, ssid, bssid, rssi, freq, last_seen_ms
    a = _floats(rows, [0, 4, 5, 6])
    names = np.array([r[3].strip().lower() for r in rows], dtype=str)
    keep = np.all(np.isfinite(a), axis=1) & (np.char.str_len(names) > 0)
    bad = int(n - keep.sum())
    a, names = a[keep], names[keep]
    order = np.argsort(a[:, 0], kind="stable")
    a, names = a[order], names[order]
    t_scan, scan = np.unique(a[:, 0], return_inverse=True)
    vocab, bidx = np.unique(names, return_inverse=True)
    t_s = t_scan * 1e-3
    last_seen = a[:, 3] * 1e-3
    scan = scan.astype(np.intp).reshape(-1)
    cached = (t_s[scan] - last_seen) > CACHED_AGE_S
    return WifiScans(
        t=t_s, bssids=[str(b) for b in vocab], scan=scan, bssid=bidx.astype(np.intp).reshape(-1),
        rssi=a[:, 1].copy(), freq=a[:, 2].copy(), last_seen=last_seen, cached=cached,
    ), bad


def load_trace(path: str | Path, *, require_waypoints: bool = True) -> PhoneTrace:
    """Read one trace (``.txt`` or ``.txt.gz``; gzip is detected from the bytes)."""
    p = Path(path)
    try:
        raw, truncated = _read_bytes(p)
    except OSError as e:
        raise TraceFormatError(f"{p}: cannot read ({e.strerror or e})") from None
    text = raw.decode("utf-8", errors="replace")
    if "\r" in text:
        text = text.replace("\r", "")
    meta: dict[str, str] = {}
    rows: dict[str, list[list[str]]] = {k: [] for k in N_FIELDS}
    wifi_rows: list[list[str]] = []
    skipped: dict[str, int] = {}
    bad = 0
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    elif truncated and lines:
        lines.pop()  # the partial last line of a truncated stream: not trusted
        bad += 1
    # The hot loop: one split per line and one dict look-up; rows keep their type field (dropped
    # after the array conversion), so the common line costs no slicing.
    # The type field is overwritten by "0" so the whole row converts to float in one call.
    fast: dict[str, tuple[int, list[list[str]]]] = {t: (n, rows[t]) for t, n in N_FIELDS.items()}
    for line in lines:
        parts = line.split("\t")
        n = len(parts)
        if n > 1:
            typ = parts[1]
            hit = fast.get(typ)
            if hit is not None and n == hit[0]:
                parts[1] = "0"
                hit[1].append(parts)
                continue
            if typ == WIFI and n == WIFI_MIN_FIELDS:
                wifi_rows.append(parts)
                continue
        if not line or line[0] == "#":
            if line:
                _parse_header(line, meta)
            continue
        if n < 2:
            if line.strip():
                bad += 1
            continue
        typ = parts[1]
        if typ == WIFI and n > WIFI_MIN_FIELDS:
            # an SSID holding tabs: the first two and the last four fields are fixed
            wifi_rows.append(parts[:3] + parts[-4:])
        elif typ in N_FIELDS or typ == WIFI:
            bad += 1  # known type, wrong field count
        elif typ.startswith("TYPE_"):
            skipped[typ] = skipped.get(typ, 0) + 1
        else:
            bad += 1
    if truncated:
        meta["_truncated"] = "gzip stream ends early; read up to there"

    arrays: dict[str, F64] = {}
    for typ, r in rows.items():
        width = N_FIELDS[typ] - 1
        arrays[typ], nb = _to_array(r, width)
        bad += nb
    wifi, nb = _wifi(wifi_rows)
    bad += nb

    what = "truncated .gz, " if truncated else ""
    if not any(line.strip() for line in lines):  # short-circuits at the first real line
        raise TraceFormatError(f"{p}: {what}empty trace (no lines)")
    wp = arrays[WAYPOINT]
    n_sensor = sum(len(arrays[k]) for k in (*SENSOR3, *SENSOR6))
    if require_waypoints and len(wp) == 0:
        raise TraceFormatError(f"{p}: {what}no waypoints (no valid TYPE_WAYPOINT line; {bad} bad lines)")
    if n_sensor == 0 and len(wifi.t) == 0:
        raise TraceFormatError(f"{p}: {what}no sensor or WiFi lines ({bad} bad lines)")

    brand, model = meta.get("Brand"), meta.get("Model")
    phone = " ".join(x for x in (brand, model) if x) or None
    return PhoneTrace(
        path=str(p),
        site=meta.get("SiteID"),
        floor=meta.get("FloorName"),
        phone=phone,
        android=meta.get("AndroidName"),
        meta=meta,
        waypoints=wp,
        accel=arrays["TYPE_ACCELEROMETER"],
        gyro=arrays["TYPE_GYROSCOPE"],
        magnet=arrays["TYPE_MAGNETIC_FIELD"],
        rotvec=arrays["TYPE_ROTATION_VECTOR"],
        accel_uncal=arrays["TYPE_ACCELEROMETER_UNCALIBRATED"],
        gyro_uncal=arrays["TYPE_GYROSCOPE_UNCALIBRATED"],
        magnet_uncal=arrays["TYPE_MAGNETIC_FIELD_UNCALIBRATED"],
        wifi=wifi,
        bad_lines=bad,
        skipped=skipped,
    )
