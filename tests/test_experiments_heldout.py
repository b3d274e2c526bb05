"""experiments.heldout's command line: several presets side by side, bad presets refused."""

from __future__ import annotations

import pytest

from deeplocnet.experiments.heldout import main, markdown


@pytest.mark.parametrize("preset", ["fast", "realistic,realistic", "", "paper,nope"])
def test_bad_preset_lists_are_refused(preset: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--fold-dir", "a=/nonexistent", "--layouts", "/nonexistent", "--preset", preset])
    assert exc.value.code == 2
    assert "--preset" in capsys.readouterr().err


def test_markdown_compares_preset_columns() -> None:
    per_trial = {"a": [2.0, 3.0, 4.0], "b": [1.0, 2.0, 3.0]}
    table = {"X": {f"r {p}": {"2D PF-HC": {"rmse_m": {"mean": sum(v) / 3, "per_trial": v}}}
                   for p, v in (("realistic-nomap", per_trial["a"]), ("realistic", per_trial["b"]))}}
    md = markdown(table, ["r realistic-nomap", "r realistic"])
    assert "| X | 2D PF-HC | 3.00 | 2.00 | -1.00 (-1.00, -1.00) |" in md
