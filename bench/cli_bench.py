"""``deeplocnet bench``: latency and memory of the runtime, against budgets and baselines.

    deeplocnet bench --quick                     # about a minute, one table on stdout
    deeplocnet bench --threads 1 --json > b.json # the full run (a few minutes), one JSON object
    deeplocnet bench --quick --check memory      # CI: exit 1 if a memory budget is broken
    deeplocnet bench --check                     # gate on timings too (noise margins apply)
    deeplocnet bench --only pf.sc,classifier.lut # ids starting with these prefixes

Thread counts must be fixed before numpy (OpenBLAS) loads, so the
measurements run in a child interpreter with ``OMP_NUM_THREADS`` and
friends set to ``--threads`` (in this process when numpy is not loaded
yet). Progress goes to stderr. Exit status: 0, or 1 when ``--check``
finds a gating budget exceeded beyond its margin or not measured.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from typing import Any

from deeplocnet.cli_support import deprecated_alias
from deeplocnet.output import dumps

WORKER_ENV = "DEEPLOCNET_BENCH_WORKER"
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "VECLIB_MAXIMUM_THREADS",
               "NUMEXPR_NUM_THREADS")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--quick", action="store_true", help="fewer configurations and runs (under a minute)")
    parser.add_argument("--threads", type=int, choices=(1, 2), default=1,
                        help="threads for numpy's BLAS and torch (onnxruntime is timed at 1 and 2 "
                             "either way); default 1, as budgeted")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    parser.add_argument("--check", nargs="?", const="all", choices=("all", "memory", "timing"), default=None,
                        help="exit 1 if a budget (all, memory or timing) is broken beyond its margin")
    parser.add_argument("--only", default="", metavar="PREFIXES",
                        help="comma-separated id prefixes to run, e.g. pf.sc,memory.fs")
    parser.add_argument("--budgets", default=None, metavar="TOML",
                        help="budget file (default bench/budgets.toml)")
    parser.add_argument("--out", default=None, metavar="PATH", help="also write the JSON report here")
    deprecated_alias(parser, "--output", "--out")


def _thread_env(threads: int) -> dict[str, str]:
    env = dict(os.environ)
    env.update({k: str(threads) for k in THREAD_VARS})
    return env


def _measure(args: argparse.Namespace) -> dict[str, Any]:
    """The report, measured here if the thread settings can still take effect, else in a child."""
    only = tuple(p.strip() for p in args.only.split(",") if p.strip())
    scope = args.check or "all"
    if os.environ.get(WORKER_ENV) == "1" or "numpy" not in sys.modules:
        os.environ.update({k: str(args.threads) for k in THREAD_VARS})
        from deeplocnet.bench.runner import run_all

        return run_all(quick=args.quick, threads=args.threads, scope=scope, only=only)
    argv = [sys.executable, "-m", "deeplocnet.bench.cli_bench", "--threads", str(args.threads), "--json",
            "--only", args.only]
    if args.quick:
        argv.append("--quick")
    if args.check:
        argv += ["--check", args.check]
    env = _thread_env(args.threads)
    env[WORKER_ENV] = "1"
    proc = subprocess.run(argv, env=env, stdout=subprocess.PIPE, text=True, check=False)
    if proc.returncode != 0:
        raise ValueError(f"benchmark worker exited with status {proc.returncode} (see its stderr above)")
    report: dict[str, Any] = json.loads(proc.stdout)
    return report


def _check_only(only: str) -> None:
    prefixes = [p.strip() for p in only.split(",") if p.strip()]
    if not prefixes:                      # (the catalogue imports numpy: only when needed)
        return
    from deeplocnet.bench.runner import catalogue

    known = catalogue()
    for prefix in prefixes:
        if not any(i.startswith(prefix) for i in known):
            raise ValueError(f"--only {prefix!r} matches no benchmark id (ids look like pf.sc.2d.n3000.m20, "
                             "classifier.lut.b60000, memory.fs..., import.runtime)")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from deeplocnet.bench import budgets as budget_file
    from deeplocnet.bench.report import table

    path = Path(args.budgets) if args.budgets else budget_file.PATH
    budgets = budget_file.load(path)      # a broken budget file fails before minutes of measuring
    _check_only(args.only)
    if os.environ.get(WORKER_ENV) == "1":
        report = _measure(args)           # the parent renders and checks
        print(dumps(report, schema="deeplocnet-bench/1"))
        return 0
    report = _measure(args)
    verdicts = budget_file.check(report["results"], budgets, args.check)
    report["budgets"] = [v.as_dict() for v in verdicts]
    report["budget_file"] = str(path)
    bad = budget_file.failures(verdicts)
    report["check"] = {"scope": args.check, "passed": not bad if args.check else None,
                       "failed": [v.budget.id for v in bad]}
    if args.out:
        Path(args.out).write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")
    if args.json:
        print(json.dumps(report, indent=1))
    else:
        print(table(report))
        for note in report["notes"] + report["skipped"]:
            print(f"note: {note}", file=sys.stderr)
        origin = (report["classifier"] or {}).get("origin", "none used")
        print(f"classifier: {origin}; machine: {report['machine']['cpu']}, "
              f"{report['machine']['usable_cores']} cores, threads {report['threads']}; "
              f"{report['seconds']} s", file=sys.stderr)
    for v in bad:
        what = "not measured" if v.measured is None else f"{v.measured:.3g} > {v.budget.limit:.3g}"
        print(f"deeplocnet bench: budget {v.budget.id} {v.budget.metric}: {what} "
              f"(max {v.budget.max:g}, margin {v.budget.margin:.0%})", file=sys.stderr)
    return 1 if bad else 0


def main(argv: list[str] | None = None) -> int:
    from deeplocnet.cli_support import run_command

    args = list(sys.argv[1:] if argv is None else argv)
    return run_command("deeplocnet bench", "deeplocnet.bench.cli_bench", args,
                       "latency and memory benchmarks with budgets")


if __name__ == "__main__":
    sys.exit(main())
