"""The classifier as one torch module: raw ``(de, dr)`` in, ``[p_LOS, p_NLOS]`` out.

    net = reference_module(model)   # as trained: unfolded weights, logits / T
    net = folded_module(model)      # the weights model.npz carries (T folded in)
    probs = net(torch.tensor([[3.0, 4.5]]))

Both put the input transform and normalisation inside the module, so the
ONNX graph exported from :func:`folded_module` needs nothing from the caller.
"""

from __future__ import annotations

import numpy as np
import torch
from numpy.typing import NDArray
from torch import nn

from deeplocnet.export.source import ExportModel, _linear_layers


def _sequential(layers: list[int]) -> nn.Sequential:
    try:  # the trainer's builder, so the module is the one it trains
        from deeplocnet.train.models import build_mlp
    except ImportError:  # pragma: no cover - train/ is part of this package
        mods: list[nn.Module] = []
        for i, (a, b) in enumerate(zip(layers[:-1], layers[1:], strict=True)):
            mods += [nn.Linear(a, b)] + ([nn.ReLU()] if i < len(layers) - 2 else [])
        return nn.Sequential(*mods)
    return build_mlp(layers)


class ProbabilityModel(nn.Module):
    """transform -> (x - offset) / scale -> MLP -> / temperature -> softmax."""

    offset: torch.Tensor
    scale: torch.Tensor

    def __init__(
        self,
        net: nn.Sequential,
        transform: str,
        offset: NDArray[np.float32],
        scale: NDArray[np.float32],
        temperature: float = 1.0,
    ) -> None:
        super().__init__()
        self.net = net
        self.log1p = transform == "log1p"
        self.register_buffer("offset", torch.tensor(np.asarray(offset, np.float32)))
        self.register_buffer("scale", torch.tensor(np.asarray(scale, np.float32)))
        self.temperature = float(temperature)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.log1p:  # negative distances clamp to 0, as the runtime does
            x = torch.log1p(torch.clamp(x, min=0.0))
        x = (x - self.offset) / self.scale
        z = self.net(x)
        if self.temperature != 1.0:  # traced as a constant: no op when folded
            z = z / self.temperature
        return torch.softmax(z, dim=-1)


def folded_module(model: ExportModel) -> ProbabilityModel:
    """The exported network: weights exactly as in ``model.npz``."""
    net = _sequential(model.layers)
    linears = [m for m in net if isinstance(m, nn.Linear)]
    with torch.no_grad():
        for lin, w, b in zip(linears, model.weights, model.biases, strict=True):
            lin.weight.copy_(torch.from_numpy(np.ascontiguousarray(w.T)))
            lin.bias.copy_(torch.from_numpy(b))
    return ProbabilityModel(net, model.input_transform, model.input_offset, model.input_scale).eval()


def reference_module(model: ExportModel) -> ProbabilityModel:
    """The network as trained; for a ``.npz`` source, the folded one (all there is)."""
    ckpt = model.checkpoint
    if ckpt is None:
        return folded_module(model)
    net = _sequential(model.layers)
    state = ckpt["state_dict"]
    try:
        net.load_state_dict({k: torch.as_tensor(v) for k, v in state.items()}, strict=True)
    except (RuntimeError, KeyError):  # keys with a wrapper prefix: copy in module order
        mats, vecs = _linear_layers(state, model.origin)
        linears = [m for m in net if isinstance(m, nn.Linear)]
        with torch.no_grad():
            for lin, w, b in zip(linears, mats, vecs, strict=True):
                lin.weight.copy_(torch.as_tensor(np.asarray(w, np.float32)))
                lin.bias.copy_(torch.as_tensor(np.asarray(b, np.float32)))
    net = net.float()
    return ProbabilityModel(
        net,
        model.input_transform,
        model.input_offset,
        model.input_scale,
        float(ckpt["temperature"]),
    ).eval()


def torch_predict(module: nn.Module, x: NDArray[np.floating], batch: int = 65_536) -> NDArray[np.float32]:
    """``module`` over ``(n, 2)`` raw inputs, in batches, without autograd."""
    out = np.empty((x.shape[0], 2), dtype=np.float32)
    with torch.inference_mode():
        for s in range(0, x.shape[0], batch):
            xb = torch.from_numpy(np.ascontiguousarray(x[s : s + batch], dtype=np.float32))
            out[s : s + batch] = module(xb).numpy()
    return out
