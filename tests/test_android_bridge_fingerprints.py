"""The bridge's unknown start with a fingerprint file is ``filter_track``'s unknown start.

The demo trace (experiments/phone_demo_data) goes through the bridge from its first line, as
an app that was not told where it is would send it: step lines and scan lines, a config with
the shipped AP map, a floor-map file and the shipped fingerprints, no ``initial_position``.
``experiments.trace_filters.filter_track`` with an unknown start on the same files (the
survey the phone demo builds) makes the same calls with the same generator, so the bridge's
scan answers are its estimates at the scans (to float rounding: the density's distances
are summed in another order). On site1/F1 folds 0-1 (PF, seed 0) that start is 4.83 m
against 6.06 m without fingerprints (android_stub/README.md); here, that the bridge runs it.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from deeplocnet.android_stub import bridge as bridge_mod
from deeplocnet.android_stub.bridge import Bridge
from deeplocnet.android_stub.floor_map import write_floor_map

DEMO = Path(__file__).resolve().parents[1] / "experiments" / "phone_demo_data"
SEED = 1
N_PARTICLES = 2000      # filter_track's 200 x UNKNOWN_PARTICLE_FACTOR


@pytest.fixture(scope="module")
def session(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    from deeplocnet.experiments.traces import steps_of
    from deeplocnet.sites.phone_trace import load_trace

    folder = tmp_path_factory.mktemp("files")
    for name in ("apmap.json", "fingerprints.npz"):
        shutil.copy(DEMO / name, folder / name)
    write_floor_map(str(DEMO), str(folder / "floor_map.npz"))
    tr = load_trace(DEMO / "trace.txt.gz")
    steps = steps_of(tr, "gyro")
    w = tr.wifi
    events: list[tuple[float, int, dict[str, Any]]] = []
    for j in range(w.n_scans):
        rows = np.flatnonzero((w.scan == j) & ~w.cached)
        results = [{"bssid": w.bssids[w.bssid[r]], "level": float(w.rssi[r])} for r in rows]
        events.append((float(w.t[j]), 1, {"type": "scan", "t": float(w.t[j]), "results": results}))
    for s in steps:
        events.append((float(s[0]), 0, {"type": "step", "t": float(s[0]), "length": float(s[1]),
                                        "heading": float(s[2])}))
    events.sort(key=lambda e: (e[0], e[1]))      # a step before a scan at the same time, as filter_track
    config = {"type": "config", "apmap": "apmap.json", "floor_map": "floor_map.npz",
              "fingerprints": "fingerprints.npz", "seed": SEED, "n_particles": N_PARTICLES}
    return {"folder": folder, "trace": tr, "steps": steps, "config": config,
            "lines": [json.dumps(e[2]) for e in events]}


def filter_track_unknown(session: dict[str, Any]) -> Any:
    from deeplocnet.experiments import trace_filters as tf
    from deeplocnet.experiments.traces import TraceEvalConfig, build_survey, floor_bounds
    from deeplocnet.experiments.wknn import WKNN
    from deeplocnet.runtime.apmap import APMap
    from deeplocnet.sites.floorplans import floor_map_from_geojson

    amap = APMap.load(DEMO / "apmap.json")
    cfg = TraceEvalConfig(methods=("pf",), start="unknown")
    survey = build_survey([], [], cfg, floor_bounds(DEMO), floor_map_from_geojson(DEMO), floor=amap.floor,
                          amap=amap)
    survey.wknn = WKNN.load(DEMO / "fingerprints.npz", k=cfg.wknn_k)
    track, _ = tf.filter_track(session["trace"], session["steps"], survey, algo="pf", start="unknown",
                               start_xy=None, n_particles=N_PARTICLES // tf.UNKNOWN_PARTICLE_FACTOR,
                               rng=np.random.default_rng(SEED))
    return track


def test_the_bridges_unknown_start_is_filter_tracks(session: dict[str, Any]) -> None:
    b = Bridge(model_dir=session["folder"])
    ok = json.loads(b.handle(json.dumps(session["config"])) or "")
    assert ok["fingerprints"] == "fingerprints.npz" and ok["n_particles"] == N_PARTICLES, ok
    answers = [json.loads(a) for a in (b.handle(x) for x in session["lines"]) if a is not None]
    assert answers and all("error" not in a for a in answers)
    track = filter_track_unknown(session)
    fixed = np.flatnonzero(np.isfinite(track.xy[:, 0]))
    first_fix = float(track.t[fixed[0]])
    compared = 0
    for a in answers:
        if a["t"] < first_fix:
            continue
        k = np.flatnonzero(track.t == a["t"])
        if k.size == 0:           # a scan filter_track has no event for: no reading it could use
            continue
        # not bit for bit: the bridge's density comes from one scan's query, filter_track's from
        # all scans' at once (another BLAS summation order, 1e-16 relative)
        np.testing.assert_allclose([a["x"], a["y"]], track.xy[k[-1]], rtol=1e-9, atol=1e-9)
        compared += 1
    assert compared >= 25, compared


def test_without_fingerprints_the_start_is_another(session: dict[str, Any]) -> None:
    """The file changes the track (it weighs the first scans), and a known start ignores it."""
    def answers(cfg: dict[str, Any]) -> list[tuple[float, float]]:
        b = Bridge(model_dir=session["folder"])
        assert "error" not in json.loads(b.handle(json.dumps(cfg)) or "")
        return [(a["x"], a["y"]) for a in (json.loads(x) for x in (b.handle(y) for y in session["lines"])
                                           if x is not None)]
    cfg = dict(session["config"])
    with_fp = answers(cfg)
    cfg.pop("fingerprints")
    assert answers(cfg) != with_fp
    known = {**cfg, "initial_position": session["trace"].waypoints[0, 1:].tolist(), "n_particles": 500}
    assert answers({**known, "fingerprints": "fingerprints.npz"}) == answers(known)


@pytest.mark.parametrize("change, words", [
    ({"fingerprints": "missing.npz"}, "is not a file in the bridge's models folder"),
    ({"fingerprints": "../fingerprints.npz"}, "is not a file in the bridge's models folder"),
    ({"fingerprints": "apmap.json"}, "is not a usable fingerprint file"),
    ({"fingerprints": "floor_map.npz"}, "field 'vocab' is missing"),
    ({"fingerprints": 7}, "must be a file name"),
])
def test_bad_fingerprint_configs_lose_nothing(session: dict[str, Any], change: dict[str, Any],
                                              words: str) -> None:
    b = Bridge(model_dir=session["folder"])
    good = json.loads(b.handle(json.dumps(session["config"])) or "")
    assert good["ok"] == "config"
    err = json.loads(b.handle(json.dumps({**session["config"], **change})) or "")
    assert "error" in err and words in err["error"], err
    assert b.config is not None and b.config.fingerprints == "fingerprints.npz"   # the session stands


def test_fingerprints_need_an_apmap_and_fit_in_memory(session: dict[str, Any],
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    b = Bridge(model_dir=session["folder"])
    aps = {"type": "config", "aps": [{"bssid": "aa:bb:cc:dd:ee:01", "x": 0, "y": 0}],
           "fingerprints": "fingerprints.npz"}
    err = json.loads(b.handle(json.dumps(aps)) or "")
    assert "fingerprints needs apmap" in err["error"], err
    monkeypatch.setattr(bridge_mod, "MAX_FINGERPRINT_CELLS", 1000)
    err = json.loads(b.handle(json.dumps(session["config"])) or "")
    assert "readings held dense, at most 1000 (memory)" in err["error"], err
