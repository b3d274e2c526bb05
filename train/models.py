"""The classifier networks: the paper's A-D (Table I) and a small ``tiny``.

    layers = ARCHITECTURES["D"]          # [2, 10, 20, ..., 10, 2]
    net = build_mlp(layers)              # nn.Sequential of Linear/ReLU, logits out
    parameter_count(layers)              # 454202 weights + biases

Every network maps the transformed ``(de, dr)`` pair (2 inputs) to two logits
``[LOS, NLOS]``: fully connected layers with ReLU between them and a softmax
at the end (applied by the loss and by the callers, not inside the module).
The original code put a ReLU before the softmax; Table I does not, nor do we.

Table I's "number of parameters" row counts units, not weights (NOTES
erratum 1); ``PAPER_UNIT_COUNTS`` keeps the paper's figures beside the true
counts so both can be reported.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # torch is imported lazily so `deeplocnet --help` stays fast
    from torch import nn

# Table I, read layer by layer (FCN(in, out) sizes).
ARCHITECTURES: dict[str, list[int]] = {
    "A": [2, 10, 20, 50, 100, 2],
    "B": [2, 10, 20, 50, 100, 50, 20, 10, 2],
    "C": [2, 10, 20, 50, 100, 200, 500, 1000, 2000, 2],
    "D": [2, 10, 20, 50, 100, 200, 1000, 200, 100, 50, 20, 10, 2],
    # Ours: at most 2,000 real parameters. The input is two scalars, so the
    # decision boundary is a curve in the (log de, log dr) plane; two hidden
    # layers of 32 and one of 16 have room for it (1,714 parameters).
    "tiny": [2, 32, 32, 16, 2],
}

# What Table I prints as "Number of Parameters" (really the unit count).
PAPER_UNIT_COUNTS: dict[str, int] = {"A": 182, "B": 262, "C": 3882, "D": 1762}

# The true weight + bias counts, asserted by the tests.
TRUE_PARAMETER_COUNTS: dict[str, int] = {"A": 6602, "B": 12702, "C": 2634102, "D": 454202}

TINY_PARAMETER_BUDGET = 2000


def parameter_count(layers: list[int]) -> int:
    """Weights plus biases of a fully connected network with these unit counts."""
    if len(layers) < 2 or any(int(u) < 1 for u in layers):
        raise ValueError(f"layers == {layers!r}, need at least two positive unit counts")
    return sum(a * b + b for a, b in zip(layers[:-1], layers[1:], strict=False))


def unit_count(layers: list[int]) -> int:
    """Units beyond the input layer: what the paper's Table I calls parameters."""
    return sum(layers[1:])


def layers_for(arch: str) -> list[int]:
    """The unit counts of a named architecture (``A``, ``B``, ``C``, ``D``, ``tiny``)."""
    if arch not in ARCHITECTURES:
        raise ValueError(f"arch == {arch!r}, must be one of {', '.join(ARCHITECTURES)}")
    return list(ARCHITECTURES[arch])


def build_mlp(layers: list[int]) -> nn.Sequential:
    """``nn.Sequential`` of ``Linear`` and ``ReLU`` (none after the last layer)."""
    from torch import nn

    parameter_count(layers)  # validates
    mods: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(layers[:-1], layers[1:], strict=False)):
        mods.append(nn.Linear(a, b))
        if i < len(layers) - 2:
            mods.append(nn.ReLU())
    return nn.Sequential(*mods)
