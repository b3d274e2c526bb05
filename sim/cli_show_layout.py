"""``deeplocnet show-layout``: draw a floor plan, its APs, one AP's RSSI and LOS region.

    deeplocnet show-layout --layout TA-Office.lay --ini TA-Office.ini --out layout.png --ap 2

``--ap`` counts from 1, as the figure labels the APs (AP1, AP2, ...); by
default the first AP inside the building is drawn (TA-Office's AP1 stands
outside, with no LOS region at receiver height).
"""

from __future__ import annotations

import argparse
import os
import sys

from deeplocnet.sim.layout import load_layout


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--layout", required=True, help="a PyLayers .lay file")
    parser.add_argument("--ini", help="the AP file (default: NAME.ini beside the .lay)")
    parser.add_argument("--out", required=True, help="output .png")
    parser.add_argument("--ap", type=int, default=None, metavar="N",
                        help="the AP for the heat map, numbered from 1 as the figure labels them "
                             "(AP1, AP2, ...; default: the first AP inside the building)")
    parser.add_argument("--resolution", type=float, default=0.2, help="heat-map cell, metres")
    parser.add_argument("--noisy", action="store_true",
                        help="one scan (shadowing + fading) instead of the mean RSSI")
    parser.add_argument("--seed", type=int, default=0, help="seed for --noisy")
    parser.add_argument("--doors-open", action="store_true", help="doors are openings for radio")
    parser.add_argument("--dpi", type=int, default=120)


def run(args: argparse.Namespace) -> int:
    out_dir = os.path.dirname(os.path.abspath(args.out))
    if not os.path.isdir(out_dir):
        raise OSError(f"{args.out}: folder {out_dir} does not exist")
    lay = load_layout(args.layout, args.ini, doors_open=args.doors_open)
    from deeplocnet.sim.plot import default_ap, save_layout_png

    if args.ap is None:
        ap = default_ap(lay)
    elif lay.n_aps and not 1 <= args.ap <= lay.n_aps:
        hint = " (APs count from 1, as in the figure: --ap 1 is AP1)" if args.ap == 0 else ""
        raise ValueError(f"--ap == {args.ap}, {lay.name} has APs 1..{lay.n_aps}{hint}")
    else:
        ap = args.ap - 1
    save_layout_png(lay, args.out, ap=ap, resolution=args.resolution, noisy=args.noisy,
                    seed=args.seed, dpi=args.dpi, heatmap=lay.n_aps > 0)
    named = f", heat map of {lay.ap_names[ap]}" if lay.n_aps else ""
    print(f"wrote {args.out}: {lay.describe()}{named}", file=sys.stderr)
    for note in lay.notes:
        print(f"  note: {note}", file=sys.stderr)
    return 0
