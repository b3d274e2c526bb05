"""runtime/fingerprints.py: the fingerprint file, the query row and the start density.

The WKNN arithmetic itself is checked against a brute-force reference in
tests/test_experiments_traces.py (experiments.wknn.WKNN is this class plus the survey reader);
the sparse file's round trip and its left-out-BSSID column in tests/test_experiments_phone_demo.py.
"""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

import numpy as np
import pytest

from deeplocnet.runtime.fingerprints import (
    FP_OUTLIER,
    FP_STD_M,
    MIN_HEARD,
    REST_COLUMN,
    Fingerprints,
    StartDensity,
    start_area_m2,
)

VOCAB = [f"aa:bb:cc:dd:ee:{i:02x}" for i in range(6)]


def small(k: int = 2) -> Fingerprints:
    rng = np.random.default_rng(0)
    fp = rng.integers(-90, -40, (8, 6)).astype(float)
    fp[rng.random(fp.shape) < 0.3] = np.nan
    return Fingerprints(fp, rng.uniform(0, 30, (8, 2)), VOCAB, k=k)


def test_query_row_from_a_scan_dict() -> None:
    fps = small()
    q = fps.query({"AA:BB:CC:DD:EE:01": -50.0, "aa:bb:cc:dd:ee:04": -70.0, "11:22:33:44:55:66": -40.0,
                   "aa:bb:cc:dd:ee:05": float("nan")})
    assert q.shape == (1, 6)
    np.testing.assert_array_equal(np.isfinite(q[0]), [False, True, False, False, True, False])
    assert q[0, 1] == -50.0 and q[0, 4] == -70.0


def test_start_density_against_a_loop() -> None:
    fps = small(k=5)
    q = np.full((2, 6), np.nan)
    q[0, :4] = [-50, -60, -70, -80]
    q[1, :MIN_HEARD - 1] = -50                   # too few heard: not placeable
    area = 900.0
    dens = StartDensity(fps, q, area)
    assert dens.placeable.tolist() == [True, False]
    xy = np.array([[3.0, 4.0], [20.0, 10.0], [-50.0, 0.0]])
    pos, w, _ = fps.neighbours(q[:1], 10)
    for i, p in enumerate(xy):
        kern = sum(wj * np.exp(-0.5 * np.sum((p - pj) ** 2) / FP_STD_M**2) / (2 * np.pi * FP_STD_M**2)
                   for pj, wj in zip(pos[0], w[0], strict=True))
        ref = np.log((1 - FP_OUTLIER) * kern + FP_OUTLIER / area)
        assert dens.log_density(0, xy)[i] == pytest.approx(ref, rel=1e-12)
    with pytest.raises(ValueError, match="area_m2"):
        StartDensity(fps, q, 0.0)


def test_start_area_is_the_free_cells_or_the_box() -> None:
    from deeplocnet.runtime import FloorMap

    occ = np.zeros((10, 20), dtype=bool)
    occ[:, :5] = True                            # 150 free cells of 0.5 m
    fm = FloorMap(occ, resolution=0.5, origin=(0.0, 0.0))
    assert start_area_m2(fm, [[0, 0], [99, 99]]) == pytest.approx(150 * 0.25)
    assert start_area_m2(None, [[1.0, 2.0], [11.0, 7.0]]) == 50.0


def test_save_load_and_a_rest_column_cannot_be_saved_again(tmp_path: Path) -> None:
    fps = small()
    fps.save(tmp_path / "a.npz", ["t1"])
    back = Fingerprints.load(tmp_path / "a.npz")
    np.testing.assert_array_equal(back.fingerprints, fps.fingerprints)
    assert back.vocab == fps.vocab and back.k == fps.k
    fps.save(tmp_path / "b.npz", keep=set(VOCAB[:3]))
    part = Fingerprints.load(tmp_path / "b.npz")
    assert part.vocab[-1] == REST_COLUMN
    with pytest.raises(ValueError, match="already stand in"):
        part.save(tmp_path / "c.npz")


def rewrite(src: Path, dst: Path, **changes: object) -> Path:
    with np.load(src, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    arrays.update(changes)
    for k in [k for k, v in changes.items() if v is None]:
        del arrays[k]
    np.savez(dst, **arrays)
    return dst


@pytest.mark.parametrize("change, words", [
    ({"vocab": None}, "field 'vocab' is missing"),
    ({"positions": np.zeros((3, 3))}, "field 'positions'"),
    ({"heard_bits": np.zeros(1, np.uint8)}, "field 'heard_bits' has 1 bytes"),
    ({"rssi_dbm": np.zeros(2, np.int8)}, "field 'rssi_dbm' has 2 readings"),
    ({"rssi_dbm": np.zeros(2, np.float32)}, "field 'rssi_dbm' has float32"),
    ({"k": np.array(0, np.int32)}, "k == 0"),
    ({"missing_dbm": np.array(np.inf)}, "missing_dbm == inf"),
    ({"vocab": np.array([1, 2])}, "field 'vocab' has int"),
])
def test_bad_files_name_the_file_and_field(tmp_path: Path, change: dict[str, object], words: str) -> None:
    good = tmp_path / "good.npz"
    small().save(good)
    bad = rewrite(good, tmp_path / "bad.npz", **change)
    with pytest.raises(ValueError, match="bad.npz") as exc:
        Fingerprints.load(bad)
    assert words in str(exc.value), exc.value


def test_a_non_ascii_bssid_is_refused_by_name(tmp_path: Path) -> None:
    fps = Fingerprints(np.array([[-50.0, -60.0]]), [[0.0, 0.0]], ["aa:bb", "café"])
    with pytest.raises(ValueError, match="BSSID 'café' is not ASCII"):
        fps.save(tmp_path / "a.npz")
    assert not (tmp_path / "a.npz").exists()


def test_max_cells_refused_before_densifying(tmp_path: Path) -> None:
    small().save(tmp_path / "a.npz")
    with pytest.raises(ValueError, match="a.npz: 8 fingerprints x 6 BSSIDs is 48 readings held dense, "
                                         "at most 47"):
        Fingerprints.load(tmp_path / "a.npz", max_cells=47)
    assert Fingerprints.load(tmp_path / "a.npz", max_cells=48).fingerprints.shape == (8, 6)


def test_missing_truncated_and_pickled_files(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="nope.npz: no such file"):
        Fingerprints.load(tmp_path / "nope.npz")
    good = tmp_path / "good.npz"
    small().save(good)
    cut = tmp_path / "cut.npz"
    cut.write_bytes(good.read_bytes()[:200])
    with pytest.raises(ValueError, match="cut.npz"):
        Fingerprints.load(cut)
    pickled = tmp_path / "pickled.npz"
    buf = io.BytesIO()
    np.save(buf, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    with zipfile.ZipFile(pickled, "w") as zf:
        zf.writestr("vocab.npy", buf.getvalue())
    with pytest.raises(ValueError, match="pickled"):
        Fingerprints.load(pickled)
