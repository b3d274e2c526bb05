"""deeplocnet/output.py: the one JSON sanitiser and Markdown table writer, and the JSON convention."""

from __future__ import annotations

import enum
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from deeplocnet.output import dumps, jsonable, md_table


class Colour(enum.Enum):
    RED = "red"


@dataclass
class Row:
    name: str
    value: float


def test_jsonable_makes_plain_json_of_numpy_paths_dataclasses_and_nan() -> None:
    got = jsonable({"a": np.float32(1.5), "b": np.arange(3), "c": [math.nan, np.inf, 2], 3: np.bool_(True),
                    "p": Path("/tmp/x"), "e": Colour.RED, "d": Row("r", np.float64(0.25)), "s": {2, 1}})
    assert got == {"a": 1.5, "b": [0, 1, 2], "c": [None, None, 2], "3": True, "p": "/tmp/x",
                   "e": "red", "d": {"name": "r", "value": 0.25}, "s": [1, 2]}
    assert type(got["a"]) is float and type(got["b"][0]) is int
    json.dumps(got, allow_nan=False)


def test_no_python_repr_in_the_output() -> None:
    with pytest.raises(TypeError, match="object value has no JSON form"):
        jsonable({"x": object()})


def test_dumps_puts_the_schema_first() -> None:
    text = dumps({"seconds": 1.0, "schema": "old", "rmse_m": np.float64(math.nan)}, schema="deeplocnet-x/1")
    assert text.startswith('{"schema": "deeplocnet-x/1"') and json.loads(text)["rmse_m"] is None


def test_md_table() -> None:
    assert md_table(["a", "b"], [[1, None], ["x|y", 2.5]], align="lr") == (
        "| a | b |\n|---|---:|\n| 1 |  |\n| x\\|y | 2.5 |")
    with pytest.raises(ValueError, match="a row has 1 cells"):
        md_table(["a", "b"], [[1]])
