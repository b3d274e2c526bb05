"""runtime/floormap_file.py: a FloorMap saved and loaded with numpy alone, and every refusal."""

from __future__ import annotations

import io
import json
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from deeplocnet.runtime import FloorMap
from deeplocnet.runtime.floormap_file import KIND, MAX_CELLS, SCHEMA, load_floor_map, save_floor_map

DEMO = Path(__file__).resolve().parents[1] / "experiments" / "phone_demo_data"


def assert_same_map(a: FloorMap, b: FloorMap) -> None:
    assert a.shape == b.shape
    assert np.array_equal(a.clearance, b.clearance) and np.array_equal(a.occupied, b.occupied)
    assert a.resolution == b.resolution and a.rotation == b.rotation
    assert np.array_equal(a.origin, b.origin) and np.array_equal(a.bounds, b.bounds)


@pytest.mark.parametrize("shape", [(1, 1), (3, 5), (7, 9), (64, 33)])
def test_round_trip_is_exact(tmp_path: Path, shape: tuple[int, int]) -> None:
    rng = np.random.default_rng(sum(shape))
    occ = rng.random(shape) < 0.4
    occ.flat[0] = False                          # at least one free cell
    fm = FloorMap(occ, resolution=0.137, origin=(-12.5, 3.25), rotation=0.3)
    save_floor_map(fm, tmp_path / "m.npz", source="random")
    back = load_floor_map(tmp_path / "m.npz")
    assert_same_map(fm, back)
    x = rng.uniform(-20, 20, 500)
    y = rng.uniform(-10, 20, 500)
    assert np.array_equal(fm.occupied_at(x, y, out=np.empty(500, bool)),
                          back.occupied_at(x, y, out=np.empty(500, bool)))
    with np.load(tmp_path / "m.npz", allow_pickle=False) as z:
        meta = json.loads(str(z["meta"]))
        assert z["occupied_bits"].dtype == np.uint8 and z["occupied_bits"].size == (occ.size + 7) // 8
    assert meta["schema"] == SCHEMA and meta["kind"] == KIND and meta["source"] == "random"


def test_the_demo_floor_and_its_cli(tmp_path: Path) -> None:
    """The CLI writes the map the trace experiments read from the GeoJSON floor, cell for cell."""
    from deeplocnet.android_stub.floor_map import main
    from deeplocnet.sites.floorplans import floor_map_from_geojson

    out = tmp_path / "floor_map.npz"
    assert main([str(DEMO), "--out", str(out)]) == 0
    assert_same_map(floor_map_from_geojson(DEMO), load_floor_map(out))
    assert out.stat().st_size < 20_000           # 883 x 1200 cells: 1 bit each, then DEFLATE


def test_cli_bad_source_is_one_line(tmp_path: Path) -> None:
    for src in (tmp_path / "nothing", tmp_path):  # not a floor folder / a folder without floor_info.json
        res = subprocess.run([sys.executable, "-m", "deeplocnet.android_stub.floor_map", str(src),
                              "--out", str(tmp_path / "o.npz")], capture_output=True, text=True)
        assert res.returncode == 2, res.stderr
        assert len(res.stderr.strip().splitlines()) == 1 and str(src) in res.stderr
    assert not (tmp_path / "o.npz").exists()


def test_loading_needs_numpy_only(tmp_path: Path) -> None:
    save_floor_map(FloorMap(np.zeros((4, 4), bool), resolution=1.0), tmp_path / "m.npz")
    code = ("import json, sys\nfrom deeplocnet.runtime.floormap_file import load_floor_map\n"
            f"load_floor_map({str(tmp_path / 'm.npz')!r})\n"
            "print(json.dumps(sorted(sys.modules)))\n")
    mods = json.loads(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                     check=True).stdout)
    above = [m for m in mods if m.startswith("deeplocnet.") and not m.startswith("deeplocnet.runtime")]
    assert above == [] and "matplotlib" not in mods and "PIL" not in mods


def _write(path: Path, **arrays: np.ndarray) -> Path:
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)
    return path


def _good(h: int = 3, w: int = 4) -> dict[str, np.ndarray]:
    occ = np.zeros((h, w), bool)
    return {"occupied_bits": np.packbits(occ.ravel()), "shape": np.array([h, w], dtype=np.int64),
            "resolution": np.array(0.5), "origin": np.zeros(2), "rotation": np.array(0.0),
            "meta": np.array(json.dumps({"schema": SCHEMA, "kind": KIND}))}


def test_a_hand_written_file_loads(tmp_path: Path) -> None:
    fm = load_floor_map(_write(tmp_path / "ok.npz", **_good()))
    assert fm.shape == (3, 4) and fm.n_free == 12


@pytest.mark.parametrize(("change", "message"), [
    ({"meta": None}, "field 'meta' is missing"),
    ({"meta": np.array(b"x")}, "field 'meta' has"),
    ({"meta": np.array("{")}, "field 'meta' is not valid JSON"),
    ({"meta": np.array("[1]")}, "field 'meta' is not a JSON object"),
    ({"meta": np.array(json.dumps({"schema": 2, "kind": KIND}))}, "schema == 2"),
    ({"meta": np.array(json.dumps({"schema": 1, "kind": "lut"}))}, "kind == 'lut'"),
    ({"rotation": None}, "field 'rotation' is missing"),
    ({"occupied_bits": np.zeros(2, dtype=np.int32)}, "field 'occupied_bits' has dtype int32"),
    ({"occupied_bits": np.zeros(5, dtype=np.uint8)}, "field 'occupied_bits' has uint8 (5,)"),
    ({"shape": np.array([3.0, 4.0])}, "field 'shape' has dtype float64"),
    ({"shape": np.array([0, 4])}, "field 'shape' == [0, 4]"),
    ({"shape": np.array([3, 4, 1])}, "field 'shape' == [3, 4, 1]"),
    ({"shape": np.array([MAX_CELLS, 2])}, "H * W <= 100_000_000"),
    ({"resolution": np.array([0.5, 0.5])}, "field 'resolution' has shape (2,)"),
    ({"resolution": np.array(-1.0)}, "field resolution == -1.0"),
    ({"resolution": np.array(np.nan)}, "field resolution == nan"),
    ({"origin": np.zeros(3)}, "field 'origin' has shape (3,)"),
    ({"origin": np.array([np.inf, 0.0])}, "origin"),
    ({"rotation": np.array(np.inf)}, "rotation == inf"),
    ({"occupied_bits": np.packbits(np.ones(12, bool))}, "all 12 cells are occupied"),
])
def test_bad_fields_are_refused_naming_file_and_field(tmp_path: Path, change: dict[str, object],
                                                        message: str) -> None:
    arrays = {**_good(), **change}
    path = _write(tmp_path / "bad.npz", **{k: v for k, v in arrays.items() if v is not None})
    with pytest.raises(ValueError) as exc:
        load_floor_map(path)
    assert message in str(exc.value) and str(path) in str(exc.value)


def test_not_a_file_or_not_an_archive(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="no such file"):
        load_floor_map(tmp_path / "missing.npz")
    (tmp_path / "text.npz").write_text("hello")
    with pytest.raises(ValueError, match="not a readable .npz file"):
        load_floor_map(tmp_path / "text.npz")
    np.save(tmp_path / "bare.npy", np.zeros(3))
    with pytest.raises(ValueError, match="not a readable .npz file"):
        load_floor_map(tmp_path / "bare.npy")
    good = _write(tmp_path / "good.npz", **_good())
    (tmp_path / "cut.npz").write_bytes(good.read_bytes()[:-40])
    with pytest.raises(ValueError, match="cut.npz"):
        load_floor_map(tmp_path / "cut.npz")


def test_pickles_and_bombs_are_refused(tmp_path: Path) -> None:
    arrays = {**_good(), "origin": np.array([0.0, 0.0], dtype=object)}
    with open(tmp_path / "pickled.npz", "wb") as fh:
        np.savez(fh, **arrays)
    with pytest.raises(ValueError, match="holds pickled objects"):
        load_floor_map(tmp_path / "pickled.npz")
    # an entry declaring 20 MB (zeros: a few KB compressed) is refused before anything is read
    buf = io.BytesIO()
    np.lib.format.write_array(buf, np.zeros(20_000_000, dtype=np.uint8))
    with zipfile.ZipFile(tmp_path / "bomb.npz", "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("occupied_bits.npy", buf.getvalue())
    assert (tmp_path / "bomb.npz").stat().st_size < 100_000
    with pytest.raises(ValueError, match="declare 20_000_128 bytes uncompressed"):
        load_floor_map(tmp_path / "bomb.npz")


def test_save_refuses_what_is_not_a_floor_map(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="fm == "):
        save_floor_map(np.zeros((3, 3), bool), tmp_path / "x.npz")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="source == 3"):
        save_floor_map(FloorMap(np.zeros((3, 3), bool), resolution=1.0), tmp_path / "x.npz",
                       source=3)  # type: ignore[arg-type]
