"""Floor plans to FloorMap: ROS map_server, PyLayers layouts, GeoJSON floors; bad input."""

from __future__ import annotations

import glob
import gzip
import json
import os
import re
from pathlib import Path

import numpy as np
import pytest
from conftest import SHARED  # the DEEPLOCNET_SHARED override applies

from deeplocnet.sites.floorplans import (
    ROS_KEYS,
    MapFormatError,
    fill_polygons,
    floor_map_from_geojson,
    floor_map_from_layout,
    floor_map_from_ros,
    read_floor_image,
    read_geojson_floor,
    read_pgm,
)

DATA = SHARED / "data"
NAME_YAML = DATA / "name-building" / "map" / "NAME.yaml"
GROUND_TRUTH = DATA / "name-building" / "trial1" / "ground_truth.csv"
F1 = DATA / "ilc2020" / "site1" / "F1"
LAYOUTS = DATA / "layouts"

needs_name = pytest.mark.skipif(not NAME_YAML.is_file(), reason="name-building map not available")
needs_f1 = pytest.mark.skipif(not (F1 / "floor_info.json").is_file(), reason="ILC 2020 F1 not available")
needs_layouts = pytest.mark.skipif(not (LAYOUTS / "TA-Office.lay").is_file(), reason="layouts not available")


def _free(fm, x, y) -> np.ndarray:
    x = np.ascontiguousarray(x, dtype=np.float64)
    y = np.ascontiguousarray(y, dtype=np.float64)
    out = np.empty(x.shape[0], dtype=bool)
    return ~fm.occupied_at(x, y, out)


# ----------------------------------------------------------------------------- ROS: the real map


@needs_name
def test_real_ros_map() -> None:
    fm = floor_map_from_ros(NAME_YAML)       # its image: is /home/fetch/Desktop/NAME.pgm, found beside
    assert fm.shape == (1573, 398)
    assert fm.resolution == 0.05
    np.testing.assert_allclose(fm.origin, [-14.168622, -11.115519])
    assert fm.rotation == 0.0
    gt = np.loadtxt(GROUND_TRUTH, delimiter=",")
    assert _free(fm, gt[:, 0], gt[:, 1]).all()          # every ground-truth waypoint is walkable
    assert 0.1 < fm.free_fraction < 0.4
    assert not _free(fm, [-14.2, 100.0], [0.0, 0.0]).any()   # outside the raster
    b = fm.bounds
    assert np.all(b[0] >= fm.origin - 1e-9) and np.all(b[1] <= fm.origin + [398 * 0.05, 1573 * 0.05])
    coarse = floor_map_from_ros(NAME_YAML, coarsen=2)
    assert coarse.shape == (787, 199) and coarse.resolution == 0.1
    assert _free(coarse, gt[:, 0], gt[:, 1]).all()
    assert coarse.nbytes < fm.nbytes / 3
    # any-pooling never opens a wall: a coarse cell is free only where its four pixels are
    fine = np.ones((787 * 2, 199 * 2), dtype=bool)
    fine[:1573, :398] = fm.occupied
    assert np.array_equal(coarse.occupied, fine.reshape(787, 2, 199, 2).any(axis=(1, 3)))
    with pytest.raises(ValueError, match="coarsen == 0"):
        floor_map_from_ros(NAME_YAML, coarsen=0)


# ----------------------------------------------------------------------------- ROS: synthetic files


def _write_pgm(path: Path, img: np.ndarray, maxval: int = 255, kind: str = "P5") -> None:
    h, w = img.shape
    if kind == "P5":
        data = img.astype(">u2" if maxval > 255 else np.uint8).tobytes()
        path.write_bytes(f"P5\n# test\n{w} {h}\n{maxval}\n".encode() + data)
    else:
        rows = "\n".join(" ".join(str(int(v)) for v in row) for row in img)
        path.write_text(f"P2\n{w} {h}\n# a comment\n{maxval}\n{rows}\n")


def _write_yaml(path: Path, image: str | None, **over: object) -> None:
    """A map_server YAML; ``image=None`` or ``key=None`` leaves that key out."""
    doc: dict[str, object] = {"image": image, "resolution": "0.5", "origin": "[1.0, -2.0, 0.0]",
                              "negate": "0", "occupied_thresh": "0.65", "free_thresh": "0.196"}
    doc.update({k: v for k, v in over.items() if v is not None})
    drop = [k for k, v in over.items() if v is None] + ([] if image is not None else ["image"])
    lines = [f"{k}: {v}" for k, v in doc.items() if k not in drop]
    path.write_text("# a map\n" + "\n".join(lines) + "\n")


def _picture() -> np.ndarray:
    """4 x 5 picture: black = wall in the top-left pixel and the bottom row, grey = unknown."""
    img = np.full((4, 5), 254, dtype=np.int64)
    img[0, 0] = 0            # top-left: occupied
    img[3, :] = 0            # bottom row: occupied
    img[1, 4] = 205          # ROS unknown grey (p = 0.196..0.65)
    return img


@pytest.mark.parametrize("kind, maxval", [("P5", 255), ("P5", 65535), ("P2", 255)])
def test_pgm_flavours_and_frame(tmp_path: Path, kind: str, maxval: int) -> None:
    img = _picture() if maxval == 255 else _picture() * 257
    _write_pgm(tmp_path / "m.pgm", img, maxval, kind)
    _write_yaml(tmp_path / "m.yaml", "m.pgm", origin="[1.0, -2.0, 0.5]")
    fm = floor_map_from_ros(tmp_path / "m.yaml")
    assert fm.shape == (4, 5)
    assert fm.resolution == 0.5 and fm.rotation == 0.5
    want = np.zeros((4, 5), dtype=bool)
    want[3, 0] = True         # the image's top-left pixel is the map's last row
    want[0, :] = True         # the image's bottom row is row 0
    want[2, 4] = True         # unknown counts as occupied
    assert np.array_equal(fm.occupied, want)
    # a free cell's centre in the world (rotated by the YAML's yaw about the origin)
    x, y = fm.local_to_world(1.25, 0.75)
    assert _free(fm, [x], [y]).all()
    raw, mv = read_pgm(tmp_path / "m.pgm")
    assert mv == maxval and raw.shape == (4, 5)


def test_negate_and_png(tmp_path: Path) -> None:
    mpimg = pytest.importorskip("matplotlib.image")
    img = _picture() / 255.0
    mpimg.imsave(tmp_path / "m.png", img, cmap="gray", vmin=0, vmax=1)
    _write_yaml(tmp_path / "m.yaml", "m.png")
    fm = floor_map_from_ros(tmp_path / "m.yaml")
    assert fm.shape == (4, 5) and fm.occupied[3, 0] and fm.occupied[0].all() and not fm.occupied[1, 1]
    _write_pgm(tmp_path / "n.pgm", 255 - _picture())
    _write_yaml(tmp_path / "n.yaml", "n.pgm", negate="1")
    fm2 = floor_map_from_ros(tmp_path / "n.yaml")
    assert np.array_equal(fm2.occupied, fm.occupied)


def test_image_path_falls_back_to_basename_beside_yaml(tmp_path: Path) -> None:
    _write_pgm(tmp_path / "m.pgm", _picture())
    _write_yaml(tmp_path / "m.yaml", "/home/elsewhere/Desktop/m.pgm")
    assert floor_map_from_ros(tmp_path / "m.yaml").shape == (4, 5)
    sub = tmp_path / "img"
    sub.mkdir()
    _write_pgm(sub / "k.pgm", _picture())
    _write_yaml(tmp_path / "k.yaml", "img/k.pgm")                  # relative to the YAML
    assert floor_map_from_ros(tmp_path / "k.yaml").shape == (4, 5)


def _bad_case(tmp_path: Path, case: str) -> tuple[Path, str]:
    """Write a broken map; return the YAML to read and a regex the one-line message must match."""
    y = tmp_path / "m.yaml"
    pgm = tmp_path / "m.pgm"
    if case == "yaml missing":
        return tmp_path / "nope.yaml", r"nope\.yaml: no such file"
    if case == "image missing":
        _write_yaml(y, "gone.pgm")
        return y, r"m\.yaml: image == 'gone\.pgm': no such file"
    _write_pgm(pgm, _picture())
    if case == "truncated":
        pgm.write_bytes(pgm.read_bytes()[:-3])
        _write_yaml(y, "m.pgm")
        return y, r"m\.pgm: truncated: header says 5 x 4"
    if case == "truncated header":
        pgm.write_bytes(b"P5\n5 4\n")
        _write_yaml(y, "m.pgm")
        return y, r"m\.pgm: PGM header maxval missing"
    if case == "not an image":
        pgm.write_text("hello, not a picture\n")
        _write_yaml(y, "m.pgm")
        return y, r"m\.pgm: not a PGM or PNG image"
    if case == "empty image":
        pgm.write_bytes(b"")
        _write_yaml(y, "m.pgm")
        return y, r"m\.pgm: empty file"
    if case == "zero-sized":
        pgm.write_bytes(b"P5\n0 4\n255\n")
        _write_yaml(y, "m.pgm")
        return y, r"m\.pgm: width == 0, must be >= 1"
    if case == "truncated png":
        png = tmp_path / "m.png"
        png.write_bytes(b"\x89PNG\r\n\x1a\n" + b"\x00" * 20)
        _write_yaml(y, "m.png")
        return y, r"m\.png: damaged or truncated PNG"
    if case == "resolution 0":
        _write_yaml(y, "m.pgm", resolution="0")
        return y, r"m\.yaml: resolution == 0, must be a number > 0"
    if case == "resolution negative":
        _write_yaml(y, "m.pgm", resolution="-0.05")
        return y, r"m\.yaml: resolution == -0\.05"
    if case == "resolution text":
        _write_yaml(y, "m.pgm", resolution="fine")
        return y, r"m\.yaml: resolution == 'fine'"
    if case == "origin short":
        _write_yaml(y, "m.pgm", origin="[1.0, 2.0]")
        return y, r"m\.yaml: origin == \[1\.0, 2\.0\], must be \[x, y, yaw\]"
    if case == "negate 2":
        _write_yaml(y, "m.pgm", negate="2")
        return y, r"m\.yaml: negate == 2"
    if case == "thresholds swapped":
        _write_yaml(y, "m.pgm", free_thresh="0.9")
        return y, r"m\.yaml: free_thresh == 0\.9 > occupied_thresh"
    if case == "not key value":
        y.write_text("image m.pgm\n")
        return y, r"m\.yaml: line 1: 'image m\.pgm' is not 'key: value'"
    if case == "all occupied":
        _write_pgm(pgm, np.zeros((4, 5), dtype=np.int64))
        _write_yaml(y, "m.pgm")
        return y, r"m\.yaml: .*m\.pgm: occupied: all 20 cells are occupied"
    if case.startswith("missing "):
        key = case[len("missing "):]
        if key == "image":
            _write_yaml(y, None)
        else:
            _write_yaml(y, "m.pgm", **{key: None})
        return y, rf"m\.yaml: missing key '{key}'"
    raise AssertionError(case)


BAD = ["yaml missing", "image missing", "truncated", "truncated header", "not an image", "empty image",
       "zero-sized", "truncated png", "resolution 0", "resolution negative", "resolution text",
       "origin short", "negate 2", "thresholds swapped", "not key value", "all occupied"] + \
      [f"missing {k}" for k in ROS_KEYS]


@pytest.mark.parametrize("case", BAD)
def test_bad_ros_input_gives_one_line_naming_file_and_field(tmp_path: Path, case: str) -> None:
    yaml_path, pattern = _bad_case(tmp_path, case)
    with pytest.raises(MapFormatError) as info:
        floor_map_from_ros(yaml_path)
    msg = str(info.value)
    assert "\n" not in msg
    assert re.search(pattern, msg), msg
    assert isinstance(info.value, ValueError)


# ----------------------------------------------------------------------------- PyLayers layouts


@needs_layouts
def test_layout_walls_block_and_doors_pass() -> None:
    from deeplocnet.sim.layout import load_layout

    lay = load_layout(LAYOUTS / "TA-Office.lay", LAYOUTS / "TA-Office.ini")
    fm = floor_map_from_layout(lay, resolution=0.2)
    assert fm.shape == (75, 200)
    np.testing.assert_allclose(fm.origin, lay.bbox[0])
    doors = lay.seg_xy[lay.is_door]
    assert len(doors) == 16

    def crossings(segs: np.ndarray, half: float) -> tuple[np.ndarray, ...]:
        mid = segs.mean(axis=1)
        d = segs[:, 1] - segs[:, 0]
        nrm = np.stack([-d[:, 1], d[:, 0]], axis=1) / np.hypot(d[:, 0], d[:, 1])[:, None]
        a, b = mid - half * nrm, mid + half * nrm
        return a[:, 0].copy(), a[:, 1].copy(), b[:, 0].copy(), b[:, 1].copy()

    out = np.empty(len(doors), dtype=bool)
    fm.segment_blocked(*crossings(doors, 0.6), out)
    assert not out.any()                                   # walking through every door
    assert _free(fm, doors.mean(axis=1)[:, 0], doors.mean(axis=1)[:, 1]).all()
    # inner walls at least 1.5 m long, crossed at their middle: blocked
    walls = lay.seg_xy[~lay.is_door & ~lay.is_opening]
    long = walls[np.hypot(*(walls[:, 1] - walls[:, 0]).T) > 1.5]
    mids = long.mean(axis=1)
    inner = long[(mids[:, 0] > 0.5) & (mids[:, 0] < 39.5) & (mids[:, 1] > 0.5) & (mids[:, 1] < 14.5)]
    assert len(inner) > 10
    out = np.empty(len(inner), dtype=bool)
    fm.segment_blocked(*crossings(inner, 0.6), out)
    assert out.all()
    # the offices and the corridor are mostly free
    assert 0.85 < fm.free_fraction < 0.97


@needs_layouts
def test_layout_multi_storey_picks_walls_at_height() -> None:
    from deeplocnet.sim.layout import load_layout

    lay = load_layout(LAYOUTS / "11Dbibli.lay", LAYOUTS / "11Dbibli.ini")
    low = floor_map_from_layout(lay, resolution=0.1)
    high = floor_map_from_layout(lay, resolution=0.1, height=float(lay.levels[1].mean()))
    z = lay.levels[0].mean()
    n_low = int(((lay.seg_z[:, 0] <= z) & (z <= lay.seg_z[:, 1])).sum())
    assert 0 < n_low < lay.n_walls                          # the storeys have different walls
    assert not np.array_equal(low.occupied, high.occupied)


def test_layout_bad_arguments() -> None:
    with pytest.raises(ValueError, match="layout =="):
        floor_map_from_layout("TA-Office.lay")  # type: ignore[arg-type]


# ----------------------------------------------------------------------------- GeoJSON floors


def _waypoints(floor: Path) -> np.ndarray:
    pts = []
    for f in sorted(glob.glob(str(floor / "path_data_files" / "*.txt.gz"))):
        with gzip.open(f, "rb") as fh:
            data = fh.read()
        pts += [(float(a), float(b)) for a, b in
                re.findall(rb"\tTYPE_WAYPOINT\t([-\d.eE+]+)\t([-\d.eE+]+)", data)]   # no ^: 8x faster
    return np.asarray(pts)


@needs_f1
def test_geojson_site1_f1_waypoints_walkable() -> None:
    fm = floor_map_from_geojson(F1, resolution=0.2)
    info = json.loads((F1 / "floor_info.json").read_text())["map_info"]
    assert fm.shape == (int(np.ceil(info["height"] / 0.2)), int(np.ceil(info["width"] / 0.2)))
    assert 0.1 < fm.free_fraction < 0.35
    wps = _waypoints(F1)
    assert len(wps) == 742
    blocked_share = 1.0 - _free(fm, wps[:, 0], wps[:, 1]).mean()
    assert blocked_share <= 0.0                             # measured: 0 of 742 (module docstring)
    # shops are closed: the middle of a big shop polygon is occupied
    floor = read_geojson_floor(F1)
    area = [abs((r[:-1, 0] * r[1:, 1] - r[1:, 0] * r[:-1, 1]).sum()) / 2 for _, rr in floor.shops
            for r in rr[:1]]
    name, rings = floor.shops[int(np.argmax(area))]
    cells = fill_polygons(rings, 0.2, fm.shape)
    assert fm.occupied[cells].mean() > 0.95, name
    assert floor_map_from_geojson(F1, shops="passable").free_fraction > fm.free_fraction + 0.2
    img, extent = read_floor_image(F1)
    assert img.ndim == 3 and extent == (0.0, info["width"], 0.0, info["height"])


def _synthetic_floor(d: Path) -> None:
    """10 x 5 m; outline = a square with a 2 x 2 m hole + a second part; one shop."""
    d.mkdir()
    lon = lambda x: 120.0 + x * 1e-4   # noqa: E731
    lat = lambda y: 30.0 + y * 1e-4    # noqa: E731

    def ring(pts):
        return [[lon(x), lat(y)] for x, y in pts]

    outline = {"type": "MultiPolygon", "coordinates": [
        [ring([(0, 0), (6, 0), (6, 5), (0, 5), (0, 0)]), ring([(1, 1), (3, 1), (3, 3), (1, 3), (1, 1)])],
        [ring([(7, 0), (10, 0), (10, 5), (7, 5)])],           # unclosed ring: closed by the reader
    ]}
    shop = {"type": "Polygon", "coordinates": [ring([(8, 1), (9.5, 1), (9.5, 4), (8, 4), (8, 1)])]}
    point = {"type": "Point", "coordinates": [lon(1), lat(1)]}
    feats = [{"type": "Feature", "properties": {"name": "F"}, "geometry": outline},
             {"type": "Feature", "properties": {"name": "shop"}, "geometry": shop},
             {"type": "Feature", "properties": {}, "geometry": point}]
    (d / "geojson_map.json").write_text(json.dumps({"type": "FeatureCollection", "features": feats}))
    (d / "floor_info.json").write_text(json.dumps({"map_info": {"width": 10.0, "height": 5.0}}))


def test_geojson_synthetic_holes_parts_shops(tmp_path: Path) -> None:
    _synthetic_floor(tmp_path / "F")
    fm = floor_map_from_geojson(tmp_path / "F", resolution=0.25, margin_m=0)
    assert fm.shape == (20, 40)
    pts = np.array([[0.5, 0.5], [2.0, 2.0], [4.5, 2.5], [6.5, 2.5], [7.5, 2.5], [8.7, 2.5], [9.8, 4.8]])
    free = _free(fm, pts[:, 0], pts[:, 1])
    #                 in, hole, in, gap, 2nd part, shop, 2nd part corner
    assert free.tolist() == [True, False, True, False, True, False, True]
    passable = floor_map_from_geojson(tmp_path / "F", resolution=0.25, shops="passable", margin_m=0)
    assert _free(passable, [8.7], [2.5]).all()
    grown = floor_map_from_geojson(tmp_path / "F", resolution=0.25)   # one-cell margin
    assert _free(grown, [8.1], [2.5]).all() and not _free(grown, [8.7], [2.5]).any()
    floor = read_geojson_floor(tmp_path / "F")
    assert [n for n, _ in floor.shops] == ["shop"] and len(floor.outline) == 3


def test_fill_polygons_matches_matplotlib_path() -> None:
    mpath = pytest.importorskip("matplotlib.path")
    rng = np.random.default_rng(4)
    for _ in range(5):
        k = int(rng.integers(3, 12))
        ang = np.sort(rng.uniform(0, 2 * np.pi, k))
        rad = rng.uniform(1, 4, k)
        ring = np.stack([5 + rad * np.cos(ang), 5 + rad * np.sin(ang)], axis=1)
        cells = fill_polygons([ring], 0.1, (100, 100))
        c = (np.stack(np.meshgrid(np.arange(100), np.arange(100)), axis=-1).reshape(-1, 2) + 0.5) * 0.1
        want = mpath.Path(ring).contains_points(c).reshape(100, 100)
        assert (cells != want).sum() <= 2          # centres on an edge may go either way


@pytest.mark.parametrize("case, pattern", [
    ("no folder", r"nowhere: no such floor folder"),
    ("no floor_info", r"F: no floor_info\.json in the floor folder"),
    ("bad width", r"floor_info\.json: map_info\.width == 0"),
    ("no map_info", r"floor_info\.json: map_info missing"),
    ("bad json", r"geojson_map\.json: not valid JSON"),
    ("no geojson", r"geojson_map\.json: no such file"),
    ("no features", r"geojson_map\.json: features missing or empty"),
    ("outline point", r"geojson_map\.json: features\[0\] \(the floor outline\) is not a Polygon"),
])
def test_bad_geojson_floor(tmp_path: Path, case: str, pattern: str) -> None:
    d = tmp_path / "F"
    if case == "no folder":
        d = tmp_path / "nowhere"
    else:
        _synthetic_floor(d)
    if case == "no floor_info":
        os.remove(d / "floor_info.json")
    elif case == "bad width":
        (d / "floor_info.json").write_text(json.dumps({"map_info": {"width": 0, "height": 5.0}}))
    elif case == "no map_info":
        (d / "floor_info.json").write_text("{}")
    elif case == "bad json":
        (d / "geojson_map.json").write_text("{not json")
    elif case == "no geojson":
        os.remove(d / "geojson_map.json")
    elif case == "no features":
        (d / "geojson_map.json").write_text(json.dumps({"type": "FeatureCollection", "features": []}))
    elif case == "outline point":
        g = json.loads((d / "geojson_map.json").read_text())
        g["features"][0]["geometry"] = {"type": "Point", "coordinates": [0, 0]}
        (d / "geojson_map.json").write_text(json.dumps(g))
    with pytest.raises(MapFormatError) as info:
        floor_map_from_geojson(d)
    assert "\n" not in str(info.value)
    assert re.search(pattern, str(info.value)), str(info.value)


def test_geojson_bad_arguments(tmp_path: Path) -> None:
    _synthetic_floor(tmp_path / "F")
    with pytest.raises(ValueError, match="resolution == 0"):
        floor_map_from_geojson(tmp_path / "F", resolution=0)
    with pytest.raises(ValueError, match="shops == 'open'"):
        floor_map_from_geojson(tmp_path / "F", shops="open")
    with pytest.raises(ValueError, match="margin_m == -1"):
        floor_map_from_geojson(tmp_path / "F", margin_m=-1)
