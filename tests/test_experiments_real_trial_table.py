"""real_trial's markdown: the cells, the registrations and the fitted NLOS branch it names."""

from __future__ import annotations

from deeplocnet.experiments.real_trial import _markdown


def _stats(v: float) -> dict[str, float]:
    return {f"{k}_{s}": v for k in ("online_sim2", "online_se2", "smoothed_sim2", "smoothed_se2")
            for s in ("mean", "std")}


def test_markdown_names_restarts_registrations_and_branches() -> None:
    def row(algo: str, mode: str, paper: float, real: float, on_map: float) -> dict[str, object]:
        return {"algo": algo, "mode": mode, "paper": _stats(paper), "real": _stats(real),
                "real_map": _stats(on_map), "odometry_sim2": 15.6, "odometry_se2": 18.8}

    reg = {"rotation_deg": 281.0, "offset_m": [-13.9, 58.8]}
    t = {"seeds": 10, "classifier": "shipped", "rows": [row("pf", "sc", 15.0, 4.0, 1.25),
                                                        row("fastslam", "hc", 14.9, 4.1, 1.1)],
         "config_real": {"hc_nlos": "drop", "restarts": 4},
         "registrations": {"sc": {**reg, "nlos_db": [10.0, 2.0]}, "hc": {**reg, "nlos_db": None}}}
    md = _markdown(t)
    assert "seeds 0-9" in md and "the most probable of 4 restarts" in md
    assert "| PF-SC | 15.60 / 18.80 | 15.00 +- 15.00 | 4.00 +- 4.00 | 1.25 +- 1.25 |" in md
    assert "| FS-HC |" in md and "hc_nlos" not in md                       # drop: no branch line
    assert "sc: 281.0 deg, offset [-13.9, 58.8] m; hc: 281.0 deg" in md
    assert md.rstrip().endswith("sc: 10 / 2; hc: -")
    t["config_real"] = {"hc_nlos": "branch", "restarts": 1}
    assert "NLOS branch (hc_nlos branch)" in _markdown(t) and "most probable of 1 restarts" in _markdown(t)
