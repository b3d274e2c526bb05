"""runtime/apmap.py: round trip, lookups, the model, and bad files refused with one clear message."""

from __future__ import annotations

import json

import numpy as np
import pytest

from deeplocnet.runtime.apmap import SCHEMA, APMap


def _map(m: int = 4) -> APMap:
    rng = np.random.default_rng(0)
    return APMap(
        bssids=[f"AA:BB:CC:00:00:{i:02X}" for i in range(m)], positions=rng.uniform(0, 50, (m, 2)),
        ref_dbm=rng.uniform(-50, -30, m), exponent=rng.uniform(1.5, 4, m), residual_std_db=np.full(m, 4.0),
        count=np.arange(m) * 10, quality=["ok", "edge", "ok", "few_readings"][:m],
        freq_mhz=np.full(m, 2437.0), floor="site1/F1", frame="test frame", meta={"note": "test"},
    )


def test_round_trip(tmp_path):
    a = _map()
    p = tmp_path / "apmap.json"
    a.save(p)
    b = APMap.load(p)
    assert b.bssids == a.bssids == [f"aa:bb:cc:00:00:{i:02x}" for i in range(4)]
    np.testing.assert_allclose(b.positions, a.positions)
    np.testing.assert_allclose(b.ref_dbm, a.ref_dbm, atol=1e-4)
    np.testing.assert_allclose(b.exponent, a.exponent, atol=1e-5)
    assert b.count.tolist() == a.count.tolist() and b.quality == a.quality
    assert (b.floor, b.frame, b.meta) == ("site1/F1", "test frame", {"note": "test"})
    assert json.loads(p.read_text())["schema"] == SCHEMA


def test_index_vector_and_model():
    a = _map()
    assert a.index("AA:BB:CC:00:00:02") == 2 and a.index(" aa:bb:cc:00:00:02") == 2
    with pytest.raises(KeyError, match="zz"):
        a.index("zz")
    v = a.vector({"aa:bb:cc:00:00:01": -60.0, "AA:BB:CC:00:00:03": -70.0, "unknown": -50.0})
    assert v.shape == (4,) and v[1] == -60.0 and v[3] == -70.0 and np.isnan(v[[0, 2]]).all()
    assert a.vector_count({"aa:bb:cc:00:00:01": -60.0, "x": 1.0}) == 1
    buf = np.zeros(4)
    assert a.vector({}, out=buf) is buf and np.isnan(buf).all()
    assert a.usable.tolist() == [True, False, True, False]
    assert a.select(a.usable).bssids == [a.bssids[0], a.bssids[2]]
    # predict_dbm against the formula, one AP at a time
    xy = np.array([[1.0, 2.0], [a.positions[0, 0], a.positions[0, 1] + 0.5], [40.0, 3.0]])
    mu = a.predict_dbm(xy)
    for p in range(3):
        for j in range(4):
            d = max(float(np.hypot(*(xy[p] - a.positions[j]))), 1.0)
            assert mu[p, j] == pytest.approx(a.ref_dbm[j] - 10 * a.exponent[j] * np.log10(d))
    assert mu[1, 0] == pytest.approx(a.ref_dbm[0])  # inside the 1 m clamp
    np.testing.assert_allclose(a.predict_dbm(xy[0]), mu[0])


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.json: no such file"):
        APMap.load(tmp_path / "nope.json")


@pytest.mark.parametrize("edit, match", [
    (lambda o: "{not json", "not valid JSON"),
    (lambda o: json.dumps([1, 2]), "not a JSON object"),
    (lambda o: json.dumps({**o, "schema": 99}), "'schema' == 99, must be 1"),
    (lambda o: json.dumps({k: v for k, v in o.items() if k != "exponent"}), "'exponent' is missing"),
    (lambda o: json.dumps({**o, "ref_dbm": o["ref_dbm"][:2]}), "'ref_dbm' has shape"),
    (lambda o: json.dumps(o).replace(str(o["ref_dbm"][1]), "NaN", 1), "NaN"),
    (lambda o: json.dumps({**o, "positions": [[0, None]] * 4}), "'positions'"),
    (lambda o: json.dumps({**o, "quality": ["ok", "ok", "ok", "bad"]}), "quality == 'bad'"),
    (lambda o: json.dumps({**o, "exponent": [2, 2, -1, 2]}), "exponent == -1.0"),
    (lambda o: json.dumps({**o, "bssids": ["a", "a", "b", "c"]}), "more than once"),
])
def test_bad_files(tmp_path, edit, match):
    o = _map().to_json()
    p = tmp_path / "bad.json"
    p.write_text(edit(o))
    with pytest.raises(ValueError, match=match) as ei:
        APMap.load(p)
    assert str(p) in str(ei.value) and "\n" not in str(ei.value)


def test_nan_refused_in_constructor():
    a = _map().to_json()
    with pytest.raises(ValueError, match="'ref_dbm' holds nan at row 1"):
        APMap.from_json({**a, "ref_dbm": [-40.0, float("nan"), -40.0, -40.0]}, "x.json")
