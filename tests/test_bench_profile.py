"""bench.profile's ``--parts`` table: every part is timed, and the wrappers leave the filter as it was."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from deeplocnet.bench import models
from deeplocnet.bench.profile import main, parts_table
from deeplocnet.bench.scenario import make_scenario
from deeplocnet.bench.suite_filters import make_filter
from deeplocnet.bench.suite_real import floor_map, make_real_filter
from deeplocnet.runtime import Classifier, db_likelihood


@pytest.fixture(scope="module")
def lut(tmp_path_factory: pytest.TempPathFactory) -> Classifier:
    d = Path(tmp_path_factory.mktemp("lut"))
    model = models.write_model(models.random_network(), d / "model.npz")
    return Classifier.load(models.write_lut(model, d / "lut.npz", nodes=64))


def _table(text: str) -> dict[str, tuple[float, float, int]]:
    rows = {}
    for line in text.splitlines()[1:-1]:
        label, median, mean, calls = line.rsplit(None, 3)
        rows[label.strip()] = (float(median), float(mean), int(calls))
    return rows


@pytest.mark.parametrize("real", [False, True])
def test_parts_table_times_each_part_and_unwraps(lut: Classifier, real: bool) -> None:
    sc = make_scenario(6, 2)
    f = (make_real_filter("pf", sc, 300, "sc", lut, floor_map()) if real
         else make_filter("pf", sc, 300, "sc", lut))
    functions = (db_likelihood.residual, db_likelihood.loglik, db_likelihood._mixture)
    rows = _table(parts_table(f, sc, steps=6))
    want = {"step", "predict", "update", "predict, rest", "u: distances", "u: p_los: classifier",
            "u: weigh + normalise", "u: rest (checks, settle, ...)"}
    if real:
        want |= {"segment_blocked", "pose walk (draws, trig)", "u: residual", "u: loglik (all)",
                 "u: loglik: mixture", "u: p_los (all)"}
    assert want <= set(rows)
    assert rows["step"][2] == rows["update"][2] == 6
    for median, mean, _ in rows.values():
        assert mean >= 0 and np.isfinite(median)
    parts = sum(rows[k][1] for k in rows if k.startswith("u: ") and k.count(":") == 1)
    assert parts == pytest.approx(rows["update"][1], rel=0.05, abs=2e-3)   # the split adds up
    # the wrappers are gone: the filter's and the module's own functions again
    assert "_distances" not in vars(f) and "p_los" not in vars(f.classifier)
    assert (db_likelihood.residual, db_likelihood.loglik, db_likelihood._mixture) == functions


def test_parts_cli_refuses_real_3d() -> None:
    assert main(["pf", "--real", "--dim", "3", "--parts", "--steps", "1"]) != 0
