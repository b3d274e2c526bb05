"""The ``deeplocnet`` command: one entry point, one subcommand per job.

Each subcommand lives in the package that owns the job, as a module with
``add_arguments(parser)`` and ``run(args) -> int``. Modules are imported only
when their subcommand runs, so ``deeplocnet demo`` never loads torch.

Errors a user can fix (bad file, bad value) are raised as ``ValueError`` or
``OSError`` and printed here as one line (exit 2); anything else prints one
line too (exit 3). Set ``DEEPLOCNET_TRACEBACK=1`` to see the traceback.
"""

from __future__ import annotations

import sys

from deeplocnet import __version__
from deeplocnet.cli_support import run_command

# name -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "simulate": ("deeplocnet.sim.cli_simulate", "simulate a labelled (de, dr, LOS) dataset"),
    "show-layout": ("deeplocnet.sim.cli_show_layout", "draw a floor plan, APs, RSSI and LOS"),
    "train": ("deeplocnet.export.cli_train", "train a LOS/NLOS classifier (torch)"),
    "evaluate-classifier": (
        "deeplocnet.train.cli_evaluate",
        "accuracy, balanced accuracy, AUC and calibration of a classifier",
    ),
    "build-default-model": (
        "deeplocnet.export.cli_build_default",
        "rebuild the shipped default model from simulated data",
    ),
    "localize": ("deeplocnet.experiments.cli_localize", "simulated localisation trials (PF / FastSLAM)"),
    "experiments": ("deeplocnet.experiments.cli_experiments", "the paper's Table II grid, with plots"),
    "replay": ("deeplocnet.experiments.cli_replay", "replay a recorded trial (wifi.csv, odom.csv)"),
    "demo": ("deeplocnet.experiments.cli_demo", "the Office 2D grid on the shipped model, in minutes"),
    "calibrate": ("deeplocnet.sites.cli_calibrate", "fit an AP map (apmap.json) from survey traces"),
    "track": ("deeplocnet.experiments.cli_track", "track one phone trace on its floor (PDR + WiFi + map)"),
    "evaluate-traces": ("deeplocnet.experiments.cli_evaluate_traces",
                        "K-fold evaluation of a floor's traces: PDR, WKNN, AP model, PF, FastSLAM"),
    "bench": ("deeplocnet.bench.cli_bench", "latency and memory benchmarks with budgets"),
}


def _usage() -> str:
    width = max(len(n) for n in COMMANDS)
    rows = "\n".join(f"  {n.ljust(width)}  {h}" for n, (_, h) in COMMANDS.items())
    return (
        f"usage: deeplocnet COMMAND [options]   (deeplocnet COMMAND --help)\n\ncommands:\n{rows}\n"
        "\nexport-model (a separate command) writes model.onnx, model.npz and lut.npz.\n"
    )


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        sys.stdout.write(_usage())
        return 0
    if argv[0] == "--version":
        print(f"deeplocnet {__version__}")
        return 0
    name = argv[0]
    if name not in COMMANDS:
        print(f"deeplocnet: error: unknown command {name!r}; run 'deeplocnet --help'", file=sys.stderr)
        return 2
    module_name, help_text = COMMANDS[name]
    return run_command(f"deeplocnet {name}", module_name, argv[1:], help_text)


if __name__ == "__main__":
    sys.exit(main())
