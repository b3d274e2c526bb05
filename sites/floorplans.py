"""Floor plans to runtime :class:`~deeplocnet.runtime.FloorMap` rasters.

    fm = floor_map_from_ros("map/NAME.yaml")                       # ROS map_server YAML + PGM/PNG
    fm = floor_map_from_layout(load_layout("TA-Office.lay"), resolution=0.2)   # PyLayers walls
    fm = floor_map_from_geojson("ilc2020/site1/F1", resolution=0.2)           # GeoJSON floor
    floor = read_geojson_floor("ilc2020/site1/F1")                 # its polygons in metres (plots)
    img, extent = read_floor_image("ilc2020/site1/F1")             # plt.imshow(img, extent=extent)

Every reader raises :class:`MapFormatError` (a ``ValueError``) with a one-line message naming
the file and the field or value at fault: a missing, empty, truncated or non-image map file,
a zero-sized image, a YAML missing a key or with ``resolution <= 0``, a floor folder without
``floor_info.json``. Command lines print that line.

**ROS map_server** (``image``, ``resolution``, ``origin: [x, y, yaw]``, ``negate``,
``occupied_thresh``, ``free_thresh``; ``mode`` trinary or scale). The small YAML is parsed
here (``key: value`` lines, inline ``[a, b, c]`` lists, ``#`` comments): no PyYAML. The image
path is taken relative to the YAML's folder; when it does not exist (a map saved on another
machine, like ``name-building/map/NAME.yaml``'s ``/home/fetch/Desktop/NAME.pgm``), the file
of that basename beside the YAML is used instead. PGM (binary P5, 8 or 16 bit, and ASCII P2)
is read here in numpy; PNG through ``matplotlib.image`` (the ``sim`` extra). Colour images
are averaged over their colour channels and alpha is ignored, as map_server does. A pixel's
occupancy is ``p = (maxval - v) / maxval`` (``v / maxval`` with ``negate: 1``): occupied when
``p > occupied_thresh``, free when ``p < free_thresh``, unknown in between. The image's top row
is the map's last row (the ``FloorMap`` row index grows with y).

**PyLayers layouts**: the raster spans the layout's bounding box; every wall that is not an
opening (``AIR`` slabs) nor a door (``is_door``: transitions, DOOR slabs, stacks with an air
part) is drawn as the 4-connected chain of cells it passes through (so no diagonal leaks
between two cells touching at a corner). Multi-storey layouts: only the walls whose z span
contains ``height`` are drawn (default: the middle of the lowest storey), i.e. the walls a
particle walking at that height meets.

**GeoJSON floors** (ILC 2020, ``../shared/data/ilc2020/README.md``): ``floor_info.json`` gives
width and height in metres; the first feature is the floor outline, whose lon/lat bounding box
is mapped linearly onto ``[0, width] x [0, height]`` (x east, y north; at a mall's size the
equirectangular error is centimetres). Walkable = inside the outline minus inside every other
Polygon / MultiPolygon feature (shops and rooms), each filled even-odd (holes and several parts
handled) at the cell centres, then grown by ``margin_m``.

Shop doors, measured (``TYPE_WAYPOINT`` lines of every trace in ``path_data_files/``, exact
point-in-polygon tests against the GeoJSON polygons): site1/F1, 0 of 742 waypoints lie in a
shop and 0 outside the outline; site1/F2, 11 of 699 (1.6 %) lie in a shop, all of them at 3
tapped spots within 5 cm of the shop's edge, none outside the outline. The surveyors walk the
corridors; nobody enters a shop. So shops stay **occupied** (``shops="occupied"``, the
default: a particle cannot take a shortcut through a shop), and the walkable area is grown by
one cell (``margin_m`` defaults to the resolution), which makes taps on a shop's edge free:
rasterised at 0.2 m (cell centres), the waypoints in occupied cells are 0 of 742 on F1 with or
without the margin, and drop from 9 of 699 (1.3 %) to 0 on F2 (``tests/test_sites_floorplans.py``
holds F1 to that).
``shops="passable"`` makes the whole outline walkable.
"""

from __future__ import annotations

import json
import math
import os
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from deeplocnet.runtime.floormap import FloorMap
from deeplocnet.sim.layout import Layout

__all__ = [
    "MapFormatError", "GeoFloor", "SHOP_MODES", "ROS_KEYS", "floor_map_from_ros", "floor_map_from_layout",
    "floor_map_from_geojson", "read_geojson_floor", "read_floor_image", "read_ros_yaml", "read_pgm",
    "fill_polygons",
]

# what floor_map_from_geojson does with the shop polygons (see the module docstring)
SHOP_MODES = ("occupied", "passable")
# keys a ROS map_server YAML must hold (``mode`` is optional: trinary or scale)
ROS_KEYS = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh")
_ROS_MODES = ("trinary", "scale")


class MapFormatError(ValueError):
    """A floor-plan file that cannot be read; the one-line message names file and field."""


# ----------------------------------------------------------------------------- ROS map_server

def _yaml_scalar(raw: str) -> Any:
    s = raw.strip()
    if len(s) >= 2 and s[0] == s[-1] and s[0] in "'\"":
        return s[1:-1]
    try:
        return int(s)
    except ValueError:
        pass
    try:
        return float(s)
    except ValueError:
        return s


def _strip_comment(line: str) -> str:
    quote = ""
    for i, ch in enumerate(line):
        if quote:
            if ch == quote:
                quote = ""
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (i == 0 or line[i - 1] in " \t"):
            return line[:i]
    return line


def read_ros_yaml(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The ``key: value`` pairs of a map_server YAML (numbers, strings, inline lists)."""
    p = os.fspath(path)
    if not os.path.isfile(p):
        raise MapFormatError(f"{p}: no such file")
    try:
        with open(p, "rb") as fh:
            data = fh.read(1 << 20)
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise MapFormatError(f"{p}: not a map YAML file (not UTF-8 text)") from None
    except OSError as exc:
        raise MapFormatError(f"{p}: cannot be read ({exc.strerror})") from None
    out: dict[str, Any] = {}
    for no, line in enumerate(text.splitlines(), start=1):
        body = _strip_comment(line).strip()
        if not body or body == "---":
            continue
        key, sep, value = body.partition(":")
        key = key.strip().strip("'\"")
        if not sep or not key:
            raise MapFormatError(f"{p}: line {no}: {line.strip()[:60]!r} is not 'key: value'")
        value = value.strip()
        if value.startswith("["):
            if not value.endswith("]"):
                raise MapFormatError(f"{p}: {key} == {value[:60]!r}, an unclosed list")
            inner = value[1:-1].strip()
            out[key] = [_yaml_scalar(v) for v in inner.split(",")] if inner else []
        else:
            out[key] = _yaml_scalar(value)
    if not out:
        raise MapFormatError(f"{p}: empty, not a map YAML file")
    return out


def _number(path: str, key: str, v: Any, lo: float | None = None, hi: float | None = None,
            positive: bool = False) -> float:
    ok = not isinstance(v, bool) and isinstance(v, int | float) and math.isfinite(v)
    if ok and positive and v <= 0:
        ok = False
    if ok and lo is not None and v < lo:
        ok = False
    if ok and hi is not None and v > hi:
        ok = False
    if not ok:
        want = "a number > 0" if positive else (f"a number in [{lo:g}, {hi:g}]" if lo is not None
                                                 and hi is not None else "a finite number")
        raise MapFormatError(f"{path}: {key} == {v!r}, must be {want}")
    return float(v)


def read_pgm(path: str | os.PathLike[str]) -> tuple[NDArray[np.uint16], int]:
    """A PGM image (P5 8/16-bit or P2) as ``(rows, cols)`` uint16 values and its maxval.

    Row 0 is the image's top row, as stored.
    """
    p = os.fspath(path)
    return _parse_pgm(p, _read_bytes(p))


def _parse_pgm(p: str, data: bytes) -> tuple[NDArray[np.uint16], int]:
    if data[:2] not in (b"P5", b"P2"):
        raise MapFormatError(f"{p}: not a PGM image (starts with {data[:8]!r}, want P5 or P2)")
    magic = data[:2]
    fields: list[int] = []
    i, n = 2, len(data)
    names = ("width", "height", "maxval")
    while len(fields) < 3:
        while i < n and data[i:i + 1] in (b" ", b"\t", b"\n", b"\r", b"\v", b"\f"):
            i += 1
        if i < n and data[i:i + 1] == b"#":
            while i < n and data[i:i + 1] not in (b"\n", b"\r"):
                i += 1
            continue
        j = i
        while j < n and data[j:j + 1].isdigit():
            j += 1
        if j == i:
            what = "end of file" if i >= n else repr(data[i:i + 8])
            raise MapFormatError(f"{p}: PGM header {names[len(fields)]} missing (found {what}; truncated?)")
        fields.append(int(data[i:j]))
        i = j
    width, height, maxval = fields
    for name, v in (("width", width), ("height", height)):
        if v < 1:
            raise MapFormatError(f"{p}: {name} == {v}, must be >= 1 (zero-sized image)")
    if not 1 <= maxval <= 65535:
        raise MapFormatError(f"{p}: maxval == {maxval}, must be in [1, 65535]")
    count = width * height
    if magic == b"P5":
        i += 1                                   # exactly one whitespace byte ends the header
        size = 1 if maxval < 256 else 2
        raw = data[i:i + count * size]
        if len(raw) < count * size:
            raise MapFormatError(f"{p}: truncated: header says {width} x {height} x {size} byte(s), "
                                 f"{len(raw)} of {count * size} data bytes present")
        arr = np.frombuffer(raw, dtype=np.uint8 if size == 1 else ">u2").astype(np.uint16)
    else:
        tokens = []
        for line in data[i:].split(b"\n"):
            tokens.extend(line.split(b"#", 1)[0].split())
        if len(tokens) < count:
            raise MapFormatError(f"{p}: truncated: header says {width} x {height}, "
                                 f"{len(tokens)} of {count} values present")
        try:
            arr = np.array([int(t) for t in tokens[:count]], dtype=np.int64).astype(np.uint16)
        except ValueError:
            raise MapFormatError(f"{p}: P2 data holds a value that is not an integer") from None
    if int(arr.max()) > maxval:
        raise MapFormatError(f"{p}: a pixel value {int(arr.max())} exceeds maxval == {maxval}")
    return arr.reshape(height, width), maxval


def _read_bytes(p: str) -> bytes:
    if not os.path.isfile(p):
        raise MapFormatError(f"{p}: no such file")
    try:
        with open(p, "rb") as fh:
            data = fh.read()
    except OSError as exc:
        raise MapFormatError(f"{p}: cannot be read ({exc.strerror})") from None
    if not data:
        raise MapFormatError(f"{p}: empty file (0 bytes), not an image")
    return data


def _read_gray(p: str) -> NDArray[np.float64]:
    """Image values scaled to [0, 1] (0 = black), ``(rows, cols)``, top row first."""
    data = _read_bytes(p)
    if data[:2] in (b"P5", b"P2"):
        arr, maxval = _parse_pgm(p, data)
        return arr.astype(np.float64) / maxval
    if data[:8] == b"\x89PNG\r\n\x1a\n":
        import matplotlib.image as mpimg  # the sim extra; only PNG needs it

        try:
            img = np.asarray(mpimg.imread(p), dtype=np.float64)
        except (OSError, ValueError, SyntaxError, zlib.error) as exc:
            raise MapFormatError(f"{p}: damaged or truncated PNG ({type(exc).__name__}: {exc})") from None
        if img.ndim == 3:
            img = img[..., :3].mean(axis=2) if img.shape[2] >= 3 else img[..., 0]
        if img.ndim != 2 or img.size == 0:
            raise MapFormatError(f"{p}: image has shape {img.shape}, must be a non-empty 2-D image")
        return img
    raise MapFormatError(f"{p}: not a PGM or PNG image (starts with {data[:8]!r})")


def _image_path(yaml_path: str, image: Any) -> str:
    if not isinstance(image, str) or not image:
        raise MapFormatError(f"{yaml_path}: image == {image!r}, must be a file name")
    base = os.path.dirname(os.path.abspath(yaml_path))
    direct = image if os.path.isabs(image) else os.path.join(base, image)
    if os.path.isfile(direct):
        return direct
    beside = os.path.join(base, os.path.basename(image))   # a map saved on another machine
    if os.path.isfile(beside):
        return beside
    raise MapFormatError(f"{yaml_path}: image == {image!r}: no such file (nor {beside})")


def floor_map_from_ros(yaml_path: str | os.PathLike[str], *, coarsen: int = 1, **kwargs: Any) -> FloorMap:
    """A ROS map_server map (YAML + PGM/PNG) as a :class:`FloorMap`.

    The image named by ``image`` is looked up relative to the YAML's folder; if it does not
    exist there (an absolute path from another machine, say), the file with the same basename
    beside the YAML is used. Unknown cells count as occupied. ``coarsen`` > 1 merges blocks of
    ``coarsen x coarsen`` pixels into one cell, occupied if any pixel of the block is (so walls
    never open; free space shrinks by under one coarse cell per side): a 0.05 m robot map at
    ``coarsen=2`` costs a quarter of the bytes and half the sub-steps per metre of
    ``segment_blocked``. ``kwargs`` go to ``FloorMap`` (``max_substeps``).
    """
    yp = os.fspath(yaml_path)
    if isinstance(coarsen, bool) or not isinstance(coarsen, int) or coarsen < 1:
        raise ValueError(f"coarsen == {coarsen!r}, must be an integer >= 1")
    doc = read_ros_yaml(yp)
    for key in ROS_KEYS:
        if key not in doc:
            raise MapFormatError(f"{yp}: missing key {key!r} (a map_server YAML needs {', '.join(ROS_KEYS)})")
    resolution = _number(yp, "resolution", doc["resolution"], positive=True)
    origin = doc["origin"]
    if (not isinstance(origin, list) or len(origin) != 3
            or not all(not isinstance(v, bool) and isinstance(v, int | float) and math.isfinite(v)
                       for v in origin)):
        raise MapFormatError(f"{yp}: origin == {origin!r}, must be [x, y, yaw] numbers")
    negate = doc["negate"]
    if negate not in (0, 1) or isinstance(negate, float):
        raise MapFormatError(f"{yp}: negate == {negate!r}, must be 0 or 1")
    occ_t = _number(yp, "occupied_thresh", doc["occupied_thresh"], 0.0, 1.0)
    free_t = _number(yp, "free_thresh", doc["free_thresh"], 0.0, 1.0)
    if free_t > occ_t:
        raise MapFormatError(f"{yp}: free_thresh == {free_t:g} > occupied_thresh == {occ_t:g}")
    mode = doc.get("mode", "trinary")
    if mode not in _ROS_MODES:
        raise MapFormatError(f"{yp}: mode == {mode!r}, this reader takes {' or '.join(_ROS_MODES)}")
    img_path = _image_path(yp, doc["image"])
    gray = _read_gray(img_path)
    p = gray if negate else 1.0 - gray
    free = p < free_t
    # Unknown cells (between the thresholds) count as occupied: the robot's laser never saw
    # them, so they lie outside the area anyone walked, and a particle there is lost.
    occupied = ~free[::-1]                  # image top row = the map's last row
    if coarsen > 1:
        occupied = _coarsen(occupied, coarsen)
    try:
        return FloorMap(occupied, resolution=resolution * coarsen,
                        origin=(float(origin[0]), float(origin[1])), rotation=float(origin[2]), **kwargs)
    except ValueError as exc:
        raise MapFormatError(f"{yp}: {img_path}: {exc}") from None


def _coarsen(occ: NDArray[np.bool_], f: int) -> NDArray[np.bool_]:
    """Blocks of ``f x f`` cells -> one cell, occupied if any is; the far edges pad occupied."""
    h, w = occ.shape
    hc, wc = -(-h // f), -(-w // f)
    padded = np.ones((hc * f, wc * f), dtype=np.bool_)
    padded[:h, :w] = occ
    return np.asarray(padded.reshape(hc, f, wc, f).any(axis=(1, 3)), dtype=np.bool_)


# ----------------------------------------------------------------------------- PyLayers layouts

def _mark_segments(occ: NDArray[np.bool_], seg: NDArray[np.float64], lo: NDArray[np.float64],
                   resolution: float) -> None:
    """Mark in ``occ`` the 4-connected cell chain of each segment ``seg`` (K, 2, 2)."""
    if seg.shape[0] == 0:
        return
    h, w = occ.shape
    length = np.hypot(*(seg[:, 1] - seg[:, 0]).T)
    counts = np.ceil(length / (resolution / 4.0)).astype(np.int64) + 1   # quarter-cell steps
    wall = np.repeat(np.arange(seg.shape[0]), counts)
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    j = np.arange(int(counts.sum())) - np.repeat(first, counts)
    t = j / np.maximum(np.repeat(counts, counts) - 1, 1)
    pts = seg[wall, 0] + t[:, None] * (seg[wall, 1] - seg[wall, 0])
    cell = np.floor((pts - lo) / resolution).astype(np.int64)
    col = np.clip(cell[:, 0], 0, w - 1)
    row = np.clip(cell[:, 1], 0, h - 1)
    occ[row, col] = True
    # where consecutive samples of one wall step diagonally, fill both corner cells: the chain
    # stays 4-connected, so no step can slip between two cells that only touch at a corner
    same = wall[1:] == wall[:-1]
    diag = same & (row[1:] != row[:-1]) & (col[1:] != col[:-1])
    occ[row[:-1][diag], col[1:][diag]] = True
    occ[row[1:][diag], col[:-1][diag]] = True


def floor_map_from_layout(layout: Layout, resolution: float = 0.2, *, height: float | None = None,
                          **kwargs: Any) -> FloorMap:
    """Walls of a PyLayers ``layout`` (``sim.layout.load_layout``) as a :class:`FloorMap`.

    The raster covers ``layout.bbox``; walls are occupied, openings and doors passable. In a
    multi-storey layout only the walls whose z span contains ``height`` (metres; default
    the middle of the lowest storey) are drawn.
    """
    if not isinstance(layout, Layout):
        raise ValueError(f"layout == {layout!r}, must be a sim.layout.Layout (load_layout(...))")
    if isinstance(resolution, bool) or not isinstance(resolution, int | float) or not resolution > 0 \
            or not math.isfinite(resolution):
        raise ValueError(f"resolution == {resolution!r}, must be a number > 0 (metres per cell)")
    res = float(resolution)
    if height is None:
        z = float(layout.levels[0].mean())
    else:
        z = float(height)
        if not math.isfinite(z):
            raise ValueError(f"height == {height!r}, must be a finite number (metres)")
    lo, hi = layout.bbox[0].astype(np.float64), layout.bbox[1].astype(np.float64)
    w = max(1, math.ceil((hi[0] - lo[0]) / res - 1e-9))
    h = max(1, math.ceil((hi[1] - lo[1]) / res - 1e-9))
    occ = np.zeros((h, w), dtype=np.bool_)
    walls = (~layout.is_opening & ~layout.is_door & (layout.seg_z[:, 0] <= z)
             & (z <= layout.seg_z[:, 1]))
    _mark_segments(occ, layout.seg_xy[walls], lo, res)
    try:
        return FloorMap(occ, resolution=res, origin=(float(lo[0]), float(lo[1])), **kwargs)
    except ValueError as exc:
        raise MapFormatError(f"{layout.lay_path or layout.name}: {exc}") from None


# ----------------------------------------------------------------------------- GeoJSON floors

@dataclass
class GeoFloor:
    """A GeoJSON floor in metres: x east, y north, ``[0, width] x [0, height]``."""

    path: str
    width: float
    height: float
    outline: list[NDArray[np.float64]]                        # rings (k, 2) of the first feature
    shops: list[tuple[str, list[NDArray[np.float64]]]] = field(default_factory=list)  # name, rings


def _load_json(p: str) -> Any:
    if not os.path.isfile(p):
        raise MapFormatError(f"{p}: no such file")
    try:
        with open(p, encoding="utf-8") as fh:
            return json.load(fh)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise MapFormatError(f"{p}: not valid JSON ({type(exc).__name__}: {str(exc)[:80]})") from None
    except OSError as exc:
        raise MapFormatError(f"{p}: cannot be read ({exc.strerror})") from None


def _rings(p: str, index: int, geom: Any) -> list[NDArray[np.float64]] | None:
    """The rings of a Polygon / MultiPolygon geometry (lon, lat), None for other types."""
    if not isinstance(geom, dict) or geom.get("type") not in ("Polygon", "MultiPolygon"):
        return None
    coords: Any = geom.get("coordinates")
    polys: Any = coords if geom["type"] == "MultiPolygon" else [coords]
    out: list[NDArray[np.float64]] = []
    try:
        for poly in polys:
            for ring in poly:
                a = np.asarray(ring, dtype=np.float64)
                if a.ndim != 2 or a.shape[0] < 3 or a.shape[1] < 2 or not np.all(np.isfinite(a)):
                    raise ValueError
                out.append(a[:, :2])
    except (TypeError, ValueError):
        raise MapFormatError(f"{p}: features[{index}] coordinates are not rings of >= 3 "
                             "[lon, lat] points") from None
    return out


def read_geojson_floor(floor_dir: str | os.PathLike[str]) -> GeoFloor:
    """``floor_info.json`` + ``geojson_map.json`` of a floor folder, polygons in metres."""
    d = os.fspath(floor_dir)
    if not os.path.isdir(d):
        raise MapFormatError(f"{d}: no such floor folder")
    info_path = os.path.join(d, "floor_info.json")
    if not os.path.isfile(info_path):
        raise MapFormatError(f"{d}: no floor_info.json in the floor folder")
    info = _load_json(info_path)
    mi = info.get("map_info") if isinstance(info, dict) else None
    if not isinstance(mi, dict):
        raise MapFormatError(f"{info_path}: map_info missing, must hold width and height in metres")
    width = _number(info_path, "map_info.width", mi.get("width"), positive=True)
    height = _number(info_path, "map_info.height", mi.get("height"), positive=True)
    geo_path = os.path.join(d, "geojson_map.json")
    geo = _load_json(geo_path)
    feats = geo.get("features") if isinstance(geo, dict) else None
    if not isinstance(feats, list) or not feats:
        raise MapFormatError(f"{geo_path}: features missing or empty, want a FeatureCollection")
    outline_ll = _rings(geo_path, 0, feats[0].get("geometry") if isinstance(feats[0], dict) else None)
    if not outline_ll:
        raise MapFormatError(f"{geo_path}: features[0] (the floor outline) is not a Polygon or MultiPolygon")
    pts = np.concatenate(outline_ll)
    ll_lo, ll_hi = pts.min(axis=0), pts.max(axis=0)
    span = ll_hi - ll_lo
    if not np.all(span > 0):
        raise MapFormatError(f"{geo_path}: features[0] (the floor outline) has a zero-sized bounding box")
    scale = np.array([width, height]) / span

    def to_m(r: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.asarray((r - ll_lo) * scale, dtype=np.float64)

    shops: list[tuple[str, list[NDArray[np.float64]]]] = []
    for i, f in enumerate(feats[1:], start=1):
        if not isinstance(f, dict):
            continue
        rings = _rings(geo_path, i, f.get("geometry"))
        if rings:
            props: Any = f.get("properties") if isinstance(f.get("properties"), dict) else {}
            shops.append((str(props.get("name", f"feature {i}")), [to_m(r) for r in rings]))
    return GeoFloor(path=d, width=width, height=height, outline=[to_m(r) for r in outline_ll], shops=shops)


def read_floor_image(
    floor_dir: str | os.PathLike[str],
) -> tuple[NDArray[Any], tuple[float, float, float, float]]:
    """``floor_image.png`` of a floor folder and its extent ``(0, width, 0, height)`` in metres,
    for ``plt.imshow(img, extent=extent)`` (the image's top row is north). Needs matplotlib."""
    floor = read_geojson_floor(floor_dir)       # width and height, with the same checks
    p = os.path.join(os.fspath(floor_dir), "floor_image.png")
    data = _read_bytes(p)
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise MapFormatError(f"{p}: not a PNG image (starts with {data[:8]!r})")
    import matplotlib.image as mpimg

    try:
        img = np.asarray(mpimg.imread(p))
    except (OSError, ValueError, SyntaxError, zlib.error) as exc:
        raise MapFormatError(f"{p}: damaged or truncated PNG ({type(exc).__name__}: {exc})") from None
    return img, (0.0, floor.width, 0.0, floor.height)


def fill_polygons(rings: list[NDArray[np.float64]], resolution: float, shape: tuple[int, int],
                  out: NDArray[np.bool_] | None = None) -> NDArray[np.bool_]:
    """Cells ``(H, W)`` whose centre lies inside ``rings`` by the even-odd rule (ORed into ``out``).

    Rings are ``(k, 2)`` metres in the raster's frame (cell ``(r, c)`` centred at
    ``((c + 0.5) res, (r + 0.5) res)``); holes and several parts fill correctly as long as the
    parts do not overlap. A scanline fill: per cell row, the crossings of every edge.
    """
    h, w = shape
    if out is None:
        out = np.zeros(shape, dtype=np.bool_)
    if not rings:
        return out
    edges = []
    for r in rings:
        closed = r if np.array_equal(r[0], r[-1]) else np.vstack([r, r[:1]])
        edges.append(np.concatenate([closed[:-1], closed[1:]], axis=1))
    e = np.concatenate(edges)                                  # (E, 4): x1 y1 x2 y2
    e = e[e[:, 1] != e[:, 3]]                                  # horizontal edges never cross
    if e.shape[0] == 0:
        return out
    ymin, ymax = e[:, [1, 3]].min(), e[:, [1, 3]].max()
    r0 = max(0, math.floor(ymin / resolution - 0.5))
    r1 = min(h, math.ceil(ymax / resolution - 0.5) + 1)
    if r1 <= r0:
        return out
    yc = (np.arange(r0, r1) + 0.5) * resolution
    x1, y1, x2, y2 = (e[:, i][None, :] for i in range(4))
    cross = (y1 <= yc[:, None]) != (y2 <= yc[:, None])        # half-open: a vertex counts once
    rr, ee = np.nonzero(cross)
    ycr = yc[rr]
    xs = x1[0, ee] + (ycr - y1[0, ee]) * (x2[0, ee] - x1[0, ee]) / (y2[0, ee] - y1[0, ee])
    # first cell whose centre is right of the crossing: (c + 0.5) res > xs
    col = np.clip(np.floor(xs / resolution - 0.5).astype(np.int64) + 1, 0, w)
    toggles = np.bincount(rr * (w + 1) + col, minlength=(r1 - r0) * (w + 1)).reshape(r1 - r0, w + 1)
    inside = (np.cumsum(toggles, axis=1)[:, :w] % 2).astype(np.bool_)
    out[r0:r1] |= inside
    return out


def _dilate(mask: NDArray[np.bool_], cells: int) -> NDArray[np.bool_]:
    """Grow ``mask`` by ``cells`` (a square of side 2 cells + 1; numpy shifts only)."""
    out = mask.copy()
    for _ in range(cells):
        grown = out.copy()
        grown[1:] |= out[:-1]
        grown[:-1] |= out[1:]
        out = grown.copy()
        out[:, 1:] |= grown[:, :-1]
        out[:, :-1] |= grown[:, 1:]
    return out


def floor_map_from_geojson(floor_dir: str | os.PathLike[str], resolution: float = 0.2, *,
                           shops: str = "occupied", margin_m: float | None = None,
                           **kwargs: Any) -> FloorMap:
    """A GeoJSON floor folder (ILC 2020 layout) as a :class:`FloorMap` (frame: the floor image's).

    ``shops``: ``"occupied"`` (default; see the module docstring for the measurement) or
    ``"passable"``. ``margin_m`` grows the walkable area (default one cell, ``resolution``;
    0 to switch off). The raster covers ``[0, width] x [0, height]`` with origin ``(0, 0)``.
    """
    if isinstance(resolution, bool) or not isinstance(resolution, int | float) or not resolution > 0 \
            or not math.isfinite(resolution):
        raise ValueError(f"resolution == {resolution!r}, must be a number > 0 (metres per cell)")
    if shops not in SHOP_MODES:
        raise ValueError(f"shops == {shops!r}, must be one of {', '.join(SHOP_MODES)}")
    res = float(resolution)
    margin = res if margin_m is None else float(margin_m)
    if not math.isfinite(margin) or margin < 0:
        raise ValueError(f"margin_m == {margin_m!r}, must be a number >= 0 (metres)")
    floor = read_geojson_floor(floor_dir)
    shape = (max(1, math.ceil(floor.height / res - 1e-9)), max(1, math.ceil(floor.width / res - 1e-9)))
    walkable = fill_polygons(floor.outline, res, shape)
    if shops == "occupied":
        closed = np.zeros(shape, dtype=np.bool_)
        for _, rings in floor.shops:     # each feature even-odd on its own, ORed together
            fill_polygons(rings, res, shape, out=closed)
        walkable &= ~closed
    cells = int(round(margin / res))
    if cells:
        walkable = _dilate(walkable, cells)
    try:
        return FloorMap(~walkable, resolution=res, origin=(0.0, 0.0), **kwargs)
    except ValueError as exc:
        raise MapFormatError(f"{Path(floor_dir)}: {exc}") from None
