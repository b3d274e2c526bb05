"""``deeplocnet replay``: run PF or FastSLAM over a recorded trial (the NAME robot run's format).

    deeplocnet replay --aps aps.csv --wifi trial1/wifi.csv --odom trial1/odom.csv \\
        [--ground-truth trial1/ground_truth.csv] [--map map/NAME.yaml] --algo fastslam --mode sc \\
        --seed 0 [--out traj.csv] [--plot out.png] [--json]

Defaults are for real data (``--preset real``): a heading state and the RSSI
likelihood in dB. ``--map`` adds the floor map's walls: the AP plan is then
registered to the map from the run's own data (printed; ``--registration
DEG,X,Y`` gives one instead), the dB likelihood's NLOS branch is fitted on the
map the same way (printed; ``--nlos-db LOSS,STD`` gives one instead), and the
filter runs in the map's frame from an unknown start. ``--preset paper`` is the
paper's filter as first replayed here.
Ground truth, when given, is only used for scoring (ATE after Umeyama alignment,
Sim(2) and SE(2)). The reported trajectory (``--estimate``) is the smoothed one
(the final particles' histories: a replay has the whole recording) or, with
``--preset paper``, the online one (the filter's estimate at each row, what a
device shows); ``--json`` carries both and both ATEs. See
``deeplocnet.experiments.replay`` and docs/FORMATS.md.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from dataclasses import fields
from typing import Any

import numpy as np

from deeplocnet.experiments.localize_models import resolve_classifier
from deeplocnet.experiments.register import MIN_FRESH_SCANS, register_and_fit, runner_up_gap
from deeplocnet.experiments.replay import (
    ESTIMATES,
    PRESETS,
    ReplayConfig,
    ReplayResult,
    load_floor_map,
    replay,
)
from deeplocnet.experiments.trajectory_io import write_trajectory
from deeplocnet.output import dumps
from deeplocnet.runtime._base import HC_NLOS
from deeplocnet.runtime._checks import MODES
from deeplocnet.runtime.algorithms import ALGOS
from deeplocnet.runtime.db_likelihood import LIKELIHOODS
from deeplocnet.runtime.measurement import NLOS_MODELS
from deeplocnet.sites.registration import Registration
from deeplocnet.sites.robot_trial import Trial, load_trial

# CLI flag -> ReplayConfig field, for the flags that override a preset only when given
OVERRIDES = {
    "particles": "n_particles", "motion_std": "motion_std_m", "measurement_std": "measurement_std_m",
    "ap_std": "ap_std_m", "tx_power": "tx_power_dbm", "path_loss_exponent": "path_loss_exponent",
    "bounds_pad": "bounds_pad_m", "nlos_model": "nlos_model", "likelihood": "likelihood",
    "db_std": "db_std_db", "height": "height_m", "wall_penalty": "wall_penalty",
    "map_particles": "map_particles", "heading_std": "heading_std_deg", "estimate": "estimate",
    "hc_nlos": "hc_nlos", "restarts": "restarts",
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    d = ReplayConfig()
    parser.add_argument("--aps", required=True, help="aps.csv: column, name, bssid, x_m, y_m, z_m")
    parser.add_argument("--wifi", required=True, help="wifi.csv: one row per waypoint, dBm, 0 = not heard")
    parser.add_argument("--odom", required=True, help="odom.csv: odometry x, y, z per row")
    parser.add_argument("--ground-truth", default=None, help="ground_truth.csv (optional): for the ATE")
    parser.add_argument("--map", default=None,
                        help="ROS map_server YAML of the floor (its walls); the AP plan is registered to it")
    parser.add_argument("--map-coarsen", type=int, default=None,
                        help="merge NxN map pixels (default: up to cells of about 0.1 m; a 0.05 m "
                             "map: 2)")
    parser.add_argument("--registration", default=None,
                        help="AP plan -> map as 'DEG,X,Y' (rotation, offset in m) instead of searching")
    parser.add_argument("--preset", choices=PRESETS, default=d.preset,
                        help="real (default: heading state, dB likelihood) or paper (the paper's filter)")
    parser.add_argument("--algo", choices=ALGOS, default=d.algo)
    parser.add_argument("--mode", choices=MODES, default=d.mode)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--model", default=None,
                        help="classifier: model.npz / lut.npz, 'default' (shipped) or 'ratio-rule'")
    parser.add_argument("--particles", type=int, default=None, help=f"default {d.n_particles}")
    parser.add_argument("--map-particles", type=int, default=None,
                        help=f"particles with --map (a global start; default {d.map_particles})")
    parser.add_argument("--motion-std", type=float, default=None,
                        help="m per axis per step (default: 0.3, 0.5 with --map; paper 1.0)")
    parser.add_argument("--heading-std", type=float, default=None,
                        help="heading random walk, deg per sqrt(m) (default 1, 3 with --map)")
    parser.add_argument("--measurement-std", type=float, default=None,
                        help=f"range likelihood std, m (likelihood range; default {d.measurement_std_m:g})")
    parser.add_argument("--likelihood", choices=LIKELIHOODS, default=None,
                        help="RSSI likelihood: db (real preset) or range (paper)")
    parser.add_argument("--db-std", type=float, default=None,
                        help=f"dB residual std (default {d.db_std_db:g})")
    parser.add_argument("--height", type=float, default=None,
                        help="robot's z in the AP frame, m (default: the floor whose APs are heard best)")
    parser.add_argument("--wall-penalty", type=float, default=None,
                        help=f"log-weight lost per step through a wall (default {d.wall_penalty:g}; "
                             "inf = hard)")
    parser.add_argument("--ap-std", type=float, default=None,
                        help=f"FastSLAM AP prior std, m (default {d.ap_std_m:g})")
    parser.add_argument("--tx-power", type=float, default=None,
                        help=f"dBm at the AP (default {d.tx_power_dbm:g}: free space from 0 dBm)")
    parser.add_argument("--path-loss-exponent", type=float, default=None,
                        help=f"default {d.path_loss_exponent:g}")
    parser.add_argument("--bounds-pad", type=float, default=None,
                        help=f"no map: particles stay within the APs' box padded by this "
                             f"(m, default {d.bounds_pad_m:g})")
    parser.add_argument("--start", default=None, help="known start 'x,y' in the AP frame (m; no map)")
    parser.add_argument("--heading", type=float, default=None,
                        help="known rotation from the odometry frame to the AP frame (deg; no map)")
    parser.add_argument("--nlos-model", choices=NLOS_MODELS, default=None,
                        help="mix's NLOS range density (likelihood range): fixed (default) or learned")
    parser.add_argument("--hc-nlos", choices=HC_NLOS, default=None,
                        help=f"mode hc, likelihood db: a reading called NLOS is dropped or weighed by "
                             f"the NLOS branch (default {d.hc_nlos})")
    parser.add_argument("--nlos-db", default=None,
                        help="the dB likelihood's NLOS branch as 'LOSS,STD' (dB) instead of fitting it "
                             "(default: fitted on the map by the run's evidence, 6,8 without --map)")
    parser.add_argument("--restarts", type=int, default=None,
                        help=f"replay from this many seeds; the smoothed track is the highest-evidence "
                             f"run's, the online one the first's (default {d.restarts}; paper 1)")
    parser.add_argument("--all-readings", action="store_true",
                        help="feed every row's readings, cached repeats included")
    parser.add_argument("--estimate", choices=ESTIMATES, default=None,
                        help="trajectory reported and written: smoothed (real preset: the final "
                             "particles' histories, offline) or online (paper preset: each row's estimate)")
    parser.add_argument("--out", default=None,
                        help="write the trajectory as CSV (t,x,y,heading) and TUM text beside it (.tum)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument("--plot", default=None, help="PNG: the trajectories (over the map with --map)")


def config_from_args(args: argparse.Namespace) -> ReplayConfig:
    """The preset, then every flag that was given."""
    given: dict[str, Any] = {f: getattr(args, a) for a, f in OVERRIDES.items()
                             if getattr(args, a) is not None}
    if args.start is not None:
        x, y = _numbers("--start", args.start, 2, "'x,y' in metres")
        given["start_xy"] = (x, y)
    if args.heading is not None:
        given["heading_deg"] = args.heading
    if args.nlos_db is not None:
        loss, std = _numbers("--nlos-db", args.nlos_db, 2, "'LOSS,STD' in dB")
        given["nlos_db"] = (loss, std)
    names = {f.name for f in fields(ReplayConfig)}
    assert set(given) <= names
    return ReplayConfig.from_preset(args.preset, algo=args.algo, mode=args.mode,
                                    fresh_only=not args.all_readings, **given)


def _numbers(flag: str, text: str, count: int, form: str) -> list[float]:
    """``text`` as ``count`` comma-separated numbers, or a ValueError naming ``flag`` and ``form``."""
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        vals = []
    if len(vals) != count:
        raise ValueError(f"{flag} == {text!r}, must be {form}")
    return vals


def _registration(text: str) -> Registration:
    deg, x, y = _numbers("--registration", text, 3, "'DEG,X,Y' (degrees, metres)")
    if not all(math.isfinite(v) for v in (deg, x, y)):
        raise ValueError(f"--registration == {text!r}, must be finite numbers")
    return Registration(math.radians(deg), (x, y))


def _plot(args: argparse.Namespace, trial: Trial, res: ReplayResult, fm: Any,
          reg: Registration | None) -> str:
    name = f"{'FS' if args.algo == 'fastslam' else 'PF'}-{args.mode.upper()}"
    if fm is not None:
        from deeplocnet.experiments.plots_real import map_trajectory_plot

        assert res.smoothed is not None and reg is not None
        truth = trial.ground_truth[:, :2] if trial.ground_truth is not None else None
        def label(key: str) -> str:
            v = res.extra.get(f"{key}_ate_m")
            return f"{name} {key}" + (f" (ATE {v:.2f} m)" if v is not None else "")

        assert res.online is not None
        lines = {label("online"): res.online, label("smoothed"): res.smoothed}
        return map_trajectory_plot(fm, lines, args.plot, truth=truth, aps=reg.apply(trial.ap_pos[:, :2]),
                                   title=f"real trial, {name} on the floor map (map frame, no alignment)")
    if res.aligned is None or trial.ground_truth is None:
        raise ValueError("--plot without --map needs --ground-truth (the AP-frame trajectories are "
                         "drawn aligned to it)")
    from deeplocnet.experiments.plots import replay_plot

    assert res.odometry_aligned is not None
    return replay_plot(
        {f"{name} (ATE {res.ate_m:.2f} m)": res.aligned,
         f"odometry (ATE {res.odometry_ate_m:.2f} m)": res.odometry_aligned},
        trial.ground_truth[:, :2], args.plot,
        title=f"real trial, {name}, after Sim(2) alignment onto ground truth")


def _named(args: argparse.Namespace, call: Any) -> Any:
    """``call()``, its errors naming the files replayed (numpy's 'SVD did not converge' from
    the alignment, a filter's limit) as ValueError, one line."""
    try:
        return call()
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        files = ", ".join(str(p) for p in (args.wifi, args.odom, args.ground_truth) if p)
        raise ValueError(f"replaying {files}: {exc}") from exc


def run(args: argparse.Namespace) -> int:
    for flag, path in (("--out", args.out), ("--plot", args.plot)):
        if path and not os.path.isdir(os.path.dirname(os.path.abspath(path))):
            raise OSError(f"{flag} {path}: folder {os.path.dirname(os.path.abspath(path))} does not exist")
    trial = load_trial(args.aps, args.wifi, args.odom, args.ground_truth)
    cfg = config_from_args(args)
    clf, clf_text = resolve_classifier(args.model, needed=args.mode != "nc")
    fm, reg, table, nlos_fits = None, None, None, None
    if args.map is not None:
        if cfg.start_xy is not None or cfg.heading_deg is not None:
            raise ValueError("--start/--heading are AP-frame options; with --map the start is unknown")
        fm = load_floor_map(args.map, coarsen=args.map_coarsen)
        given = _registration(args.registration) if args.registration is not None else None
        reg, cfg, searches = _named(args, lambda: register_and_fit(
            trial, fm, cfg, classifier=clf, registration=given,
            progress=None if args.json else (lambda m: print(m, file=sys.stderr))))
        table, nlos_fits = searches["registration_search"], searches["nlos_fit"]
    elif args.registration is not None:
        raise ValueError("--registration goes with --map")
    res = _named(args, lambda: replay(trial, cfg, classifier=clf, seed=args.seed, floor_map=fm,
                                      registration=reg))
    out = res.to_json()
    out.update(classifier=clf_text, seed=args.seed)
    if nlos_fits is not None:
        out["nlos_fit"] = nlos_fits
    if table is not None:
        assert reg is not None
        out["registration_search"] = table
        out["registration_gap_nats"] = runner_up_gap(table, trial.ap_pos, reg)
        if int(res.used_rows.sum()) < MIN_FRESH_SCANS:
            out["warnings"] = [f"{int(res.used_rows.sum())} fresh scans: the registration is not "
                               f"checked by any other scan (a wrong one fits as well); "
                               f"{MIN_FRESH_SCANS} or more identify it"]
    if args.out:
        out["files"] = write_trajectory(args.out, np.arange(trial.rssi.shape[0], dtype=float),
                                        res.trajectory, res.headings)
    if args.plot:
        out["plot"] = _plot(args, trial, res, fm, reg)
    if args.json:
        print(dumps(out, schema="deeplocnet-replay/1"))   # inf (a 1e308 in a file) as null, never Infinity
        return 0
    print(f"{trial.rssi.shape[0]} rows, {int(res.used_rows.sum())} with fresh readings; preset {cfg.preset}; "
          f"classifier: {clf_text}; robot height {res.extra['height_m']:g} m")
    if reg is not None:
        r = reg.to_json()
        how = "given" if args.registration else f"found from the run, evidence {reg.score:.1f}"
        gap = out.get("registration_gap_nats")
        if gap is not None:
            how += f", {gap:.1f} above the best registration elsewhere"
        print(f"AP plan -> map: rotation {r['rotation_deg']:.1f} deg, offset {r['offset_m']} m ({how})")
        if cfg.nlos_db is not None:
            how = "given" if nlos_fits is None else f"fitted on the map, best of {len(nlos_fits)} by evidence"
            print(f"NLOS branch: {cfg.nlos_db[0]:g} dB extra loss, {cfg.nlos_db[1]:g} dB std ({how})")
        for w in out.get("warnings", []):
            print(f"warning: {w}", file=sys.stderr)
    else:
        print(f"odometry -> AP frame: heading {out['initial_heading_deg']:.1f} deg "
              f"({'given' if args.heading is not None else 'from WiFi fixes'})")
    last = res.trajectory[-1]
    print(f"final position ({last[0]:.2f}, {last[1]:.2f}) m in the {res.frame} frame; "
          f"log evidence {res.log_evidence:.1f}")
    if "restarts" in res.extra:
        r = res.extra["restarts"]
        print(f"{len(r['log_evidence'])} restarts, log evidence "
              + ", ".join(f"{e:.1f}" for e in r["log_evidence"])
              + f": the smoothed track is run {r['smoothed_from']}'s, the online one run 0's")
    if res.ate_m is not None:
        x = res.extra
        print(f"ATE ({cfg.estimate}, reported): {res.ate_m:.2f} m Sim(2), {res.ate_se2_m:.2f} m SE(2); "
              f"online {x['online_ate_m']:.2f} / {x['online_ate_se2_m']:.2f} m, smoothed "
              f"{x['smoothed_ate_m']:.2f} / {x['smoothed_ate_se2_m']:.2f} m "
              f"(odometry alone: {res.odometry_ate_m:.2f} / {res.odometry_ate_se2_m:.2f} m)")
    for f in out.get("files", []) + ([out["plot"]] if "plot" in out else []):
        print(f"wrote {f}")
    return 0
