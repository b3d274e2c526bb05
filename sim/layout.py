"""PyLayers floor plans (``.lay``) and access-point files (``.ini``) as numpy arrays.

    lay = load_layout("TA-Office.lay", "TA-Office.ini")
    lay.seg_xy        # (W, 2, 2) wall endpoints, metres
    lay.seg_z         # (W, 2)    wall z span (zmin, zmax)
    lay.is_opening    # (W,)      AIR / _AIR slabs: never block radio or walking
    lay.is_door       # (W,)      passable for walking (transition, DOOR slab, or a stack with an air part)
    lay.wall_loss_db(2462.0)      # (W,) dB per wall at a frequency (0 for openings)
    lay.ap_pos, lay.ap_tx_dbm, lay.ap_freq_mhz   # (K, 3), (K,), (K,)
    lay.bbox          # [[xmin, ymin], [xmax, ymax]] of the walls
    lay.levels        # (L, 2) floor and ceiling height of each storey
    shared_layouts()  # [(lay_path, ini_path), ...] pairs in ../shared/data/layouts

Slabs a layout names but does not define come from ``slabDB.ini`` and
materials from ``matDB.ini`` beside the ``.lay`` (or in ``db_dir``). Anything
malformed raises ``LayoutError`` (a ``ValueError``) whose message names the
file, the section, the key and the value.

What the shared files really hold, and how it is read:

* Storeys come from the union of the walls' z spans (11Dbibli has two); an
  ``[indoor]`` zfloor < zceil overrides a single storey (testair0 has
  zfloor == zceil, so its walls decide). Storeys taller than
  ``max_storey_m`` (TC2_METIS: 50 m facades of an urban scene) are cut to a
  street-level storey of that height.
* Floor plates lie between consecutive storeys and cover the whole plan.
* ``'transition': True`` segments (TA-Office's doors) keep their slab for
  radio but are passable for walking; ``doors_open=True`` makes every door an
  opening for radio too.
* ``name`` is the ``.lay`` stem, or ``LAY:INI`` when the AP file has another stem.
* APs listed with ``'on': False`` are dropped. When every AP lies far outside
  the plan and swapping x and y puts them all near it (defdiff,
  defsthdiff), the swap is applied and recorded in ``notes``.
"""

from __future__ import annotations

import ast
import configparser
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from deeplocnet.sim import materials as mat

__all__ = ["Layout", "LayoutError", "Slab", "load_layout", "shared_layouts", "default_layouts_dir"]


class LayoutError(ValueError):
    """A malformed layout or AP file; the message names file, section, key and value."""


@dataclass(frozen=True)
class Slab:
    name: str
    materials: tuple[str, ...]
    thicknesses_m: tuple[float, ...]
    color: str = "grey"


@dataclass
class Layout:
    """A floor plan with its access points; arrays are float64 unless stated."""

    name: str
    seg_xy: NDArray[np.float64]            # (W, 2, 2)
    seg_z: NDArray[np.float64]             # (W, 2)
    slab: NDArray[np.str_]                 # (W,)
    is_opening: NDArray[np.bool_]          # (W,)
    is_door: NDArray[np.bool_]             # (W,)
    seg_id: NDArray[np.int64]              # (W,) segment numbers from the file
    slabs: dict[str, Slab]
    material_props: dict[str, tuple[complex, float]]
    bbox: NDArray[np.float64]              # (2, 2)
    levels: NDArray[np.float64]            # (L, 2)
    ap_pos: NDArray[np.float64]            # (K, 3)
    ap_tx_dbm: NDArray[np.float64]         # (K,)
    ap_freq_mhz: NDArray[np.float64]       # (K,)
    ap_names: list[str]
    lay_path: str = ""
    ini_path: str = ""
    notes: list[str] = field(default_factory=list)
    slab_loss_override_db: dict[str, float] = field(default_factory=dict)

    @property
    def n_walls(self) -> int:
        return int(self.seg_xy.shape[0])

    @property
    def n_aps(self) -> int:
        return int(self.ap_pos.shape[0])

    @property
    def blocks(self) -> NDArray[np.bool_]:
        """(W,) walls that block radio (everything but openings)."""
        return ~self.is_opening

    @property
    def floor_plates(self) -> NDArray[np.float64]:
        """(L-1, 2) z spans of the floor plates between consecutive storeys."""
        if self.levels.shape[0] < 2:
            return np.zeros((0, 2))
        return np.stack([self.levels[:-1, 1], self.levels[1:, 0]], axis=1)

    @property
    def z_range(self) -> tuple[float, float]:
        return float(self.levels[0, 0]), float(self.levels[-1, 1])

    def slab_loss_db(self, slab: str, frequency_mhz: float | np.ndarray) -> np.ndarray:
        """Loss in dB of one wall of ``slab`` at ``frequency_mhz``."""
        if slab in self.slab_loss_override_db:
            return np.full_like(np.asarray(frequency_mhz, dtype=np.float64),
                                self.slab_loss_override_db[slab])
        s = self.slabs[slab]
        return mat.slab_loss_db(s.materials, s.thicknesses_m, frequency_mhz,
                                properties=self.material_props)

    def wall_loss_db(self, frequency_mhz: float | np.ndarray) -> NDArray[np.float64]:
        """Loss per wall in dB: (W,) for a scalar frequency, (K, W) for K frequencies.

        Openings have 0 dB.
        """
        f = np.asarray(frequency_mhz, dtype=np.float64)
        names = sorted(set(self.slab.tolist()))
        per_slab = {n: self.slab_loss_db(n, f) for n in names}
        out = np.zeros(f.shape + (self.n_walls,))
        for n, loss in per_slab.items():
            out[..., self.slab == n] = np.asarray(loss)[..., None]
        out[..., self.is_opening] = 0.0
        return out

    def floor_loss_db(self, n_floors: int | np.ndarray) -> np.ndarray:
        """COST 231 loss of ``n_floors`` floor plates (see ``materials.floor_loss_db``)."""
        return mat.floor_loss_db(n_floors)

    def describe(self) -> str:
        return (f"{self.name}: {self.n_walls} walls ({int(self.is_opening.sum())} openings, "
                f"{int(self.is_door.sum())} doors), {self.n_aps} APs, "
                f"{self.bbox[1, 0] - self.bbox[0, 0]:.1f} x {self.bbox[1, 1] - self.bbox[0, 1]:.1f} m, "
                f"{self.levels.shape[0]} storey(s)")


# ----------------------------------------------------------------------------- parsing

def _read_ini(path: str) -> configparser.ConfigParser:
    cp = configparser.ConfigParser(interpolation=None, strict=True, inline_comment_prefixes=None)
    cp.optionxform = str  # type: ignore[assignment,method-assign]  # keys are case-sensitive
    try:
        with open(path, encoding="utf-8-sig", errors="replace") as f:   # a BOM is no section
            cp.read_file(f, source=path)
    except configparser.DuplicateOptionError as e:
        raise LayoutError(f"{path}: [{e.section}] {e.option}: duplicate key (line {e.lineno})") from None
    except configparser.DuplicateSectionError as e:
        raise LayoutError(f"{path}: [{e.section}]: duplicate section (line {e.lineno})") from None
    except configparser.Error as e:
        first = str(e).strip().splitlines()[0]
        raise LayoutError(f"{path}: not a PyLayers INI file ({first})") from None
    return cp


def _literal(path: str, section: str, key: str, raw: str) -> Any:
    try:
        return ast.literal_eval(raw.strip())
    except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
        raise _bad(path, section, key, raw.strip(), "not a Python literal") from None


def _bad(path: str, section: str, key: str, value: Any, why: str) -> LayoutError:
    text = value if isinstance(value, str) else repr(value)
    if len(text) > 120:
        text = text[:117] + "..."
    return LayoutError(f"{path}: [{section}] {key} = {text}: {why}")


def _number(path: str, section: str, key: str, raw: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise _bad(path, section, key, raw, "must be a finite number")
    return float(v)


def _pair(path: str, section: str, key: str, raw: str, v: Any, what: str) -> tuple[float, float]:
    if not isinstance(v, tuple | list) or len(v) != 2:
        raise _bad(path, section, key, raw, f"{what} must be a pair of numbers")
    a, b = (_number(path, section, key, raw, x) for x in v)
    return a, b


def _parse_slab(path: str, key: str, raw: str, v: Any, section: str = "slabs") -> Slab:
    if not isinstance(v, dict):
        raise _bad(path, section, key, raw, "must be a dict with 'lmatname' and 'lthick'")
    names, thick = v.get("lmatname"), v.get("lthick")
    if not isinstance(names, list | tuple) or not names or not all(isinstance(n, str) for n in names):
        raise _bad(path, section, key, raw, "'lmatname' must be a non-empty list of material names")
    if not isinstance(thick, list | tuple) or len(thick) != len(names):
        raise _bad(path, section, key, raw, "'lthick' must list one thickness per material")
    th = tuple(_number(path, section, key, raw, t) for t in thick)
    if any(t < 0 for t in th):
        raise _bad(path, section, key, raw, "thicknesses must be >= 0")
    return Slab(key, tuple(names), th, str(v.get("color", "grey")))


def _slab_db(path: str) -> dict[str, Slab]:
    cp = _read_ini(path)
    out = {}
    for sec in cp.sections():
        s = cp[sec]
        names = _literal(path, sec, "lmatname", s.get("lmatname", "[]"))
        thick = _literal(path, sec, "lthick", s.get("lthick", "[]"))
        out[sec] = _parse_slab(path, sec, f"lmatname={names}, lthick={thick}",
                               {"lmatname": names, "lthick": thick, "color": s.get("color", "grey")},
                               section=sec)
    return out


def _material(path: str, section: str, key: str, raw: str, v: Any) -> tuple[complex, float]:
    if not isinstance(v, dict):
        raise _bad(path, section, key, raw, "must be a dict with 'epr' and 'sigma'")
    epr, sig = v.get("epr", 1.0), v.get("sigma", 0.0)
    if isinstance(epr, bool) or not isinstance(epr, int | float | complex):
        raise _bad(path, section, key, raw, "'epr' must be a number")
    if isinstance(sig, bool) or not isinstance(sig, int | float) or sig < 0:
        raise _bad(path, section, key, raw, "'sigma' must be a number >= 0")
    return complex(epr), float(sig)


def _mat_db(path: str) -> dict[str, tuple[complex, float]]:
    cp = _read_ini(path)
    out = {}
    for sec in cp.sections():
        s = cp[sec]
        v = {k: _literal(path, sec, k, s[k]) for k in ("epr", "sigma") if k in s}
        out[sec.upper()] = _material(path, sec, "epr/sigma", str(v), v)
    return out


def _storeys(
    seg_z: NDArray[np.float64], indoor: tuple[float, float] | None, max_storey_m: float
) -> NDArray[np.float64]:
    """Merge the walls' z spans into storeys (gaps over 5 cm separate storeys)."""
    spans = sorted((float(a), float(b)) for a, b in seg_z)
    merged: list[list[float]] = []
    for a, b in spans:
        if merged and a <= merged[-1][1] + 0.05:
            merged[-1][1] = max(merged[-1][1], b)
        else:
            merged.append([a, b])
    if len(merged) <= 1 and indoor is not None and indoor[1] > indoor[0]:
        merged = [[indoor[0], indoor[1]]]
    if not merged:
        merged = [[0.0, 3.0]]
    out = np.asarray(merged, dtype=np.float64)
    # A storey taller than max_storey_m is an outdoor scene: keep the street level.
    tall = out[:, 1] - out[:, 0] > max_storey_m
    out[tall, 1] = out[tall, 0] + max_storey_m
    return out


def load_layout(
    lay_path: str | os.PathLike[str],
    ini_path: str | os.PathLike[str] | None = None,
    *,
    db_dir: str | os.PathLike[str] | None = None,
    doors_open: bool = False,
    slab_loss_db: Mapping[str, float] | None = None,
    max_storey_m: float = 4.0,
    fix_swapped_aps: bool = True,
) -> Layout:
    """Parse ``lay_path`` (and the AP file ``ini_path``) into a ``Layout``.

    ``ini_path=None`` looks for ``NAME.ini`` beside the ``.lay``; without one
    the layout has no APs. ``slab_loss_db`` overrides the loss (dB, at every
    frequency) of named slabs. ``max_storey_m`` caps a storey's height.
    Steps: points, the file's own slabs and materials, segments (slabs not in
    the file from ``slabDB.ini``), the materials they use (``matDB.ini``, then
    the nominal table), doors, bounding box, storeys, then the APs.
    """
    lay = os.fspath(lay_path)
    if not os.path.isfile(lay):
        raise LayoutError(f"{lay}: no such layout file")
    if not max_storey_m > 0:
        raise ValueError(f"max_storey_m == {max_storey_m!r}, must be > 0")
    cp = _read_ini(lay)
    for sec in ("points", "segments"):
        if not cp.has_section(sec):
            raise LayoutError(f"{lay}: [{sec}]: missing section")
    notes: list[str] = []
    points = _read_points(lay, cp)
    # Slabs: the layout's own, then slabDB.ini; materials: own, then matDB.ini.
    dbd = os.fspath(db_dir) if db_dir is not None else os.path.dirname(os.path.abspath(lay))
    slabs, props = _own_slabs_and_materials(lay, cp)
    segs = _read_segments(lay, cp, points, slabs, dbd, notes)
    _add_used_materials(lay, slabs, segs.slab_names, props, dbd)
    seg_xy = np.asarray(segs.xy, dtype=np.float64).reshape(-1, 2, 2)
    seg_z = np.asarray(segs.z, dtype=np.float64).reshape(-1, 2)
    is_open, is_door = _openings_and_doors(seg_xy, segs.opening, segs.door, doors_open, notes)
    lay_obj = Layout(
        name=Path(lay).stem, seg_xy=seg_xy, seg_z=seg_z, slab=np.asarray(segs.slab_names, dtype=np.str_),
        is_opening=is_open, is_door=is_door, seg_id=np.asarray(segs.ids, dtype=np.int64),
        slabs=slabs, material_props=props, bbox=_bbox(seg_xy, points, notes),
        levels=_storeys(seg_z, _indoor(lay, cp, notes), max_storey_m),
        ap_pos=np.zeros((0, 3)), ap_tx_dbm=np.zeros(0), ap_freq_mhz=np.zeros(0), ap_names=[],
        lay_path=lay, notes=notes, slab_loss_override_db=dict(slab_loss_db or {}),
    )
    for s in lay_obj.slab_loss_override_db:
        if s not in slabs:
            raise ValueError(f"slab_loss_db names slab {s!r}, not used by {lay}")

    ini = os.fspath(ini_path) if ini_path is not None else os.path.splitext(lay)[0] + ".ini"
    if ini_path is not None or os.path.isfile(ini):
        _load_aps(lay_obj, ini, fix_swapped_aps)
    else:
        notes.append("no .ini: no access points")
    return lay_obj


def _read_points(lay: str, cp: configparser.ConfigParser) -> dict[int, tuple[float, float]]:
    """[points]: integer id -> (x, y)."""
    points: dict[int, tuple[float, float]] = {}
    for key, raw in cp["points"].items():
        try:
            pid = int(key)
        except ValueError:
            raise _bad(lay, "points", key, raw, "point ids must be integers") from None
        points[pid] = _pair(lay, "points", key, raw, _literal(lay, "points", key, raw), "a point")
    return points


def _own_slabs_and_materials(lay: str, cp: configparser.ConfigParser
                             ) -> tuple[dict[str, Slab], dict[str, tuple[complex, float]]]:
    """The layout's own [slabs] and [materials] (material names upper-cased)."""
    slabs: dict[str, Slab] = {}
    if cp.has_section("slabs"):
        for key, raw in cp["slabs"].items():
            slabs[key] = _parse_slab(lay, key, raw, _literal(lay, "slabs", key, raw))
    props: dict[str, tuple[complex, float]] = {}
    if cp.has_section("materials"):
        for key, raw in cp["materials"].items():
            props[key.upper()] = _material(lay, "materials", key, raw,
                                           _literal(lay, "materials", key, raw))
    return slabs, props


@dataclass
class _Segments:
    """The walls kept, in file order (zero-length segments dropped)."""

    xy: list[tuple[tuple[float, float], tuple[float, float]]] = field(default_factory=list)
    z: list[tuple[float, float]] = field(default_factory=list)
    slab_names: list[str] = field(default_factory=list)
    opening: list[bool] = field(default_factory=list)
    door: list[bool] = field(default_factory=list)
    ids: list[int] = field(default_factory=list)


def _read_segments(lay: str, cp: configparser.ConfigParser, points: dict[int, tuple[float, float]],
                   slabs: dict[str, Slab], dbd: str, notes: list[str]) -> _Segments:
    """[segments], each checked; a slab not in ``slabs`` is added from ``dbd``/slabDB.ini."""
    segs = _Segments()
    db_slabs: dict[str, Slab] | None = None
    for key, raw in cp["segments"].items():
        sid, sname, conn, zspan, v = _parse_segment(lay, key, raw, points)
        if sname not in slabs:
            if db_slabs is None:
                dbp = os.path.join(dbd, "slabDB.ini")
                db_slabs = _slab_db(dbp) if os.path.isfile(dbp) else {}
            if sname not in db_slabs:
                raise _bad(lay, "segments", key, raw,
                           f"slab {sname!r} is not in [slabs] nor in {os.path.join(dbd, 'slabDB.ini')}")
            slabs[sname] = db_slabs[sname]
        p, q = points[conn[0]], points[conn[1]]
        if p == q:
            notes.append(f"segment {key} has zero length; skipped")
            continue
        segs.xy.append((p, q))
        segs.z.append(zspan)
        segs.slab_names.append(sname)
        segs.opening.append(mat.is_opening(slabs[sname].materials))
        segs.door.append(bool(v.get("transition", False)) or "DOOR" in sname.upper())
        segs.ids.append(sid)
    return segs


def _parse_segment(lay: str, key: str, raw: str, points: dict[int, tuple[float, float]]
                   ) -> tuple[int, str, tuple[int, int], tuple[float, float], dict[str, Any]]:
    """One [segments] entry: (id, slab name, the two point ids, (zmin, zmax), the dict)."""
    v = _literal(lay, "segments", key, raw)
    if not isinstance(v, dict):
        raise _bad(lay, "segments", key, raw, "must be a dict with 'name', 'connect' and 'z'")
    try:
        sid = int(key)
    except ValueError:
        raise _bad(lay, "segments", key, raw, "segment ids must be integers") from None
    sname = v.get("name")
    if not isinstance(sname, str):
        raise _bad(lay, "segments", key, raw, "'name' (the slab) must be a string")
    conn = v.get("connect")
    if (not isinstance(conn, list | tuple) or len(conn) != 2
            or not all(isinstance(c, int) and not isinstance(c, bool) for c in conn)):
        raise _bad(lay, "segments", key, raw, "'connect' must be two point ids")
    for c in conn:
        if c not in points:
            raise _bad(lay, "segments", key, raw, f"'connect' names point {c}, not in [points]")
    if "z" not in v:
        raise _bad(lay, "segments", key, raw, "'z' (zmin, zmax) is missing")
    z0, z1 = _pair(lay, "segments", key, raw, v["z"], "'z'")
    if z1 < z0:
        raise _bad(lay, "segments", key, raw, f"'z' has zmax {z1} < zmin {z0}")
    return sid, sname, (conn[0], conn[1]), (z0, z1), v


def _add_used_materials(lay: str, slabs: dict[str, Slab], slab_names: list[str],
                        props: dict[str, tuple[complex, float]], dbd: str) -> None:
    """Materials the slabs use: own, then ``dbd``/matDB.ini, then the nominal table."""
    used = {m.upper() for s in set(slab_names) for m in slabs[s].materials}
    missing = sorted(m for m in used if m not in props and m not in mat.NOMINAL_LOSS_DB_2G4)
    if missing:
        dbp = os.path.join(dbd, "matDB.ini")
        db = _mat_db(dbp) if os.path.isfile(dbp) else {}
        for m in missing:
            if m not in db:
                raise LayoutError(f"{lay}: [materials] {m}: material used by a slab is not in "
                                  f"[materials] nor in {dbp}")
            props[m] = db[m]


def _openings_and_doors(seg_xy: NDArray[np.float64], opening: list[bool], door: list[bool],
                        doors_open: bool, notes: list[str]) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """(is_opening, is_door); a wall stacked with an opening on the same endpoints is a door
    with a gap (defstr); ``doors_open`` makes the doors openings for radio."""
    is_open = np.asarray(opening, dtype=bool)
    is_door = np.asarray(door, dtype=bool)
    if is_open.any():
        open_keys = {tuple(sorted(map(tuple, seg_xy[i].tolist()))) for i in np.flatnonzero(is_open)}
        for i in np.flatnonzero(~is_open):
            if tuple(sorted(map(tuple, seg_xy[i].tolist()))) in open_keys:
                is_door[i] = True
    if doors_open and is_door.any():
        is_open = is_open | is_door
        notes.append("doors_open: doors are openings for radio")
    return is_open, is_door


def _bbox(seg_xy: NDArray[np.float64], points: dict[int, tuple[float, float]], notes: list[str]
          ) -> NDArray[np.float64]:
    """[[xmin, ymin], [xmax, ymax]] of the walls (of the points when there are none)."""
    if seg_xy.shape[0]:
        flat = seg_xy.reshape(-1, 2)
        return np.stack([flat.min(axis=0), flat.max(axis=0)])
    pts = np.asarray(list(points.values()) or [(0.0, 0.0)], dtype=np.float64)
    notes.append("no walls")
    return np.stack([pts.min(axis=0), pts.max(axis=0)])


def _indoor(lay: str, cp: configparser.ConfigParser, notes: list[str]) -> tuple[float, float] | None:
    """[indoor] (zfloor, zceil) when both are given."""
    if not cp.has_section("indoor"):
        return None
    sec = cp["indoor"]
    try:
        zf, zc = float(sec.get("zfloor", "nan")), float(sec.get("zceil", "nan"))
    except ValueError:
        raise _bad(lay, "indoor", "zfloor/zceil", f"{sec.get('zfloor')}/{sec.get('zceil')}",
                   "must be numbers") from None
    if not (math.isfinite(zf) and math.isfinite(zc)):
        return None
    if zc <= zf:
        notes.append(f"[indoor] zceil {zc} <= zfloor {zf}; storeys taken from the walls")
    return zf, zc


def _load_aps(lay: Layout, ini: str, fix_swapped: bool) -> None:
    if not os.path.isfile(ini):
        raise LayoutError(f"{ini}: no such AP file")
    cp = _read_ini(ini)
    if cp.has_section("layout") and "filename" in cp["layout"]:
        named = cp["layout"]["filename"].strip().strip("'\"")
        if Path(named).stem != lay.name:
            lay.notes.append(f"{os.path.basename(ini)} names layout {named}, used with {lay.name}")
    if not cp.has_section("ap"):
        lay.notes.append("no [ap] section: no access points")
        return
    pos, tx, freq, names = [], [], [], []
    for key, raw in cp["ap"].items():
        v = _literal(ini, "ap", key, raw)
        if not isinstance(v, dict):
            raise _bad(ini, "ap", key, raw, "must be a dict with 'p', 'PtdBm', 'wstd' and 'chan'")
        if v.get("on", True) is False:
            continue
        p = v.get("p")
        if not isinstance(p, tuple | list) or len(p) not in (2, 3):
            raise _bad(ini, "ap", key, raw, "'p' must be (x, y, z) in metres")
        pp = [_number(ini, "ap", key, raw, c) for c in p]
        if len(pp) == 2:
            pp.append(float(lay.levels[0, 0]) + 1.2)
        ptx = _number(ini, "ap", key, raw, v.get("PtdBm", 0.0))
        chan = v.get("chan", [11])
        if isinstance(chan, list | tuple):
            if not chan:
                raise _bad(ini, "ap", key, raw, "'chan' is empty")
            chan = chan[0]
        if isinstance(chan, bool) or not isinstance(chan, int):
            raise _bad(ini, "ap", key, raw, "'chan' must be a channel number")
        wstd = v.get("wstd", "ieee80211b")
        if not isinstance(wstd, str):
            raise _bad(ini, "ap", key, raw, "'wstd' must be a standard name")
        try:
            f = mat.channel_frequency_mhz(wstd, chan)
        except ValueError as e:
            raise _bad(ini, "ap", key, raw, str(e)) from None
        pos.append(pp)
        tx.append(ptx)
        freq.append(f)
        names.append(str(v.get("name", f"AP{key}")))
    lay.ini_path = ini
    if Path(ini).stem != lay.name:   # one plan, several AP files: keep the names apart
        lay.name = f"{lay.name}:{Path(ini).stem}"
    if not pos:
        lay.notes.append("no APs switched on")
        return
    ap = np.asarray(pos, dtype=np.float64)
    if fix_swapped and lay.n_walls:
        margin = 10.0
        far = _outside(ap[:, :2], lay.bbox) > margin
        swapped = ap[:, [1, 0]]
        if far.all() and (_outside(swapped, lay.bbox) <= margin).all():
            ap[:, :2] = swapped
            lay.notes.append("APs' x and y swapped: the .ini gives them as (y, x)")
    lay.ap_pos, lay.ap_tx_dbm, lay.ap_freq_mhz, lay.ap_names = (
        ap, np.asarray(tx, dtype=np.float64), np.asarray(freq, dtype=np.float64), names)


def _outside(xy: NDArray[np.float64], bbox: NDArray[np.float64]) -> NDArray[np.float64]:
    """Distance (m) of each point outside the box (0 inside)."""
    d = np.maximum(np.maximum(bbox[0] - xy, xy - bbox[1]), 0.0)
    out: NDArray[np.float64] = np.hypot(d[:, 0], d[:, 1])
    return out


# ----------------------------------------------------------------------------- discovery

def default_layouts_dir() -> Path:
    """``$DEEPLOCNET_SHARED/data/layouts``, else ``../shared/data/layouts`` beside the repo."""
    env = os.environ.get("DEEPLOCNET_SHARED")
    base = Path(env) if env else Path(__file__).resolve().parents[2] / "shared"
    return base / "data" / "layouts"


def shared_layouts(directory: str | os.PathLike[str] | None = None) -> list[tuple[Path, Path]]:
    """(lay, ini) pairs in ``directory``: each ``.ini`` with the ``.lay`` its ``[layout]`` names.

    An ``.ini`` without ``[layout]`` pairs with the ``.lay`` of the same stem;
    ``slabDB.ini``/``matDB.ini``, ``.ini`` files naming a missing layout and
    ``.ini`` files whose ``filename`` is a path rather than a name in ``directory``
    (``../x.lay``, an absolute path: never followed out of it) are skipped.
    Sorted by layout name.
    """
    d = Path(directory) if directory is not None else default_layouts_dir()
    if not d.is_dir():
        raise OSError(f"{d}: no such layouts folder")
    pairs = []
    for ini in sorted(d.glob("*.ini")):
        if ini.name in ("slabDB.ini", "matDB.ini"):
            continue
        try:
            cp = _read_ini(str(ini))
        except LayoutError:
            continue
        if cp.has_section("layout") and "filename" in cp["layout"]:
            named = cp["layout"]["filename"].strip().strip("'\"")
            if Path(named).name != named or named in ("", ".", ".."):
                continue    # a path (../x.lay, /abs/x.lay, sub/x.lay): only DIR's own files are read
            lay = d / named
        else:
            lay = ini.with_suffix(".lay")
        if lay.is_file():
            pairs.append((lay, ini))
    return sorted(pairs, key=lambda p: (p[0].stem, p[1].name))
