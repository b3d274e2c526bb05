"""``deeplocnet replay``: run PF or FastSLAM over a recorded trial (the NAME robot run's format).

    deeplocnet replay --aps aps.csv --wifi trial1/wifi.csv --odom trial1/odom.csv \\
        [--ground-truth trial1/ground_truth.csv] --algo fastslam --mode sc --seed 0 --json [--plot out.png]

``--json`` prints ``trajectory`` (one (x, y) per wifi row, AP frame) and,
with ground truth, ``ate_m`` and ``odometry_ate_m`` (RMSE after a Sim(2)
Umeyama alignment onto the ground truth). See ``deeplocnet.experiments.replay``.
"""

from __future__ import annotations

import argparse
import json

from deeplocnet.experiments.localize_models import resolve_classifier
from deeplocnet.experiments.replay import ReplayConfig, replay
from deeplocnet.sites.robot_trial import load_trial


def add_arguments(parser: argparse.ArgumentParser) -> None:
    d = ReplayConfig()
    parser.add_argument("--aps", required=True, help="aps.csv: column, name, bssid, x_m, y_m, z_m")
    parser.add_argument("--wifi", required=True, help="wifi.csv: one row per waypoint, dBm, 0 = not heard")
    parser.add_argument("--odom", required=True, help="odom.csv: odometry x, y, z per row")
    parser.add_argument("--ground-truth", default=None, help="ground_truth.csv (optional): for the ATE")
    parser.add_argument("--algo", choices=("pf", "fastslam"), default=d.algo)
    parser.add_argument("--mode", choices=("nc", "hc", "sc", "mix"), default=d.mode)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--model", default=None,
                        help="classifier: model.npz / lut.npz, 'default' (shipped) or 'ratio-rule'")
    parser.add_argument("--particles", type=int, default=d.n_particles)
    parser.add_argument("--motion-std", type=float, default=d.motion_std_m, help="m per axis per step")
    parser.add_argument("--measurement-std", type=float, default=d.measurement_std_m, help="range std, m")
    parser.add_argument("--ap-std", type=float, default=d.ap_std_m, help="FastSLAM AP prior std, m")
    parser.add_argument("--tx-power", type=float, default=d.tx_power_dbm, help="dBm (paper: FSPL from 0)")
    parser.add_argument("--path-loss-exponent", type=float, default=d.path_loss_exponent)
    parser.add_argument("--bounds-pad", type=float, default=d.bounds_pad_m,
                        help="particles stay within the APs' box padded by this (m)")
    parser.add_argument("--start", default=None, help="known start 'x,y' in the AP frame (m)")
    parser.add_argument("--heading", type=float, default=None,
                        help="known rotation from the odometry frame to the AP frame (deg)")
    parser.add_argument("--nlos-model", choices=("fixed", "learned"), default=d.nlos_model,
                        help="mix's NLOS range density: fixed (default) or the classifier's learned one")
    parser.add_argument("--all-readings", action="store_true",
                        help="feed every row's readings, cached repeats included")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument("--plot", default=None, help="PNG: ground truth and the aligned trajectories")


def run(args: argparse.Namespace) -> int:
    trial = load_trial(args.aps, args.wifi, args.odom, args.ground_truth)
    start = None
    if args.start is not None:
        try:
            x, y = (float(v) for v in args.start.split(","))
        except ValueError:
            raise ValueError(f"--start == {args.start!r}, must be 'x,y' in metres") from None
        start = (x, y)
    cfg = ReplayConfig(
        algo=args.algo, mode=args.mode, n_particles=args.particles, motion_std_m=args.motion_std,
        measurement_std_m=args.measurement_std, ap_std_m=args.ap_std, tx_power_dbm=args.tx_power,
        path_loss_exponent=args.path_loss_exponent, bounds_pad_m=args.bounds_pad,
        fresh_only=not args.all_readings, start_xy=start, heading_deg=args.heading,
        nlos_model=args.nlos_model,
    )
    clf, clf_text = resolve_classifier(args.model, needed=args.mode != "nc")
    res = replay(trial, cfg, classifier=clf, seed=args.seed)
    out = res.to_json()
    out["classifier"] = clf_text
    out["seed"] = args.seed
    if args.plot:
        if res.aligned is None or trial.ground_truth is None:
            raise ValueError("--plot needs --ground-truth (the trajectories are drawn aligned to it)")
        from deeplocnet.experiments.plots import replay_plot

        name = f"{'FS' if args.algo == 'fastslam' else 'PF'}-{args.mode.upper()}"
        assert res.odometry_aligned is not None
        out["plot"] = replay_plot(
            {f"{name} (ATE {res.ate_m:.2f} m)": res.aligned,
             f"odometry (ATE {res.odometry_ate_m:.2f} m)": res.odometry_aligned},
            trial.ground_truth[:, :2], args.plot,
            title=f"real trial, {name}, after Sim(2) alignment onto ground truth",
        )
    if args.json:
        print(json.dumps(out))
    else:
        print(f"{trial.rssi.shape[0]} rows, {int(res.used_rows.sum())} with fresh readings; "
              f"initial heading {out['initial_heading_deg']:.1f} deg "
              f"({'given' if args.heading is not None else 'from WiFi fixes'}); classifier: {clf_text}")
        if res.ate_m is not None:
            print(f"ATE after Sim(2) alignment: {res.ate_m:.2f} m "
                  f"(odometry alone: {res.odometry_ate_m:.2f} m)")
    return 0
