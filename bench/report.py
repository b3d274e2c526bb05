"""Render a report: one plain-text table (the CLI), or Markdown tables (docs).

    print(table(report))
    python -m deeplocnet.bench.report report.json    # Markdown, for docs/BENCHMARKS.md

Columns: group, id, median and p90 (wall time), cpu med (median CPU time of
the calling thread), runs, x ref (how many times cheaper than the plain-numpy
reference, in CPU time), x paper (than the paper's per-pair design,
extrapolated), budget (limit and verdict, when the row has one). Memory rows
show MiB in the median column.
"""

from __future__ import annotations

from typing import Any

from deeplocnet.output import md_table

HEADERS = ("group", "id", "median", "p90", "cpu med", "runs", "x ref", "x paper", "budget")


def _ms(v: float | None) -> str:
    if v is None:
        return "-"
    if v >= 10_000:
        return f"{v / 1e3:.0f} s"
    if v >= 1000:
        return f"{v / 1e3:.1f} s"
    if v >= 100:
        return f"{v:.0f} ms"
    if v >= 1:
        return f"{v:.2f} ms"
    return f"{v * 1e3:.1f} us"


def _ratio(v: float | None) -> str:
    if v is None:
        return ""
    return f"{v:.0f}x" if v >= 100 else f"{v:.1f}x"


def _budget(verdicts: list[dict[str, Any]]) -> str:
    parts = []
    for v in verdicts:
        unit = "MiB" if v["kind"] == "memory" else "ms"
        names = {"median_ms": "wall ", "value": "", "cpu_median_ms": "cpu "}
        metric = names.get(v["metric"], f"{v['metric']} ")
        margin = f" +{v['margin'] * 100:.0f}%" if v["margin"] else ""
        gate = "" if v["gating"] else " (not gating)"
        parts.append(f"{metric}<= {v['max']:g} {unit}{margin}: {v['status']}{gate}")
    return "; ".join(parts)


def cells(row: dict[str, Any], verdicts: list[dict[str, Any]]) -> tuple[str, ...]:
    if "skipped" in row:
        return (row["group"], row["id"], "skipped", "", "", "", "", "", row["skipped"])
    if "value" in row:
        median, p90, cpu, runs = f"{row['value']:.3f} {row['unit']}", "", "", ""
    else:
        median, p90, runs = _ms(row.get("median_ms")), _ms(row.get("p90_ms")), str(row.get("runs", ""))
        cpu = _ms(row["cpu_median_ms"]) if "cpu_median_ms" in row else ""
    x_ref = row.get("x_ref", row.get("x_runtime"))
    return (row["group"], row["id"], median, p90, cpu, runs, _ratio(x_ref), _ratio(row.get("x_paper")),
            _budget(verdicts))


def table(report: dict[str, Any]) -> str:
    by_id: dict[str, list[dict[str, Any]]] = {}
    for v in report.get("budgets", []):
        by_id.setdefault(v["id"], []).append(v)
    body = [cells(r, by_id.get(r["id"], [])) for r in report["results"]]
    measured = {r["id"] for r in report["results"]}
    for bid, vs in by_id.items():          # budgets with nothing measured still show
        if bid not in measured:
            body.append(("budget", bid, "not measured", "", "", "", "", "", _budget(vs)))
    widths = [max(len(h), *(len(r[i]) for r in body)) if body else len(h) for i, h in enumerate(HEADERS)]
    right = {2, 3, 4, 5, 6, 7}

    def fmt(r: tuple[str, ...]) -> str:
        pairs = enumerate(zip(r, widths, strict=True))
        return "  ".join(c.rjust(w) if i in right else c.ljust(w) for i, (c, w) in pairs)

    lines = [fmt(HEADERS), fmt(tuple("-" * w for w in widths)), *(fmt(r) for r in body)]
    return "\n".join(line.rstrip() for line in lines)


def _md(header: list[str], rows: list[list[str]]) -> str:
    return md_table(header, rows)  # the one Markdown table writer (deeplocnet/output.py)


def markdown(report: dict[str, Any]) -> str:
    """The report as Markdown tables (classifier, filters, memory, start-up, budgets) for docs/."""
    rows = {r["id"]: r for r in report["results"]}

    multi = {"classifier.ort2."} | ({"classifier.torch."} if report.get("threads", 1) > 1 else set())

    def t(bid: str, cpu_only: bool = False) -> str:
        r = rows.get(bid)
        if r is None:
            return ""
        if "skipped" in r:
            return "skipped"
        # CPU time counts the calling thread only: multi-threaded rows show wall time
        wall = any(bid.startswith(p) for p in multi)
        head = _ms(r["median_ms"] if wall else r.get("cpu_median_ms", r["median_ms"]))
        return head if cpu_only else f"{head} ({_ms(r.get('p90_ms'))})"

    parts = []
    from deeplocnet.bench.suite_classifier import BACKENDS, BATCHES

    parts.append("Classifier, CPU median (wall p90) per call; multi-threaded rows (onnxruntime 2 threads) "
                 "show the wall median, as CPU time counts only the calling thread:\n\n" + _md(
        ["backend"] + [f"batch {n:,}" for n in BATCHES],
        [[label] + [t(f"classifier.{b}.b{n}") for n in BATCHES] for b, label in BACKENDS.items()]
        + [["paper: network D, one call per pair", t("paper.pair_call"), "", ""]]))
    for kind, name in (("pf", "ParticleFilter"), ("fs", "FastSLAM")):
        body = []
        for r in report["results"]:
            if r.get("group") != "filter" or r.get("kind") != kind or r.get("mode") != "sc" or "skipped" in r:
                continue
            cfg = f"{r['dim']}d.n{r['particles']}.m{r['aps']}"
            body.append([f"{r['dim']}D", f"{r['particles']:,}", str(r["aps"]),
                         t(f"{kind}.nc.{cfg}", True), t(f"{kind}.hc.{cfg}", True), t(r["id"], True),
                         f"{_ms(r['median_ms'])} / {_ms(r['p90_ms'])}", t(f"ref.{r['id']}", True),
                         _ratio(r.get("x_ref")), _ms(r.get("paper_ms")), _ratio(r.get("x_paper"))])
        parts.append(f"{name} step (predict + update), CPU medians; sc also in wall time:\n\n" + _md(
            ["dim", "particles", "APs", "nc", "hc", "sc", "sc wall median / p90", "reference sc", "x ref",
             "paper sc (extrap.)", "x paper"], body))
    by_cfg: dict[str, dict[str, float]] = {}
    for r in report["results"]:
        if r.get("group") == "memory" and "value" in r:
            cfg, _, metric = r["id"].removeprefix("memory.").rpartition(".")
            by_cfg.setdefault(cfg, {})[metric] = r["value"]
    metrics = list(dict.fromkeys(m for v in by_cfg.values() for m in v))
    mem = [[cfg] + [f"{v[m]:.3f}" if m in v else "" for m in metrics] for cfg, v in by_cfg.items()]
    parts.append("Memory, MiB (tracemalloc; rss_growth from the OS):\n\n" + _md(["filter"] + metrics, mem))
    start = [[r["label"], t(r["id"]), f"{r['peak_rss_mib']:.1f}" if "peak_rss_mib" in r else ""]
             for r in report["results"] if r.get("group") in ("startup", "bridge")]
    parts.append("Start-up and app bridge, CPU median (wall p90; the bridge reports wall only):\n\n"
                 + _md(["what", "median (p90)", "peak RSS MiB"], start))
    budgets = [[v["id"], v["metric"], f"{v['max']:g}", f"{v['margin']:.0%}",
                "-" if v["measured"] is None else f"{v['measured']:.3g}", v["status"]]
               for v in report.get("budgets", [])]
    parts.append("Budgets (bench/budgets.toml):\n\n" + _md(
        ["id", "metric", "max", "margin", "measured", "status"], budgets))
    return "\n\n".join(parts) + "\n"


def main(argv: list[str] | None = None) -> int:
    """``python -m deeplocnet.bench.report REPORT.json``: the report as markdown on stdout."""
    import json
    import sys

    from deeplocnet.cli_support import guarded

    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m deeplocnet.bench.report REPORT.json", file=sys.stderr)
        return 2

    def run() -> int:
        with open(args[0], encoding="utf-8") as fh:
            print(markdown(json.load(fh)), end="")
        return 0

    return guarded("python -m deeplocnet.bench.report", run)


if __name__ == "__main__":
    raise SystemExit(main())
