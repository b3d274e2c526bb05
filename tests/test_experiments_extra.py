"""Supplementary-table helpers: paired comparisons and splicing tables into RESULTS.md."""

from __future__ import annotations

import pytest

from deeplocnet.experiments.extra import paired, paired_markdown, splice


def _cell(mode: str, values: list[float]) -> dict[str, object]:
    return {"mode": mode, "rmse_m": {"per_trial": values}}


def test_paired_difference_and_interval() -> None:
    cells = {"2D PF-MIX": _cell("mix", [1.0, 2.0, 3.0, 4.0]),
             "2D PF-SC": _cell("sc", [2.0, 3.0, 4.0, 5.0]),
             "2D FS-SC": _cell("sc", [1.0, 1.0, 1.0, 1.0])}        # no FS-MIX: no FS row
    rows = paired(cells, "mix", "sc")
    assert len(rows) == 1
    r = rows[0]
    assert r["cell"] == "2D PF" and r["mean_diff"] == pytest.approx(-1.0)
    assert r["ci95"] == pytest.approx([-1.0, -1.0])               # every trial differs by exactly 1
    assert r["a_better_share"] == 1.0 and r["n"] == 4
    assert "| 2D PF | 2.50 | 3.50 | -1.00" in paired_markdown(rows)


def test_splice_replaces_only_marked_blocks() -> None:
    doc = "a\n<!-- BEGIN t -->\nold\n<!-- END t -->\nb\n"
    out = splice(doc, {"t": "new table"})
    assert out == "a\n<!-- BEGIN t -->\nnew table\n<!-- END t -->\nb\n"
    assert splice(out, {"t": "new table"}) == out                  # idempotent
    with pytest.raises(ValueError, match="BEGIN x"):
        splice(doc, {"x": "y"})


def test_heldout_runs_each_fold_model_in_its_own_layouts(shared_data, tmp_path, capsys) -> None:
    pytest.importorskip("torch")
    import shutil

    from deeplocnet.experiments.heldout import main
    from deeplocnet.train.checkpoint import save_checkpoint
    from deeplocnet.train.crossval import layout_folds
    from deeplocnet.train.synthetic import separable_pairs
    from deeplocnet.train.trainer import train_classifier

    layouts = tmp_path / "layouts"
    layouts.mkdir()
    for name in ("TA-Office", "defstr"):                    # two layouts, two folds
        for ext in (".lay", ".ini"):
            shutil.copy(shared_data / "layouts" / (name + ext), layouts)
    assert layout_folds(["TA-Office", "defstr"], 2) == [["TA-Office"], ["defstr"]]
    ckpt = train_classifier(separable_pairs(n=2000, seed=1), arch="tiny", seed=0, epochs=2,
                            progress=False)
    for recipe in ("a", "b"):
        (tmp_path / recipe).mkdir()
        for k in (0, 1):
            save_checkpoint(ckpt, tmp_path / recipe / f"tiny_fold{k}.pt")
    out = tmp_path / "out"
    rc = main(["--fold-dir", f"a={tmp_path / 'a'}", "--fold-dir", f"b={tmp_path / 'b'}",
               "--layouts", str(layouts), "--folds", "2", "--only", "TA-Office", "--algos", "pf",
               "--modes", "hc", "--trials", "2", "--jobs", "1", "--lut-grid", "33", "--out", str(out)])
    assert rc == 0
    assert sorted(p.name for p in out.iterdir()) == ["heldout.json", "heldout.md", "lut_a_fold0.npz",
                                                     "lut_b_fold0.npz"]
    md = (out / "heldout.md").read_text()
    assert "| TA-Office | 2D PF-HC |" in md and "+0.00 (+0.00, +0.00)" in md   # same model: no difference
    assert "defstr" not in md
