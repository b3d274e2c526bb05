"""A FloorMap in one small file: save and load with numpy alone (``.npz``, no pickle).

    from deeplocnet.runtime.floormap_file import load_floor_map, save_floor_map
    save_floor_map(fm, "floor_map.npz")      # fm: a runtime FloorMap (sites/floorplans.py builds one)
    fm = load_floor_map("floor_map.npz")     # the same raster, resolution, origin and rotation

Why a file of its own: the readers of floor plans (ROS map_server images, PyLayers layouts,
GeoJSON floors: ``sites/floorplans.py``) need more than numpy, and a phone carries the runtime
only. ``python -m deeplocnet.android_stub.floor_map FLOOR --out floor_map.npz`` writes one from
a floor folder or a ROS YAML on a desktop; the bridge's ``"floor_map"`` config key reads it.

The file (docs/FORMATS.md, "Floor-map file"; schema 1): an uncompressed-or-DEFLATE ``.npz``

* ``occupied_bits`` uint8 ``(ceil(H * W / 8),)``: ``np.packbits`` of the ``(H, W)`` occupancy,
  row-major, True = occupied (row 0 is the map's bottom, as ``FloorMap``); 1 bit a cell, so a
  240 m x 180 m floor at 0.2 m is 132 KiB before compression;
* ``shape`` int64 ``(2,)``: ``H, W``;
* ``resolution`` float64 ``()``: metres per cell; ``origin`` float64 ``(2,)``: the world
  position of cell (0, 0)'s lower-left corner, metres; ``rotation`` float64 ``()``: radians;
* ``meta``: a 0-d unicode JSON string, ``{"schema": 1, "kind": "deeplocnet-floormap", ...}``
  (the writer adds ``source``, free text).

:func:`load_floor_map` refuses anything else with a ``ValueError`` naming the file and the
field: not an ``.npz``, a pickled or damaged entry, more than ``MAX_CELLS`` cells (declared
sizes checked before any entry is read), a wrong dtype or shape, bits that disagree with
``shape``; a missing file is ``FileNotFoundError``. Values are then checked by ``FloorMap``.
"""

from __future__ import annotations

import json
import os

import numpy as np

from deeplocnet.runtime._npz import read_archive, read_meta
from deeplocnet.runtime.floormap import FloorMap

__all__ = ["KIND", "MAX_CELLS", "SCHEMA", "load_floor_map", "save_floor_map"]

SCHEMA = 1
KIND = "deeplocnet-floormap"
# at most 10^8 cells (2 km x 2 km at 0.2 m): FloorMap then holds about 100 MB; a floor plan
# needs far fewer (the ILC's largest floor is 1.3e6 cells at 0.2 m)
MAX_CELLS = 10**8
# the entries' declared uncompressed bytes: the bits, four scalars and a short meta
_MAX_BYTES = MAX_CELLS // 8 + 2**20
_FIELDS = {"occupied_bits": ("u", 1), "shape": ("i", None), "resolution": ("f", None),
           "origin": ("f", None), "rotation": ("f", None)}


def save_floor_map(fm: FloorMap, path: str | os.PathLike[str], *, source: str = "") -> None:
    """Write ``fm`` to ``path`` (the module's format, DEFLATE entries). ``source``: free text
    saying where the map came from (kept in ``meta``)."""
    if not isinstance(fm, FloorMap):
        raise ValueError(f"fm == {fm!r}, must be a FloorMap")
    if not isinstance(source, str):
        raise ValueError(f"source == {source!r}, must be a string")
    occ = fm.occupied
    meta = {"schema": SCHEMA, "kind": KIND, "units": "m, rad", "source": source}
    with open(path, "wb") as fh:
        np.savez_compressed(
            fh, occupied_bits=np.packbits(occ.ravel()), shape=np.array(occ.shape, dtype=np.int64),
            resolution=np.array(fm.resolution, dtype=np.float64),
            origin=np.asarray(fm.origin, dtype=np.float64).copy(),
            rotation=np.array(fm.rotation, dtype=np.float64), meta=np.array(json.dumps(meta)),
        )


def load_floor_map(path: str | os.PathLike[str]) -> FloorMap:
    """Read a file written by :func:`save_floor_map` (see the module docstring for refusals)."""
    p = os.fspath(path)
    if not os.path.exists(p):
        raise FileNotFoundError(f"{p}: no such file (a floor-map file, written by "
                                "'python -m deeplocnet.android_stub.floor_map')")
    arrays = read_archive(p, _MAX_BYTES, f"a floor-map file of {MAX_CELLS:_} cells")
    meta = read_meta(p, arrays.pop("meta", None), "deeplocnet floor-map file")
    if meta.get("schema") != SCHEMA or meta.get("kind") != KIND:
        raise ValueError(f"{p}: field meta: schema == {meta.get('schema')!r}, kind == "
                         f"{meta.get('kind')!r}, must be {SCHEMA} and {KIND!r}")
    for name, (kind, _) in _FIELDS.items():
        if name not in arrays:
            raise ValueError(f"{p}: field {name!r} is missing")
        if arrays[name].dtype.kind != kind:
            raise ValueError(f"{p}: field {name!r} has dtype {arrays[name].dtype}, must be "
                             f"{'uint8' if kind == 'u' else 'int64' if kind == 'i' else 'float64'}")
    shape = arrays["shape"]
    if shape.shape != (2,) or int(shape.min()) < 1 or int(shape[0]) * int(shape[1]) > MAX_CELLS:
        raise ValueError(f"{p}: field 'shape' == {shape.tolist()!r}, must be [H, W] with H, W >= 1 "
                         f"and H * W <= {MAX_CELLS:_}")
    h, w = int(shape[0]), int(shape[1])
    bits = arrays["occupied_bits"]
    if bits.dtype != np.uint8 or bits.shape != ((h * w + 7) // 8,):
        raise ValueError(f"{p}: field 'occupied_bits' has {bits.dtype} {bits.shape}, must be uint8 "
                         f"({(h * w + 7) // 8},) for shape [{h}, {w}]")
    scalars = {k: arrays[k] for k in ("resolution", "rotation")}
    for k, v in scalars.items():
        if v.shape != ():
            raise ValueError(f"{p}: field {k!r} has shape {v.shape}, must be a scalar")
    if arrays["origin"].shape != (2,):
        raise ValueError(f"{p}: field 'origin' has shape {arrays['origin'].shape}, must be (2,)")
    occ = np.unpackbits(bits, count=h * w).reshape(h, w).astype(bool)
    try:
        return FloorMap(occ, resolution=float(scalars["resolution"]), origin=arrays["origin"],
                        rotation=float(scalars["rotation"]))
    except ValueError as exc:
        raise ValueError(f"{p}: field {exc}") from None
