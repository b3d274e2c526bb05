"""Labelled (de, dr, LOS) pairs: the one in-memory form the trainer reads.

    pairs = load_pairs("data.npz")                        # our simulator's output
    pairs = load_pairs("trainS.csv", fmt="deeplocnet-csv")  # the authors' file
    pairs.de, pairs.dr, pairs.los                          # (n,) arrays

Fields (n pairs): ``de`` true distance AP-receiver, ``dr`` distance implied
by the RSSI, ``rssi_dbm``, ``los`` (bool, True = LOS), ``layout`` (str per
pair), ``rx`` and ``ap`` (n, 3) positions (NaN where the source has none),
``ap_index``. ``units`` says what ``de``/``dr`` are measured in: "m" for our
data, "deeplocnet-map-units" for the authors' file (their map units with their
own RSSI-to-distance formula; kept as they are so the paper's experiment can
be repeated like for like).

Files load without pickle: strings are stored as unicode arrays.
"""

from __future__ import annotations

import csv
import hashlib
import os
import zipfile
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from deeplocnet.partials import discard, partial_name

FORMATS = ("auto", "npz", "deeplocnet-csv")
_NPZ_FIELDS = ("rx", "ap", "ap_index", "de", "dr", "rssi_dbm", "los", "layout")
_CSV_COLUMNS = ["label", "rssi", "euclid", "rssival"]


@dataclass
class LabelledPairs:
    de: NDArray[np.float64]
    dr: NDArray[np.float64]
    los: NDArray[np.bool_]
    rssi_dbm: NDArray[np.float64]
    layout: NDArray[np.str_]
    rx: NDArray[np.float64]
    ap: NDArray[np.float64]
    ap_index: NDArray[np.int64]
    units: str = "m"
    source: str = ""
    extra: dict[str, str] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.de.shape[0])

    def subset(self, index: NDArray[np.int64] | NDArray[np.bool_]) -> LabelledPairs:
        """The pairs at ``index`` (a mask or integer indices), as a new object."""
        return LabelledPairs(
            de=self.de[index], dr=self.dr[index], los=self.los[index],
            rssi_dbm=self.rssi_dbm[index], layout=self.layout[index], rx=self.rx[index],
            ap=self.ap[index], ap_index=self.ap_index[index], units=self.units,
            source=self.source, extra=dict(self.extra),
        )

    def layout_mask(self, names: list[str], what: str = "layouts") -> NDArray[np.bool_]:
        """True for pairs from the named layouts; ``ValueError`` naming any not in the data."""
        present = set(self.layout.tolist())
        unknown = [n for n in names if n not in present]
        if unknown:
            raise ValueError(f"{what} {unknown} not in the data (has {sorted(present)})")
        return np.isin(self.layout, names)

    def fingerprint(self) -> str:
        """SHA-256 over de, dr and los: identifies the training data in checkpoints."""
        h = hashlib.sha256()
        for a in (self.de, self.dr, self.los):
            h.update(np.ascontiguousarray(a).tobytes())
        return h.hexdigest()

    def describe(self) -> str:
        names = sorted(set(self.layout.tolist()))
        share = float(self.los.mean()) if len(self) else float("nan")
        return (f"{len(self)} pairs from {self.source or '?'} ({', '.join(names[:8])}"
                f"{', ...' if len(names) > 8 else ''}), LOS share {share:.3f}, units {self.units}")


def save_pairs(path: str | os.PathLike[str], pairs: LabelledPairs) -> None:
    """Write ``pairs`` as an uncompressed ``.npz`` (written to a temp file, then renamed).

    The temp file (``.<name>.<pid>.<random>.tmp.npz`` beside ``path``) is removed on an
    error, on a failed rename and on SIGTERM/SIGHUP; a killed run's is removed by the next
    write of the same name (deeplocnet/partials.py).
    """
    path = os.fspath(path)
    tmp = partial_name(path, ".tmp.npz")
    try:
        np.savez(
            tmp, rx=pairs.rx, ap=pairs.ap, ap_index=pairs.ap_index, de=pairs.de, dr=pairs.dr,
            rssi_dbm=pairs.rssi_dbm, los=pairs.los, layout=pairs.layout.astype(np.str_),
            units=np.str_(pairs.units),
        )
        os.replace(tmp, path)
    finally:
        discard(tmp)


def load_pairs(path: str | os.PathLike[str], fmt: str = "auto") -> LabelledPairs:
    """Read a dataset; ``fmt`` is "npz", "deeplocnet-csv" or "auto" (by extension).

    Raises ``ValueError`` naming the file and the problem for anything malformed.
    """
    path = os.fspath(path)
    if fmt not in FORMATS:
        raise ValueError(f"{path}: format == {fmt!r}, must be one of {', '.join(FORMATS)}")
    if not os.path.exists(path):
        raise ValueError(f"{path}: no such file")
    if fmt == "auto":
        fmt = "deeplocnet-csv" if path.lower().endswith(".csv") else "npz"
    return _load_csv(path) if fmt == "deeplocnet-csv" else _load_npz(path)


def _load_npz(path: str) -> LabelledPairs:
    try:
        with np.load(path, allow_pickle=False) as z:
            missing = [k for k in _NPZ_FIELDS if k not in z.files]
            if missing:
                raise ValueError(f"{path}: not a deeplocnet dataset, missing {', '.join(missing)}")
            arrays = {k: z[k] for k in _NPZ_FIELDS}
            units = str(z["units"]) if "units" in z.files else "m"
    except (zipfile.BadZipFile, EOFError, OSError) as exc:
        raise ValueError(f"{path}: not a readable .npz file ({exc})") from None
    except ValueError as exc:
        if str(exc).startswith(path):
            raise
        raise ValueError(f"{path}: unreadable array ({exc})") from None
    n = arrays["de"].shape[0]
    for k, a in arrays.items():
        if a.shape[:1] != (n,):
            raise ValueError(f"{path}: field {k} has {a.shape[0] if a.ndim else 0} rows, de has {n}")
    for k in ("de", "dr"):
        if not np.all(np.isfinite(arrays[k])) or np.any(arrays[k] < 0):
            raise ValueError(f"{path}: field {k} holds negative or non-finite values")
    return LabelledPairs(
        de=arrays["de"].astype(np.float64), dr=arrays["dr"].astype(np.float64),
        los=arrays["los"].astype(bool), rssi_dbm=arrays["rssi_dbm"].astype(np.float64),
        layout=arrays["layout"].astype(np.str_), rx=arrays["rx"].astype(np.float64),
        ap=arrays["ap"].astype(np.float64), ap_index=arrays["ap_index"].astype(np.int64),
        units=units, source=os.path.basename(path),
    )


def _load_csv(path: str) -> LabelledPairs:
    """The authors' ``trainS.csv``: label (1 = NLOS), rssi (-> dr), euclid (-> de), rssival."""
    with open(path, newline="") as f:
        first = f.readline()
        f.seek(0)
        has_header = first.strip().split(",")[0].strip().lower() == "label"
        reader = csv.reader(f)
        if has_header:
            header = [h.strip() for h in next(reader)]
            if header != _CSV_COLUMNS:
                raise ValueError(f"{path}: header {header}, expected {_CSV_COLUMNS}")
        rows = []
        for lineno, row in enumerate(reader, start=2 if has_header else 1):
            if not row:
                continue
            if len(row) != 4:
                raise ValueError(f"{path}: line {lineno} has {len(row)} fields, expected 4")
            try:
                vals = [float(v) for v in row]
            except ValueError:
                raise ValueError(f"{path}: line {lineno}: non-numeric value in {row}") from None
            if vals[0] not in (0.0, 1.0):
                raise ValueError(f"{path}: line {lineno}: label == {row[0]!r}, must be 0 or 1")
            rows.append(vals)
    if not rows:
        raise ValueError(f"{path}: no data rows")
    a = np.asarray(rows, dtype=np.float64)
    n = a.shape[0]
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{path}: non-finite values")
    nan3 = np.full((n, 3), np.nan)
    return LabelledPairs(
        de=a[:, 2].copy(), dr=a[:, 1].copy(), los=a[:, 0] == 0.0, rssi_dbm=a[:, 3].copy(),
        layout=np.full(n, "deeplocnet-authors"), rx=nan3, ap=nan3.copy(),
        ap_index=np.full(n, -1, dtype=np.int64), units="deeplocnet-map-units",
        source=os.path.basename(path),
    )


def deduplicate(pairs: LabelledPairs) -> LabelledPairs:
    """Drop exact duplicate (de, dr, rssi_dbm, los) rows, keeping first occurrences in order."""
    key = np.stack([pairs.de, pairs.dr, pairs.rssi_dbm, pairs.los.astype(np.float64)], axis=1)
    _, first = np.unique(key, axis=0, return_index=True)
    return pairs.subset(np.sort(first))
