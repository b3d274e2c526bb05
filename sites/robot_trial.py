"""The recorded robot trial format (the NAME building run): aps.csv, wifi.csv, odom.csv, ground truth.

    trial = load_trial("aps.csv", "trial1/wifi.csv", "trial1/odom.csv", "trial1/ground_truth.csv")
    trial.rssi                 # (T, M) dBm, NaN = not heard, columns in aps.csv order
    fresh = fresh_readings(trial.rssi)

Formats (docs/FORMATS.md, ../shared/data/README.md): ``aps.csv`` has ``column, name,
bssid, x_m, y_m, z_m`` (``column`` = column in ``wifi.csv``); ``wifi.csv`` one
row per waypoint, dBm, 0 = not heard; ``odom.csv`` / ``ground_truth.csv``
x, y, z per row. The three frames differ.

Stale readings: a phone's or robot's scan list repeats cached entries. A reading
equal to that AP's previous reading is not a new measurement (``fresh_readings``).
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["Trial", "fresh_readings", "load_trial", "new_scan_rows"]


@dataclass
class Trial:
    """One recorded run: AP table, RSSI (NaN = not heard), odometry, ground truth."""

    ap_names: list[str]
    bssids: list[str]
    ap_pos: NDArray[np.float64]              # (M, 3) metres, AP frame
    rssi: NDArray[np.float64]                # (T, M) dBm, NaN = not heard
    odom: NDArray[np.float64]                # (T, 3) odometry frame
    ground_truth: NDArray[np.float64] | None  # (T, 3) map frame, or None


def _read_rows(path: str | os.PathLike[str], width: int | None, what: str) -> NDArray[np.float64]:
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise OSError(f"{what} file {path!r} does not exist")
    rows: list[list[float]] = []
    # utf-8-sig: a spreadsheet's byte-order mark is not part of the first cell
    with open(path, newline="", encoding="utf-8-sig") as fh:
        for n, raw in enumerate(csv.reader(fh), start=1):
            cells = [c.strip() for c in raw]
            while cells and cells[-1] == "":      # trailing commas only
                cells.pop()
            if not cells:
                continue
            if "" in cells:    # an empty middle cell would shift the columns after it
                raise ValueError(f"{path}:{n}: empty cell in column {cells.index('') + 1} of "
                                 f"{what} row {raw!r}")
            try:
                rows.append([float(c) for c in cells])
            except ValueError:
                raise ValueError(f"{path}:{n}: non-numeric cell in {what} row {raw!r}") from None
            if width is not None and len(cells) != width:
                raise ValueError(f"{path}:{n}: {what} row has {len(cells)} columns, expected {width}")
    if not rows:
        raise ValueError(f"{path}: no rows in the {what} file")
    return np.asarray(rows, dtype=np.float64)


def _read_aps(path: str | os.PathLike[str]) -> tuple[list[str], list[str], NDArray[np.float64]]:
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise OSError(f"aps file {path!r} does not exist")
    with open(path, newline="", encoding="utf-8-sig") as fh:
        reader = csv.DictReader(fh)
        need = {"column", "bssid", "x_m", "y_m", "z_m"}
        if reader.fieldnames is None or not need <= set(reader.fieldnames):
            raise ValueError(f"{path}: header {reader.fieldnames!r} must include {sorted(need)}")
        table = list(reader)
    if not table:
        raise ValueError(f"{path}: no access points listed")
    try:
        cols = [int(r["column"]) for r in table]
        pos = np.array([[float(r["x_m"]), float(r["y_m"]), float(r["z_m"])] for r in table])
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{path}: bad column or position value ({exc})") from None
    if sorted(cols) != list(range(len(cols))):
        raise ValueError(f"{path}: 'column' values must be 0..{len(cols) - 1} once each, got {cols}")
    order = np.argsort(cols)
    names = [table[i].get("name", "") or "" for i in order]
    bssids = [table[i]["bssid"] for i in order]
    return names, bssids, pos[order]


def load_trial(
    aps_csv: str | os.PathLike[str], wifi_csv: str | os.PathLike[str],
    odom_csv: str | os.PathLike[str], ground_truth_csv: str | os.PathLike[str] | None = None,
) -> Trial:
    """Read the four files, check their shapes agree, map 0 dBm to NaN (not heard)."""
    names, bssids, pos = _read_aps(aps_csv)
    wifi = _read_rows(wifi_csv, len(names), "wifi")
    odom = _read_rows(odom_csv, None, "odometry")
    if odom.shape[1] not in (2, 3):
        raise ValueError(f"{odom_csv}: odometry rows must have 2 or 3 columns, got {odom.shape[1]}")
    if odom.shape[0] != wifi.shape[0]:
        raise ValueError(f"{odom_csv}: {odom.shape[0]} odometry rows but {wifi.shape[0]} wifi rows")
    odom3 = np.zeros((odom.shape[0], 3))
    odom3[:, : odom.shape[1]] = odom
    gt = None
    if ground_truth_csv is not None:
        g = _read_rows(ground_truth_csv, None, "ground truth")
        if g.shape[0] != wifi.shape[0] or g.shape[1] not in (2, 3):
            raise ValueError(f"{ground_truth_csv}: shape {g.shape}, expected ({wifi.shape[0]}, 2 or 3)")
        gt = np.zeros((g.shape[0], 3))
        gt[:, : g.shape[1]] = g
    if np.any(wifi > 0):
        raise ValueError(f"{wifi_csv}: positive RSSI values; dBm readings must be < 0 (0 = not heard)")
    rssi = np.where(wifi == 0.0, np.nan, wifi)
    return Trial(names, bssids, pos, rssi, odom3, gt)


def new_scan_rows(rssi: NDArray[np.float64]) -> NDArray[np.bool_]:
    """True where a row differs from the row before (NaN == NaN); row 0 is new if anything is heard."""
    heard = ~np.isnan(rssi)
    filled = np.where(heard, rssi, 0.0)
    new = np.ones(rssi.shape[0], dtype=bool)
    new[1:] = np.any((filled[1:] != filled[:-1]) | (heard[1:] != heard[:-1]), axis=1)
    return new & heard.any(axis=1)


def fresh_readings(rssi: NDArray[np.float64]) -> NDArray[np.bool_]:
    """True where an AP is heard with a value different from its previous reading.

    A phone's scan list carries cached entries: an AP whose dBm is exactly
    what it was at its last reading is taken as the old measurement, not a
    new one (half-dB readings rarely repeat by chance).
    """
    fresh = np.zeros(rssi.shape, dtype=bool)
    last = np.full(rssi.shape[1], np.nan)
    for i, row in enumerate(rssi):
        heard = ~np.isnan(row)
        fresh[i] = heard & ~(row == last)
        last = np.where(heard, row, last)
    return fresh
