"""Small checkpoints for tests and demos, in the trainer's exact format.

ckpt = random_checkpoint([2, 16, 8, 2], seed=0)        # a dict, as torch.save'd
ckpt = random_checkpoint([2, 16, 8, 2], sharpness=8.0)  # steeper p_LOS, like a trained net
torch.save(ckpt, "model.pt")
"""

from __future__ import annotations

from typing import Any

from deeplocnet import __version__


def random_checkpoint(
    layers: list[int],
    *,
    seed: int = 0,
    transform: str = "log1p",
    temperature: float = 1.5,
    sharpness: float = 1.0,
    arch: str = "tiny",
) -> dict[str, Any]:
    """A checkpoint dict with random weights (seeded) and plausible normalisation.

    ``sharpness`` scales the last layer so the decision boundary is as steep
    as a trained network's (random initial weights give p_LOS near 0.5).
    """
    import torch

    from deeplocnet.export.torch_model import _sequential

    gen = torch.Generator().manual_seed(seed)
    net = _sequential(layers)
    with torch.no_grad():
        for p in net.parameters():
            p.copy_(torch.randn(p.shape, generator=gen) * (1.0 / max(1, p.shape[-1]) ** 0.5))
        net[-1].weight.mul_(sharpness)
    log = transform == "log1p"
    return {
        "format": "deeplocnet-checkpoint-1",
        "arch": arch,
        "layers": list(layers),
        "state_dict": net.state_dict(),
        "input_transform": transform,
        "input_offset": [1.8, 2.2] if log else [15.0, 40.0],
        "input_scale": [1.0, 1.3] if log else [10.0, 100.0],
        "temperature": temperature,
        "training_data": {"description": f"random weights, seed {seed}", "sha256": "0" * 64, "units": "m"},
        "metrics": {"accuracy": 0.5},
        "version": __version__,
    }
