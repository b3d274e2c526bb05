"""experiments/survey_sweep.py: the sizes it takes and the table it writes (the sweep itself is
evaluate_traces, tested in tests/test_experiments_traces.py)."""

from __future__ import annotations

import pytest

from deeplocnet.experiments import survey_sweep as ss


def test_sizes_and_bad_sizes(capsys: pytest.CaptureFixture[str]) -> None:
    from deeplocnet.experiments.cli_evaluate_traces import survey_size

    assert survey_size("all") is None and survey_size("5") == 5
    with pytest.raises(SystemExit) as exc:
        ss.main(["--floor", "x", "--sizes", "0", "--out", "y"])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "argument --sizes: '0': must be an integer >= 1 or 'all'" in err


def test_markdown_ratio_is_the_best_filter_over_wknn() -> None:
    def s(mean: float) -> dict[str, float]:
        return {"mean_m": mean, "median_m": mean - 1}
    run = {"traces": 10, "waypoints": 60,
           "methods": {"wknn": s(8.0), "apmodel": s(9.0), "pf": s(4.0), "fastslam": s(3.0)}}
    md = ss.markdown({("F1", "5"): run})
    row = [r for r in md.splitlines() if r.startswith("| F1")][0]
    assert "| 5 | 10 | 60 | 8.00 / 7.00 | 9.00 / 8.00 | 4.00 / 3.00 | 3.00 / 2.00 | 0.38 |" in row


def test_a_method_that_did_not_run_is_a_dash() -> None:
    run = {"traces": 3, "waypoints": 9, "methods": {"wknn": {"mean_m": None, "median_m": None},
                                                   "pf": {"mean_m": 4.0, "median_m": 3.0}}}
    row = [r for r in ss.markdown({("X", "5"): run}).splitlines() if r.startswith("| X")][0]
    assert row == "| X | 5 | 3 | 9 | - | - | 4.00 / 3.00 | - | - |"


def test_a_missing_floor_is_one_line(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = ss.main(["--floor", str(tmp_path / "nope"), "--sizes", "5", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert rc != 0 and "nope" in err and "\n" not in err, err
