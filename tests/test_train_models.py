"""Networks A-D follow Table I; their true parameter counts (NOTES erratum 1)."""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")

from deeplocnet.train.models import (  # noqa: E402
    ARCHITECTURES,
    PAPER_UNIT_COUNTS,
    TINY_PARAMETER_BUDGET,
    TRUE_PARAMETER_COUNTS,
    build_mlp,
    parameter_count,
    unit_count,
)


def test_true_parameter_counts() -> None:
    assert TRUE_PARAMETER_COUNTS == {"A": 6602, "B": 12702, "C": 2634102, "D": 454202}
    for arch, expected in TRUE_PARAMETER_COUNTS.items():
        net = build_mlp(ARCHITECTURES[arch])
        assert sum(p.numel() for p in net.parameters()) == expected
        assert parameter_count(ARCHITECTURES[arch]) == expected


def test_paper_counts_are_units() -> None:
    for arch, units in PAPER_UNIT_COUNTS.items():
        assert unit_count(ARCHITECTURES[arch]) == units
    assert PAPER_UNIT_COUNTS["D"] == 1762


def test_table_one_layers() -> None:
    assert ARCHITECTURES["D"] == [2, 10, 20, 50, 100, 200, 1000, 200, 100, 50, 20, 10, 2]
    weight_layers = {"A": 5, "B": 8, "C": 9, "D": 12}  # Table I header row
    for arch, n in weight_layers.items():
        assert len(ARCHITECTURES[arch]) - 1 == n


def test_relu_between_layers_none_at_the_end() -> None:
    net = build_mlp(ARCHITECTURES["A"])
    kinds = [type(m).__name__ for m in net]
    assert kinds == ["Linear", "ReLU"] * 4 + ["Linear"]


def test_tiny_budget() -> None:
    assert parameter_count(ARCHITECTURES["tiny"]) <= TINY_PARAMETER_BUDGET


def test_bad_layers_rejected() -> None:
    with pytest.raises(ValueError, match="layers"):
        parameter_count([2])
