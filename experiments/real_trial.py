"""The real robot trial's table: paper preset, real preset, real preset on the floor map.

    python -m deeplocnet.experiments.real_trial --data ../shared/data/name-building --trial trial1 \\
        --seeds 10 --out docs/results/real_trial

For each cell (PF / FastSLAM x the modes) and seed: the paper's filter (no map),
the real-data defaults without the map, and with it (``replay --map``: the AP plan
registered once per mode from the run's own data, shared by the seeds and both
algorithms, since the registration search uses fixed seeds of its own). Reports
the online (filtered) and the smoothed trajectory's ATE, Sim(2) and SE(2), mean
and std over seeds, and the odometry alone. Ground truth is used for scoring only.
Writes ``real_trial.json``, ``real_trial.md`` and ``real_trial_map.png`` (seed 0,
PF-HC over the map).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from typing import Any

import numpy as np

from deeplocnet.cli_support import guarded
from deeplocnet.experiments.localize_models import resolve_classifier
from deeplocnet.experiments.register import needs_nlos_fit, register_and_fit, registration_mode
from deeplocnet.experiments.replay import ReplayConfig, ReplayResult, load_floor_map, replay
from deeplocnet.output import md_table
from deeplocnet.runtime._base import HC_NLOS
from deeplocnet.runtime.algorithms import ALGOS
from deeplocnet.sites.registration import Registration
from deeplocnet.sites.robot_trial import Trial, load_trial

__all__ = ["building_map", "real_trial_table"]


def _stats(results: list[ReplayResult]) -> dict[str, float]:
    def pair(vals: list[float]) -> tuple[float, float]:
        a = np.asarray(vals, dtype=float)
        return round(float(a.mean()), 3), round(float(a.std()), 3)

    out: dict[str, float] = {}
    for key, vals in (("online_sim2", [r.extra["online_ate_m"] for r in results]),
                      ("online_se2", [r.extra["online_ate_se2_m"] for r in results]),
                      ("smoothed_sim2", [r.extra["smoothed_ate_m"] for r in results]),
                      ("smoothed_se2", [r.extra["smoothed_ate_se2_m"] for r in results])):
        out[f"{key}_mean"], out[f"{key}_std"] = pair([float(v) for v in vals])
    return out


def real_trial_table(trial: Trial, map_yaml: str, *, seeds: int, model: str | None, modes: tuple[str, ...],
                     log: Any = None, hc_nlos: str | None = None) -> dict[str, Any]:
    """Every cell and preset over ``seeds`` seeds; see the module docstring. ``hc_nlos`` (None:
    ReplayConfig's default) is the real preset's, with and without the map (the paper preset's
    range likelihood has no NLOS branch)."""
    real_kw: dict[str, Any] = {} if hc_nlos is None else {"hc_nlos": hc_nlos}
    clf, clf_text = resolve_classifier(model, needed=any(m != "nc" for m in modes))
    fm = load_floor_map(map_yaml)
    say = log or (lambda m: None)
    rows: list[dict[str, Any]] = []
    registrations: dict[str, Any] = {}
    t0 = time.perf_counter()
    figure: tuple[ReplayResult, Any] | None = None
    # by the mode that registers (hc: sc's): the registration, its fitted NLOS branch, seconds
    found: dict[str, tuple[Registration, tuple[float, float] | None, float]] = {}
    for mode in modes:
        key = registration_mode(mode)
        if key not in found:
            t_reg = time.perf_counter()
            reg, fitted, _ = register_and_fit(trial, fm, ReplayConfig(mode=key, **real_kw), classifier=clf)
            found[key] = (reg, fitted.nlos_db, time.perf_counter() - t_reg)
        reg, nlos, secs = found[key]
        fit_here = needs_nlos_fit(ReplayConfig(mode=mode, **real_kw))
        map_kw = {**real_kw, "nlos_db": nlos} if fit_here else real_kw
        registrations[mode] = {**reg.to_json(), "nlos_db": map_kw.get("nlos_db"), "seconds": round(secs, 1)}
        say(f"{mode}: registration {registrations[mode]}")
        for algo in ALGOS:
            row: dict[str, Any] = {"algo": algo, "mode": mode}
            for name, cfg, kw in (
                ("paper", ReplayConfig.from_preset("paper", algo=algo, mode=mode), {}),
                ("real", ReplayConfig(algo=algo, mode=mode, **real_kw), {}),
                ("real_map", ReplayConfig(algo=algo, mode=mode, **map_kw),
                 {"floor_map": fm, "registration": reg}),
            ):
                res = [replay(trial, cfg, classifier=clf, seed=s, **kw) for s in range(seeds)]
                row[name] = _stats(res)
                if (algo, mode, name) == ("pf", "hc", "real_map"):
                    figure = (res[0], reg)
                row["odometry_sim2"] = round(float(res[0].odometry_ate_m or 0.0), 3)
                row["odometry_se2"] = round(float(res[0].odometry_ate_se2_m or 0.0), 3)
                say(f"{algo}-{mode} {name}: {row[name]['online_sim2_mean']:.2f} m online, "
                    f"{row[name]['smoothed_sim2_mean']:.2f} m smoothed ({time.perf_counter() - t0:.0f} s)")
            rows.append(row)
    return {"schema": 1, "classifier": clf_text, "seeds": seeds, "map": map_yaml,
            "registrations": registrations, "rows": rows, "config_real": ReplayConfig(**real_kw).__dict__,
            "seconds": round(time.perf_counter() - t0, 1), "_figure": figure, "_map": fm, "_trial": trial}


def _figure(t: dict[str, Any], path: str) -> str | None:
    """Seed 0, PF-HC on the map: online and smoothed against the ground truth (map frame)."""
    if t["_figure"] is None:
        return None
    from deeplocnet.experiments.plots_real import map_trajectory_plot

    res, reg = t["_figure"]
    trial = t["_trial"]
    return map_trajectory_plot(
        t["_map"], {f"PF-HC online (ATE {res.extra['online_ate_m']:.2f} m)": res.online,
                    f"PF-HC smoothed (ATE {res.extra['smoothed_ate_m']:.2f} m)": res.smoothed},
        path, truth=trial.ground_truth[:, :2], aps=reg.apply(trial.ap_pos[:, :2]),
        title="real trial, PF-HC seed 0 on the laser map (map frame; AP plan registered from the run)")


def building_map(data: str) -> str:
    """The one map YAML in ``data``/map (a building folder's layout), or a ValueError saying to
    give one."""
    mdir = os.path.join(data, "map")
    found = sorted(f for f in os.listdir(mdir) if f.endswith(".yaml")) if os.path.isdir(mdir) else []
    if len(found) != 1:
        raise ValueError(f"{mdir}: expected one map .yaml, found {found}; give --map")
    return os.path.join(mdir, found[0])


def _nlos_text(nlos: Any) -> str:
    return f"{nlos[0]:g} / {nlos[1]:g}" if nlos else "-"


def _markdown(t: dict[str, Any]) -> str:
    def cell(d: dict[str, float], key: str) -> str:
        return f"{d[key + '_mean']:.2f} +- {d[key + '_std']:.2f}"

    rows = []
    for r in t["rows"]:
        m = r["real_map"]
        rows.append([f"{'FS' if r['algo'] == 'fastslam' else 'PF'}-{r['mode'].upper()}",
                     f"{r['odometry_sim2']:.2f} / {r['odometry_se2']:.2f}", cell(r["paper"], "online_sim2"),
                     cell(r["real"], "online_sim2"), cell(m, "online_sim2"), cell(m, "online_se2"),
                     cell(m, "smoothed_sim2"), cell(m, "smoothed_se2")])
    table = md_table(["cell", "odometry Sim(2) / SE(2)", "paper preset, online Sim(2)",
                      "real, no map, online Sim(2)", "real + map, online Sim(2)", "online SE(2)",
                      "smoothed Sim(2)", "smoothed SE(2)"], rows)
    lines = [f"Real trial, ATE in m, mean +- std over seeds 0-{t['seeds'] - 1}; "
             f"classifier {t['classifier']}.",
             "Online = the filter's estimate at each row; smoothed = the final particles' histories "
             f"(offline; real presets: the most probable of {t['config_real'].get('restarts', 1)} restarts). "
             "Ground truth only scores."]
    if t["config_real"].get("hc_nlos", "drop") != "drop":
        lines.append(f"Real preset's hc: a reading called NLOS on the NLOS branch (hc_nlos "
                     f"{t['config_real']['hc_nlos']}), not dropped.")
    lines += ["", table]
    lines += ["", "Registrations found (AP plan -> map, per mode): "
              + "; ".join(f"{k}: {v['rotation_deg']:.1f} deg, offset {v['offset_m']} m"
                          for k, v in t["registrations"].items()) + ".",
              "NLOS branch on the map (extra loss / std, dB; fitted by evidence, - where the mode has none): "
              + "; ".join(f"{k}: {_nlos_text(v.get('nlos_db'))}" for k, v in t["registrations"].items()), ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m deeplocnet.experiments.real_trial", description=__doc__)
    ap.add_argument("--data", required=True,
                    help="building folder: aps.csv, TRIAL/{wifi,odom,ground_truth}.csv")
    ap.add_argument("--trial", default="trial1")
    ap.add_argument("--map", default=None, help="map YAML (default DATA/map/NAME.yaml: the only one there)")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--modes", default="sc,hc", help="comma list of modes (default sc,hc)")
    ap.add_argument("--model", default=None)
    ap.add_argument("--hc-nlos", choices=HC_NLOS, default=None,
                    help="the real preset's hc: an NLOS call dropped or on the NLOS branch "
                         "(default: ReplayConfig's)")
    ap.add_argument("--out", required=True, help="folder for real_trial.json / .md / _map.png")
    args = ap.parse_args(argv)

    def run() -> int:
        d = args.data
        tdir = os.path.join(d, args.trial)
        trial = load_trial(os.path.join(d, "aps.csv"), os.path.join(tdir, "wifi.csv"),
                           os.path.join(tdir, "odom.csv"), os.path.join(tdir, "ground_truth.csv"))
        map_yaml = args.map or building_map(d)
        os.makedirs(args.out, exist_ok=True)
        t = real_trial_table(trial, map_yaml, seeds=args.seeds, model=args.model,
                             modes=tuple(m.strip() for m in args.modes.split(",") if m.strip()),
                             log=lambda m: print(m, file=sys.stderr), hc_nlos=args.hc_nlos)
        _figure(t, os.path.join(args.out, "real_trial_map.png"))
        for k in ("_figure", "_map", "_trial"):
            t.pop(k)
        with open(os.path.join(args.out, "real_trial.json"), "w", encoding="utf-8") as fh:
            json.dump(t, fh, indent=1)
        md = _markdown(t)
        with open(os.path.join(args.out, "real_trial.md"), "w", encoding="utf-8") as fh:
            fh.write(md)
        print(md)
        return 0

    return guarded("python -m deeplocnet.experiments.real_trial", run)


if __name__ == "__main__":
    sys.exit(main())
