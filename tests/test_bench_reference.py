"""The baselines and candidates compute what they claim (no timing here)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from deeplocnet.bench import models
from deeplocnet.bench.reference import ReferenceFilter
from deeplocnet.bench.scenario import Scenario, make_scenario
from deeplocnet.runtime import Classifier


@pytest.fixture(scope="module")
def lut(tmp_path_factory: pytest.TempPathFactory) -> Classifier:
    d = Path(tmp_path_factory.mktemp("lut"))
    model = models.write_model(models.random_network(), d / "model.npz")
    return Classifier.load(models.write_lut(model, d / "lut.npz", nodes=64))


def _clean_walk() -> Scenario:
    """The benchmark's walk with noise-free free-space RSSI: a filter must track it."""
    from deeplocnet.runtime import RangingModel

    sc = make_scenario(n_aps=12, dim=2, n_steps=30, seed=4)
    truth = sc.start + np.cumsum(sc.deltas, axis=0)
    rssi = RangingModel().rssi(np.linalg.norm(truth[:, None] - sc.aps[None], axis=2))
    return Scenario(sc.aps, sc.start, sc.deltas, rssi)


@pytest.mark.parametrize("slam", [False, True])
def test_reference_filter_tracks_a_clean_walk(lut: Classifier, slam: bool) -> None:
    sc = _clean_walk()
    ref = ReferenceFilter(sc.aps, n_particles=1500, mode="nc", classifier=lut, slam=slam,
                          initial_position=sc.start, seed=0)
    pos = sc.start.copy()
    for i in range(30):
        delta, rssi = sc.step(i)
        pos += delta
        ref.predict(delta)
        ref.update(rssi)
        assert np.all(np.isfinite(ref.estimate()))
    assert np.linalg.norm(ref.estimate() - pos) < 2.0


@pytest.mark.parametrize("mode, name", [("sc", "per_ap"), ("mix", "learned_q")])
def test_candidate_step_rows_run_both_configs(mode: str, name: str) -> None:
    from deeplocnet.bench.candidates import step_rows

    shipped = Classifier.load_default()
    assert shipped.nlos_range is not None  # the learned q rows need the shipped file's model
    (row,) = step_rows("fs", 200, 8, 2, shipped, rounds=2, mode=mode)
    assert row["id"] == f"step.fs.{mode}.2d.n200.m8.{name}"
    assert 1.0 <= row["ess_runtime"] <= 200 and 1.0 <= row["ess_candidate"] <= 200
    assert row["runtime_ms"] > 0 and row["candidate_ms"] > 0


def test_former_lut_layout_gives_the_runtime_values(lut: Classifier) -> None:
    """The dr_major row's baseline (the former de-major path, np.log1p) and the runtime (log(1 + d)
    since issue 17) agree to float32 rounding."""
    from deeplocnet.bench.candidates import layout_rows

    (row,) = layout_rows(lut, 7, 300, rounds=2)
    assert row["max_abs_diff"] <= 2e-6 and row["id"] == "lut.rows.m7.n300.dr_major"
