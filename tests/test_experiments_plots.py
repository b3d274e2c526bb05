"""Trajectory plots: the layout's own name in the title, axes in metres covering all drawn."""

from __future__ import annotations

import numpy as np

from deeplocnet.experiments import plots
from deeplocnet.sim.layout import load_layout
from deeplocnet.sim.office import office_files


def test_extent_covers_every_point_and_skips_nan() -> None:
    (x0, x1), (y0, y1) = plots._extent([np.array([[0.0, 0.0], [10.0, 5.0]]),
                                        np.array([[-7.0, 2.0, 1.0], [np.nan, 99.0, 0.0]]), None])
    assert (x0, x1, y0, y1) == (-8.0, 11.0, -1.0, 6.0)


def test_trajectory_plot_shows_priors_outside_the_plan(tmp_path, monkeypatch) -> None:
    lay = load_layout(*office_files())
    truth = np.column_stack([np.linspace(2, 30, 10), np.linspace(2, 12, 10), np.zeros(10)])
    prior = np.array([[-9.0, 30.0], [55.0, -6.0]])  # far outside the 40 x 15 m plan
    row = {"truth": truth, "estimate": truth + 0.3, "rmse_m": 0.42, "ap_prior": prior,
           "ap_estimates": prior + 1.0}
    runs = {(2, "fastslam", "sc"): [row], (2, "pf", "sc"): [{k: row[k] for k in ("truth", "estimate",
                                                                                 "rmse_m")}]}
    seen = {}
    real_save = plots._save

    def grab(fig, path):
        seen["axes"] = [(ax.get_xlim(), ax.get_ylim(), ax.get_title(), ax.get_xlabel(), ax.get_ylabel())
                        for ax in fig.axes]
        return real_save(fig, path)

    monkeypatch.setattr(plots, "_save", grab)
    plots.trajectory_plot(lay, runs, tmp_path / "t.png", dim=2)
    for (xl, yl), title, xlab, ylab in ((a[:2], a[2], a[3], a[4]) for a in seen["axes"]):
        assert xl[0] <= -9.0 and xl[1] >= 56.0 and yl[0] <= -6.0 and yl[1] >= 31.0
        assert "TA-Office" in title and xlab == "x (m)" and ylab == "y (m)"
