"""The paper's Table II grid: (dim, algo, mode) cells x trials, spread over processes or Ray.

    cells = grid_cells(dims=(2, 3), algos=("pf", "fastslam"), modes=("nc", "hc", "sc"))
    runs = run_grid(layout, ini, base_cfg, cells, trials=50, seed=1, model="default", jobs=2)
    summary = summarise(runs)                      # per cell: mean, median, std, CRLB, ...
    print(markdown_table(summary))

Each task is one (cell, trial) (``deeplocnet.executor``: local processes or
Ray). Workers load the layout, radio model and classifier once (``_init``)
and keep a world per dimension. Trial ``k`` is the same walk and RSSI in every
cell of a dimension (see ``localize``), so cells are compared on paired
trials. Progress goes to stderr (tqdm).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from deeplocnet.executor import Executor, run_tasks
from deeplocnet.experiments.localize import LocalizeConfig, TrialResult, World, make_world, run_trial
from deeplocnet.experiments.localize_models import resolve_classifier
from deeplocnet.output import jsonable, md_table
from deeplocnet.runtime import Classifier
from deeplocnet.runtime.algorithms import ALGOS

__all__ = ["PAPER_TABLE2", "Cell", "grid_cells", "json_clean", "markdown_table", "paper_comparable",
           "run_grid", "summarise"]

# Table II of the paper, metres (their single-trial caption notwithstanding: means of 50 trials)
PAPER_TABLE2: dict[tuple[int, str, str], float] = {
    (2, "pf", "nc"): 6.3581, (2, "pf", "hc"): 1.8491, (2, "pf", "sc"): 1.5912,
    (2, "fastslam", "nc"): 6.9249, (2, "fastslam", "hc"): 1.9071, (2, "fastslam", "sc"): 1.8169,
    (3, "pf", "nc"): 8.6115, (3, "pf", "hc"): 2.2447, (3, "pf", "sc"): 2.4827,
    (3, "fastslam", "nc"): 10.7775, (3, "fastslam", "hc"): 3.5645, (3, "fastslam", "sc"): 3.3193,
}
ALGO_LABEL = {"pf": "PF", "fastslam": "FS"}


@dataclass(frozen=True)
class Cell:
    dim: int
    algo: str
    mode: str

    @property
    def key(self) -> tuple[int, str, str]:
        return (self.dim, self.algo, self.mode)

    @property
    def label(self) -> str:
        return f"{self.dim}D {ALGO_LABEL[self.algo]}-{self.mode.upper()}"


def grid_cells(dims: tuple[int, ...] = (2, 3), algos: tuple[str, ...] = ALGOS,
               modes: tuple[str, ...] = ("nc", "hc", "sc")) -> list[Cell]:
    return [Cell(d, a, m) for d in dims for a in algos for m in modes]


# -- worker side ------------------------------------------------------------------
_W: dict[str, Any] = {}


def _init(layout: str, ini: str, base: LocalizeConfig, model: str | None, need_clf: bool) -> None:
    _W.clear()
    _W.update(layout=layout, ini=ini, base=base, worlds={})
    _W["clf"], _W["clf_text"] = resolve_classifier(model, needed=need_clf)


def _world(dim: int) -> World:
    worlds: dict[int, World] = _W["worlds"]
    if dim not in worlds:
        worlds[dim] = make_world(_W["layout"], _W["ini"], _W["base"].with_(dim=dim))
    return worlds[dim]


def _task(args: tuple[Cell, int, int, bool]) -> tuple[Cell, int, dict[str, Any]]:
    cell, trial, seed, keep = args
    cfg: LocalizeConfig = _W["base"].with_(dim=cell.dim, algo=cell.algo, mode=cell.mode)
    clf: Classifier | None = _W["clf"]
    res = run_trial(_world(cell.dim), cfg, trial=trial, seed=seed, classifier=clf)
    return cell, trial, _pack(res, keep)


def _pack(res: TrialResult, keep: bool) -> dict[str, Any]:
    out: dict[str, Any] = {"rmse_m": res.rmse_m, "crlb_m": res.crlb_m, "pcrlb_m": res.pcrlb_m,
                           "crlb_finite_share": res.crlb_finite_share,
                           "n_heard_mean": res.n_heard_mean,
                           "ap_error_prior_m": res.ap_error_prior_m,
                           "ap_error_final_m": res.ap_error_final_m}
    if keep:  # arrays only for the runs we draw
        out.update(errors_m=res.errors_m, estimate=res.estimate, truth=res.truth,
                   ap_estimates=res.ap_estimates, ap_prior=res.ap_prior)
    return out


# -- driver -------------------------------------------------------------------------
def run_grid(
    layout: str, ini: str, base: LocalizeConfig, cells: list[Cell], *, trials: int, seed: int,
    model: str | None = None, jobs: int = 2, keep_trials: tuple[int, ...] = (0,),
    progress: bool = True, executor: Executor | None = None,
) -> dict[tuple[int, str, str], list[dict[str, Any]]]:
    """Run every (cell, trial); returns per-cell lists of per-trial dicts, in trial order.

    The tasks run on ``executor`` (default: ``jobs`` local processes); a trial's
    result depends on (``seed``, trial) only, not on where it ran.
    """
    if not (isinstance(trials, int) and trials >= 1):
        raise ValueError(f"trials == {trials!r}, must be an integer >= 1")
    if not (isinstance(jobs, int) and jobs >= 1):
        raise ValueError(f"jobs == {jobs!r}, must be an integer >= 1")
    if not cells:
        raise ValueError("no cells to run")
    for p in (layout, ini):
        if not os.path.isfile(p):
            raise OSError(f"file {p!r} does not exist")
    need_clf = any(c.mode != "nc" for c in cells)
    resolve_classifier(model, needed=need_clf)      # fail fast, in this process, with one line
    tasks = [(c, k, seed, k in keep_trials) for c in cells for k in range(trials)]
    out: dict[tuple[int, str, str], list[dict[str, Any]]] = {c.key: [{}] * trials for c in cells}
    # absolute paths: a Ray worker need not share the driver's working directory
    clf = os.path.abspath(model) if model and os.path.isfile(model) else model
    init_args = (os.path.abspath(layout), os.path.abspath(ini), base, clf, need_clf)
    ids = [f"{c.label} trial {k}" for c, k, _, _ in tasks]
    for cell, k, r in run_tasks(_task, tasks, executor or Executor(jobs=jobs), ids=ids, init=_init,
                                init_args=init_args, progress=progress, unit="trial"):
        out[cell.key][k] = r
    return out


# -- summaries ------------------------------------------------------------------------
def paper_comparable(layout_name: str, cfg: LocalizeConfig) -> bool:
    """Table II applies to the Office under the paper preset (with or without odometry noise)."""
    return layout_name == "TA-Office" and cfg.preset == "paper"


def json_clean(obj: Any) -> Any:
    """``obj`` as plain JSON types (NaN/inf as None): :func:`deeplocnet.output.jsonable`."""
    return jsonable(obj)


def summarise(runs: dict[tuple[int, str, str], list[dict[str, Any]]], *,
              paper: bool = True) -> dict[str, dict[str, Any]]:
    """Per cell: RMSE mean / median / std / per-trial, CRLB, ratio, paper's number, AP errors.

    ``paper`` False leaves ``paper_rmse_m`` None (Table II is the Office in the paper's setting).
    """
    out: dict[str, dict[str, Any]] = {}
    for key, rows in runs.items():
        rmse = np.array([r["rmse_m"] for r in rows])
        crlb = np.array([r["crlb_m"] for r in rows])
        fin = np.isfinite(crlb)
        cell = Cell(*key)
        s: dict[str, Any] = {
            "dim": key[0], "algo": key[1], "mode": key[2],
            "rmse_m": {"mean": float(rmse.mean()), "median": float(np.median(rmse)),
                       "std": float(rmse.std(ddof=1)) if rmse.size > 1 else 0.0,
                       "per_trial": [round(float(v), 4) for v in rmse]},
            "crlb_m": float(crlb[fin].mean()) if fin.any() else math.inf,
            "rmse_over_crlb": float(np.mean(rmse[fin] / crlb[fin])) if fin.any() else math.nan,
            "pcrlb_m": float(np.mean([r["pcrlb_m"] for r in rows])),
            # undefined when the bound is 0 (exact odometry from a known start)
            "rmse_over_pcrlb": (float(np.mean([r["rmse_m"] / r["pcrlb_m"] for r in rows]))
                                if all(r["pcrlb_m"] > 0 for r in rows) else math.nan),
            "paper_rmse_m": PAPER_TABLE2.get(key) if paper else None,
            "n_heard_mean": float(np.mean([r["n_heard_mean"] for r in rows])),
        }
        if key[1] == "fastslam":
            s["ap_error_m"] = {"prior": float(np.mean([r["ap_error_prior_m"] for r in rows])),
                               "final": float(np.mean([r["ap_error_final_m"] for r in rows]))}
        out[cell.label] = s
    return out


def _fmt(v: float | None, nd: int = 2) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if not math.isfinite(v):
        return "inf"
    return f"{v:.{nd}f}"


def markdown_table(summary: dict[str, dict[str, Any]], *, n_trials: int | None = None,
                   with_paper: bool = True) -> str:
    """Ours (mean, median, std) beside the paper's mean, RMSE/CRLB, and SC's gain over NC.

    ``with_paper`` False blanks the paper's columns (another preset is not its setting).
    """
    header = ["cell", "ours mean", "median", "std", "paper", "ours / paper", "NC / this", "CRLB",
              "RMSE/CRLB", "PCRLB", "RMSE/PCRLB", "AP err prior -> final"]
    rows = []
    for label, s in summary.items():
        r = s["rmse_m"]
        paper = s["paper_rmse_m"] if with_paper else None
        nc_label = label.rsplit("-", 1)[0] + "-NC"
        nc = summary.get(nc_label, {}).get("rmse_m", {}).get("mean")
        gain = f"{nc / r['mean']:.1f}x" if nc is not None and s["mode"] != "nc" else "-"
        ap = s.get("ap_error_m")
        ap_txt = f"{ap['prior']:.2f} -> {ap['final']:.2f}" if ap else "-"
        rows.append([label, f"**{_fmt(r['mean'])}**", _fmt(r["median"]), _fmt(r["std"]), _fmt(paper),
                     _fmt(r["mean"] / paper) if paper else "-", gain, _fmt(s["crlb_m"]),
                     _fmt(s["rmse_over_crlb"]), _fmt(s["pcrlb_m"]), _fmt(s["rmse_over_pcrlb"], 1), ap_txt])
    lines = [md_table(header, rows)]
    if n_trials is not None:
        lines.append(f"\nRMSE in metres over {n_trials} trials per cell "
                     "(paired: the same walks in every cell).")
    return "\n".join(lines)
