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
