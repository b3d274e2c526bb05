"""The budgets in ``bench/budgets.toml``: load them, check a run against them.

    budgets = load()                         # list[Budget], validated
    verdicts = check(rows, budgets, scope="memory")
    bad = failures(verdicts)                 # gating verdicts that fail or are missing

A budget names a benchmark row (``id``), the field it limits (``metric``:
``cpu_median_ms`` or ``median_ms`` (wall) for timings, ``value`` for memory
in MiB), the limit ``max``
(inclusive) and a noise ``margin``: the row fails only when it exceeds
``max * (1 + margin)``, and is marked ``over`` when above ``max`` but inside
the margin. ``kind`` is ``timing`` or ``memory`` (deterministic);
``--check memory`` looks only at memory budgets, ``--check timing`` only at
timings, ``--check`` at both. A budget whose row was not measured in a
checked run fails too ("missing"), so a budget cannot go quietly unchecked.

The file is read with ``tomllib`` (Python 3.11+) or ``tomli`` (3.10, a
dependency there); it ships in the wheel as package data.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

PATH = Path(__file__).with_name("budgets.toml")
KINDS = ("timing", "memory")
METRICS = {"timing": ("median_ms", "p90_ms", "cpu_median_ms", "cpu_p90_ms"), "memory": ("value",)}


@dataclass(frozen=True)
class Budget:
    id: str
    metric: str
    max: float
    margin: float
    kind: str
    why: str = ""

    @property
    def limit(self) -> float:
        """The value above which ``--check`` fails."""
        return self.max * (1.0 + self.margin)


@dataclass(frozen=True)
class Verdict:
    budget: Budget
    measured: float | None
    status: str         # "ok", "over" (above max, inside the margin), "fail", "missing"
    gating: bool        # checked in this run (its kind is in the --check scope)

    def as_dict(self) -> dict[str, Any]:
        b = self.budget
        return {"id": b.id, "metric": b.metric, "max": b.max, "margin": b.margin, "kind": b.kind,
                "limit": b.limit, "measured": self.measured, "status": self.status,
                "gating": self.gating}


def read(path: Path = PATH) -> dict[str, Any]:
    text = path.read_text(encoding="utf-8")
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover - Python 3.10
        import tomli as tomllib
    return tomllib.loads(text)


def load(path: Path = PATH) -> list[Budget]:
    """Budgets from ``path``, each validated (unknown kind or metric, negative margin: ValueError)."""
    doc = read(path)
    if doc.get("schema") != 1:
        raise ValueError(f"{path}: schema == {doc.get('schema')!r}, expected 1")
    out: list[Budget] = []
    for i, entry in enumerate(doc.get("budget", [])):
        try:
            b = Budget(id=str(entry["id"]), metric=str(entry["metric"]), max=float(entry["max"]),
                       margin=float(entry["margin"]), kind=str(entry["kind"]), why=str(entry.get("why", "")))
        except KeyError as exc:
            raise ValueError(f"{path}: budget {i} has no {exc.args[0]!r}") from None
        if b.kind not in KINDS or b.metric not in METRICS[b.kind]:
            raise ValueError(f"{path}: budget {b.id}: kind {b.kind!r} / metric {b.metric!r} not allowed")
        if not (b.max > 0 and b.margin >= 0):
            raise ValueError(f"{path}: budget {b.id}: max must be > 0 and margin >= 0")
        out.append(b)
    return out


def check(rows: list[dict[str, Any]], budgets: list[Budget], scope: str | None) -> list[Verdict]:
    """One verdict per budget; ``gating`` when its kind is in ``scope`` ("all", "timing", "memory", None)."""
    by_id = {r["id"]: r for r in rows}
    verdicts = []
    for b in budgets:
        v = by_id.get(b.id, {}).get(b.metric)
        measured = float(v) if isinstance(v, (int, float)) else None
        if measured is None:
            status = "missing"
        elif measured > b.limit:
            status = "fail"
        elif measured > b.max:
            status = "over"
        else:
            status = "ok"
        verdicts.append(Verdict(b, measured, status, gating=scope in ("all", b.kind)))
    return verdicts


def failures(verdicts: list[Verdict]) -> list[Verdict]:
    """The gating verdicts that make ``--check`` exit non-zero (fail or missing)."""
    return [v for v in verdicts if v.gating and v.status in ("fail", "missing")]
