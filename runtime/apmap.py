"""A calibrated AP map: where each BSSID is and how its signal falls off (numpy + stdlib).

    amap = APMap.load("apmap.json")          # written by ``deeplocnet calibrate``
    i = amap.index("aa:bb:cc:dd:ee:ff")      # KeyError if the BSSID is not in the map
    z = amap.vector({"aa:bb:cc:dd:ee:ff": -61.0, "unknown": -70.0})   # (M,) dBm, NaN = not heard
    good = amap.select(amap.usable)          # only the APs whose fit passed its checks
    mu = amap.predict_dbm(xy)                # (P, M) expected dBm at (P, 2) positions

The model, per AP ``j`` at ``positions[j]`` (metres, the floor's frame):

    rssi = ref_dbm[j] - 10 * exponent[j] * log10(max(d, min_distance_m))

with ``d`` the planar distance from the phone to the AP (no height term: a
floor of a building, phone and AP heights folded into ``ref_dbm``) and
residuals ``~ residual_std_db[j]``. The file format (JSON, schema 1) is in
docs/FORMATS.md; :meth:`APMap.load` refuses a malformed file with a
``ValueError`` naming the file, the field and the bad value.

Readings in :meth:`vector` keep the WiFi chip's convention used by the
filters: NaN is "not heard"; BSSIDs absent from the map are ignored (counted
in the returned vector's caller through :meth:`vector_count`, if wanted).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

SCHEMA = 1
KIND = "deeplocnet-apmap"
# the quality flags a calibration may set; "ok" is the only usable one. Declared once here.
QUALITY_FLAGS = ("ok", "few_readings", "edge", "exponent", "poor_fit")


def normalise_bssid(bssid: str) -> str:
    """The map's key for a BSSID: stripped, lower case."""
    return bssid.strip().lower()


class APMap:
    """Per-AP positions and log-distance parameters, indexed by BSSID.

    Parameters
    ----------
    bssids : M distinct strings (stored lower case).
    positions : ``(M, 2)`` metres in the floor's frame.
    ref_dbm : ``(M,)`` level at ``min_distance_m`` (1 m by default), dBm.
    exponent : ``(M,)`` path-loss exponent (> 0).
    residual_std_db : ``(M,)`` > 0, the fit's robust residual std.
    count : ``(M,)`` readings the fit used (>= 0).
    quality : M flags out of :data:`QUALITY_FLAGS` ("ok" = usable).
    freq_mhz : ``(M,)`` median channel frequency, 0 where unknown.
    floor : the floor's id (free text, e.g. "site1/F1").
    frame : a sentence saying what the coordinates mean.
    min_distance_m : the distance clamp in the model (> 0).
    meta : provenance (how it was fitted); kept as given, JSON-serialisable.
    """

    def __init__(
        self, *, bssids: Sequence[str], positions: ArrayLike, ref_dbm: ArrayLike, exponent: ArrayLike,
        residual_std_db: ArrayLike, count: ArrayLike, quality: Sequence[str],
        freq_mhz: ArrayLike | None = None, floor: str = "", frame: str = "",
        min_distance_m: float = 1.0, meta: Mapping[str, Any] | None = None,
    ) -> None:
        keys = [normalise_bssid(str(b)) for b in bssids]
        m = len(keys)
        if len(set(keys)) != m:
            dup = next(k for k in keys if keys.count(k) > 1)
            raise ValueError(f"bssids holds {dup!r} more than once")
        self.bssids: list[str] = keys
        self.positions = _array("positions", positions, (m, 2))
        self.ref_dbm = _array("ref_dbm", ref_dbm, (m,))
        self.exponent = _array("exponent", exponent, (m,))
        if np.any(self.exponent <= 0):
            raise ValueError(f"exponent == {float(self.exponent[self.exponent <= 0][0])!r}, must be > 0")
        self.residual_std_db = _array("residual_std_db", residual_std_db, (m,))
        if np.any(self.residual_std_db <= 0):
            bad = float(self.residual_std_db[self.residual_std_db <= 0][0])
            raise ValueError(f"residual_std_db == {bad!r}, must be > 0")
        cnt = _array("count", count, (m,))
        if np.any(cnt < 0) or np.any(cnt != np.round(cnt)):
            bad = cnt[(cnt < 0) | (cnt != np.round(cnt))][0]
            raise ValueError(f"count == {bad!r}, must be integers >= 0")
        self.count: NDArray[np.int64] = cnt.astype(np.int64)
        q = [str(v) for v in quality]
        if len(q) != m:
            raise ValueError(f"quality has {len(q)} entries, must be {m} (one per BSSID)")
        for v in q:
            if v not in QUALITY_FLAGS:
                raise ValueError(f"quality == {v!r}, must be one of {', '.join(QUALITY_FLAGS)}")
        self.quality: list[str] = q
        self.freq_mhz = (np.zeros(m) if freq_mhz is None else _array("freq_mhz", freq_mhz, (m,)))
        if not isinstance(floor, str) or not isinstance(frame, str):
            raise ValueError(f"floor == {floor!r} / frame == {frame!r}, must be strings")
        self.floor = floor
        self.frame = frame
        md = float(min_distance_m)
        if not math.isfinite(md) or md <= 0:
            raise ValueError(f"min_distance_m == {min_distance_m!r}, must be finite and > 0")
        self.min_distance_m = md
        self.meta: dict[str, Any] = dict(meta or {})
        self._index: dict[str, int] = {b: i for i, b in enumerate(keys)}

    # -- lookup ---------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.bssids)

    def __contains__(self, bssid: object) -> bool:
        return isinstance(bssid, str) and normalise_bssid(bssid) in self._index

    @property
    def n_aps(self) -> int:
        return len(self.bssids)

    @property
    def usable(self) -> NDArray[np.bool_]:
        """``(M,)`` True where the quality flag is "ok"."""
        return np.array([q == "ok" for q in self.quality], dtype=bool)

    def index(self, bssid: str) -> int:
        """The row of ``bssid`` (any case); ``KeyError`` naming it if the map lacks it."""
        try:
            return self._index[normalise_bssid(bssid)]
        except KeyError:
            raise KeyError(f"bssid {bssid!r} is not in the AP map ({self.n_aps} BSSIDs)") from None

    def vector(self, readings: Mapping[str, float],
               out: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """``{bssid: dBm}`` as an ``(M,)`` float64 vector, NaN = not heard.

        BSSIDs the map lacks are ignored. ``out`` (``(M,)`` float64) is filled
        in place and returned, so a caller can keep one buffer per stream.
        """
        if out is None:
            out = np.empty(self.n_aps)
        elif out.shape != (self.n_aps,) or out.dtype != np.float64:
            raise ValueError(
                f"out has shape {out.shape} / dtype {out.dtype}, must be ({self.n_aps},) float64")
        out.fill(np.nan)
        idx = self._index
        for b, v in readings.items():
            i = idx.get(normalise_bssid(b))
            if i is not None:
                out[i] = float(v)
        return out

    def vector_count(self, readings: Mapping[str, float]) -> int:
        """How many of ``readings`` the map knows (the rest :meth:`vector` ignores)."""
        idx = self._index
        return sum(1 for b in readings if normalise_bssid(b) in idx)

    def indices(self, bssids: Sequence[str]) -> NDArray[np.intp]:
        """Rows of ``bssids``, -1 where the map lacks one (vectorised lookups for readers)."""
        idx = self._index
        return np.array([idx.get(normalise_bssid(b), -1) for b in bssids], dtype=np.intp)

    # -- model ----------------------------------------------------------------
    def predict_dbm(self, xy: ArrayLike) -> NDArray[np.float64]:
        """Expected RSSI ``(P, M)`` at ``(P, 2)`` positions (or ``(M,)`` for one ``(2,)``)."""
        p = np.asarray(xy, dtype=np.float64)
        one = p.ndim == 1
        p2 = p.reshape(1, 2) if one else p
        if p2.ndim != 2 or p2.shape[1] != 2:
            raise ValueError(f"xy has shape {p.shape}, must be (2,) or (P, 2)")
        d = np.hypot(p2[:, None, 0] - self.positions[None, :, 0], p2[:, None, 1] - self.positions[None, :, 1])
        np.maximum(d, self.min_distance_m, out=d)
        mu: NDArray[np.float64] = self.ref_dbm - 10.0 * self.exponent * np.log10(d / self.min_distance_m)
        return mu[0] if one else mu

    def select(self, mask: ArrayLike) -> APMap:
        """A new map holding the rows where ``mask`` ((M,) bool) is True."""
        mk = np.asarray(mask, dtype=bool)
        if mk.shape != (self.n_aps,):
            raise ValueError(f"mask has shape {mk.shape}, must be ({self.n_aps},)")
        rows = np.flatnonzero(mk)
        return APMap(
            bssids=[self.bssids[i] for i in rows], positions=self.positions[rows], ref_dbm=self.ref_dbm[rows],
            exponent=self.exponent[rows], residual_std_db=self.residual_std_db[rows], count=self.count[rows],
            quality=[self.quality[i] for i in rows], freq_mhz=self.freq_mhz[rows], floor=self.floor,
            frame=self.frame, min_distance_m=self.min_distance_m, meta=self.meta,
        )

    # -- files ----------------------------------------------------------------
    def to_json(self) -> dict[str, Any]:
        """The file's JSON object (docs/FORMATS.md, "AP map")."""
        return {
            "schema": SCHEMA, "kind": KIND, "floor": self.floor, "frame": self.frame, "units": "m, dBm, MHz",
            "model": "rssi = ref_dbm - 10 * exponent * log10(max(d, min_distance_m) / min_distance_m)",
            "min_distance_m": self.min_distance_m,
            "bssids": list(self.bssids),
            "positions": [[float(x), float(y)] for x, y in self.positions],
            "ref_dbm": [round(float(v), 4) for v in self.ref_dbm],
            "exponent": [round(float(v), 5) for v in self.exponent],
            "residual_std_db": [round(float(v), 4) for v in self.residual_std_db],
            "count": [int(v) for v in self.count],
            "quality": list(self.quality),
            "freq_mhz": [float(v) for v in self.freq_mhz],
            "meta": self.meta,
        }

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the JSON file (compact: one AP per array entry, no indentation of the arrays)."""
        text = json.dumps(self.to_json(), allow_nan=False, separators=(",", ":"))
        with open(path, "w", encoding="utf-8") as f:
            f.write(text + "\n")

    @classmethod
    def from_json(cls, obj: Any, source: str = "<object>") -> APMap:
        """Build from the parsed JSON object; ``ValueError`` naming ``source`` and the field."""
        if not isinstance(obj, dict):
            raise ValueError(f"{source}: not a JSON object (an AP map is {{\"schema\": {SCHEMA}, ...}})")
        schema = obj.get("schema")
        if schema != SCHEMA:
            raise ValueError(f"{source}: field 'schema' == {schema!r}, must be {SCHEMA}")
        if obj.get("kind", KIND) != KIND:
            raise ValueError(f"{source}: field 'kind' == {obj.get('kind')!r}, must be {KIND!r}")
        for key in ("bssids", "positions", "ref_dbm", "exponent", "residual_std_db", "count", "quality"):
            if key not in obj:
                raise ValueError(f"{source}: field {key!r} is missing")
        bssids = obj["bssids"]
        if not isinstance(bssids, list) or not all(isinstance(b, str) for b in bssids):
            raise ValueError(f"{source}: field 'bssids' must be a list of strings")
        m = len(bssids)
        arrays: dict[str, NDArray[np.float64]] = {}
        for key, shape in (("positions", (m, 2)), ("ref_dbm", (m,)), ("exponent", (m,)),
                           ("residual_std_db", (m,)), ("count", (m,)), ("freq_mhz", (m,))):
            if key == "freq_mhz" and key not in obj:
                continue
            try:
                arrays[key] = _array(key, obj[key], shape)
            except ValueError as exc:
                raise ValueError(f"{source}: field {exc}") from None
        quality = obj["quality"]
        if not isinstance(quality, list):
            raise ValueError(f"{source}: field 'quality' must be a list of strings")
        meta = obj.get("meta", {})
        if not isinstance(meta, dict):
            raise ValueError(f"{source}: field 'meta' == {meta!r}, must be an object")
        try:
            return cls(
                bssids=bssids, positions=arrays["positions"], ref_dbm=arrays["ref_dbm"],
                exponent=arrays["exponent"], residual_std_db=arrays["residual_std_db"], count=arrays["count"],
                quality=quality, freq_mhz=arrays.get("freq_mhz"), floor=obj.get("floor", ""),
                frame=obj.get("frame", ""), min_distance_m=obj.get("min_distance_m", 1.0), meta=meta,
            )
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{source}: field {exc}") from None

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> APMap:
        """Read an AP map file. Missing file: ``FileNotFoundError``; malformed: ``ValueError``."""
        p = os.fspath(path)
        if not os.path.exists(p):
            raise FileNotFoundError(f"{p}: no such file (an AP map, written by 'deeplocnet calibrate')")
        try:
            with open(p, encoding="utf-8") as f:
                obj = json.load(f, parse_constant=_refuse_constant)
        except UnicodeDecodeError:
            raise ValueError(f"{p}: not UTF-8 text (an AP map is a JSON file)") from None
        except json.JSONDecodeError as exc:
            raise ValueError(
                f"{p}: not valid JSON ({exc.msg} at line {exc.lineno} column {exc.colno})") from None
        except _ConstantError as exc:
            raise ValueError(f"{p}: holds {exc} (NaN/Infinity are not allowed in an AP map)") from None
        return cls.from_json(obj, p)


class _ConstantError(ValueError):
    pass


def _refuse_constant(name: str) -> float:
    raise _ConstantError(name)


def _array(name: str, value: Any, shape: tuple[int, ...]) -> NDArray[np.float64]:
    """``value`` as a finite float64 array of ``shape``; ValueError naming ``name`` otherwise."""
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name!r} == {_short(value)}, must be numbers of shape {shape}") from None
    if a.shape != shape:
        raise ValueError(f"{name!r} has shape {a.shape}, must be {shape}")
    if not np.all(np.isfinite(a)):
        bad = a[~np.isfinite(a)].ravel()[0]
        raise ValueError(f"{name!r} holds {float(bad)!r} at row {int(np.argwhere(~np.isfinite(a))[0][0])}, "
                         "must be finite")
    return a


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."
