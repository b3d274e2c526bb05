"""What every command writes: one JSON convention, one JSON sanitiser, one Markdown table writer.

    from deeplocnet.output import dumps, jsonable, md_table
    print(dumps({"rmse_m": 1.2, "seconds": 3.4}, schema="deeplocnet-localize/1"))
    md_table(["layout", "RMSE (m)"], [["TA-Office", "1.20"]], align="lr")

The JSON convention (docs/FORMATS.md): one object per command on stdout,
with a ``schema`` key (``"deeplocnet-<command>/<version>"``) first,
durations in ``seconds``, units in key names (``_m``, ``_dbm``, ``_mhz``),
NaN and infinity as ``null``, and no Python repr strings: a value that has
no JSON form raises ``TypeError`` instead of being written as ``str(obj)``.

A leaf module like ``cli_support``: the standard library only (numpy and
torch values are recognised by their methods, not imported), so every
folder but the runtime may use it.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

__all__ = ["dumps", "jsonable", "md_table"]


def jsonable(value: Any) -> Any:
    """``value`` as plain JSON types: numpy / torch scalars and arrays, paths, dataclasses, enums.

    NaN and infinity become ``None`` (JSON has neither, and readers in other
    languages refuse them); dict keys become strings; sets are sorted.
    """
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, (set, frozenset)):
        return sorted(jsonable(v) for v in value)
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, int):
        return int(value)
    if isinstance(value, float):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, enum.Enum):
        return jsonable(value.value)
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return jsonable(dataclasses.asdict(value))
    if hasattr(value, "detach"):  # a torch tensor, without importing torch
        value = value.detach().cpu().numpy()
    if hasattr(value, "tolist") and hasattr(value, "dtype"):  # numpy array or scalar
        return jsonable(value.tolist())
    raise TypeError(f"{type(value).__name__} value has no JSON form: {value!r:.80}")


def dumps(obj: Mapping[str, Any], *, schema: str | None = None, **kwargs: Any) -> str:
    """``json.dumps`` of ``jsonable(obj)``, with ``schema`` as the first key when given."""
    body = jsonable(obj)
    if schema is not None:
        body = {"schema": schema, **{k: v for k, v in body.items() if k != "schema"}}
    kwargs.setdefault("allow_nan", False)
    return json.dumps(body, **kwargs)


def md_table(header: Sequence[str], rows: Iterable[Sequence[Any]], align: str | None = None) -> str:
    """A GitHub Markdown table; ``align``: one of ``l``, ``r``, ``c`` per column (default left)."""
    marks = {"l": "---", "r": "---:", "c": ":---:"}
    spec = align or "l" * len(header)
    if len(spec) != len(header) or set(spec) - set(marks):
        raise ValueError(f"align == {align!r}: one of l, r, c for each of {len(header)} columns")
    lines = ["| " + " | ".join(str(h) for h in header) + " |",
             "|" + "|".join(marks[a] for a in spec) + "|"]
    for row in rows:
        cells = ["" if c is None else str(c).replace("|", "\\|") for c in row]
        if len(cells) != len(header):
            raise ValueError(f"a row has {len(cells)} cells, the header {len(header)}: {cells}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
