"""Render a report as one plain-text table (``--json`` prints the report itself).

    print(table(report))

Columns: group, id, median, p90, runs, x ref (how many times faster than the
plain-numpy reference), x paper (than the paper's per-pair design,
extrapolated), budget (limit and verdict, when the row has one). Memory rows
show MiB in the median column.
"""

from __future__ import annotations

from typing import Any

HEADERS = ("group", "id", "median", "p90", "runs", "x ref", "x paper", "budget")


def _ms(v: float | None) -> str:
    if v is None:
        return "-"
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
        metric = "" if v["metric"] in ("median_ms", "value") else f"{v['metric']} "
        margin = f" +{v['margin'] * 100:.0f}%" if v["margin"] else ""
        gate = "" if v["gating"] else " (not gating)"
        parts.append(f"{metric}<= {v['max']:g} {unit}{margin}: {v['status']}{gate}")
    return "; ".join(parts)


def cells(row: dict[str, Any], verdicts: list[dict[str, Any]]) -> tuple[str, ...]:
    if "skipped" in row:
        return (row["group"], row["id"], "skipped", "", "", "", "", row["skipped"])
    if "value" in row:
        median, p90, runs = f"{row['value']:.3f} {row['unit']}", "", ""
    else:
        median, p90, runs = _ms(row.get("median_ms")), _ms(row.get("p90_ms")), str(row.get("runs", ""))
    x_ref = row.get("x_ref", row.get("x_runtime"))
    return (row["group"], row["id"], median, p90, runs, _ratio(x_ref), _ratio(row.get("x_paper")),
            _budget(verdicts))


def table(report: dict[str, Any]) -> str:
    by_id: dict[str, list[dict[str, Any]]] = {}
    for v in report.get("budgets", []):
        by_id.setdefault(v["id"], []).append(v)
    body = [cells(r, by_id.get(r["id"], [])) for r in report["results"]]
    measured = {r["id"] for r in report["results"]}
    for bid, vs in by_id.items():          # budgets with nothing measured still show
        if bid not in measured:
            body.append(("budget", bid, "not measured", "", "", "", "", _budget(vs)))
    widths = [max(len(h), *(len(r[i]) for r in body)) if body else len(h) for i, h in enumerate(HEADERS)]
    right = {2, 3, 4, 5, 6}

    def fmt(r: tuple[str, ...]) -> str:
        pairs = enumerate(zip(r, widths, strict=True))
        return "  ".join(c.rjust(w) if i in right else c.ljust(w) for i, (c, w) in pairs)

    lines = [fmt(HEADERS), fmt(tuple("-" * w for w in widths)), *(fmt(r) for r in body)]
    return "\n".join(line.rstrip() for line in lines)
