"""Train one LOS/NLOS classifier on labelled pairs; returns a checkpoint dict.

    pairs = load_pairs("data.npz")
    ckpt = train_classifier(pairs, arch="D", seed=0, epochs=10)
    save_checkpoint(ckpt, "model.pt")

Recipe: inputs through ``log1p`` then standardised on the training part;
a validation split for early stopping (best validation loss, ``patience``
epochs) and calibration: a random ``val_fraction`` of the pairs, or every
pair of ``val_layouts`` (whole buildings held out of training); Adam on cross-entropy
with class weights (``pair_weights``; by default by distance bin, so the
training buildings' share of LOS at each distance weighs less). Temperature scaling
fits T on the validation logits by minimising the (unweighted) log loss and
is kept when ``calibrate="always"``, or with ``"auto"`` when the validation
ECE before it is above 0.05.

Deterministic on CPU for a seed: torch's global seed, a ``torch.Generator``
for the shuffles, ``numpy.random.default_rng(seed)`` for the splits,
``torch.use_deterministic_algorithms(True)`` and 2 threads.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from deeplocnet.progress import bar as progress_bar
from deeplocnet.sim.dataset import LabelledPairs
from deeplocnet.train.checkpoint import make_checkpoint
from deeplocnet.train.metrics import classification_metrics, expected_calibration_error
from deeplocnet.train.models import layers_for, parameter_count
from deeplocnet.train.transform import InputTransform

CLASS_WEIGHTS = ("balanced", "none", "distance")
DISTANCE_BINS = 32  # equal-width bins of log1p(de) for class_weight="distance"
DISTANCE_POWER = 0.5  # 1 would balance each bin fully; docs/MODEL.md has the ablation
CALIBRATE = ("auto", "always", "never")
ECE_LIMIT = 0.05


def _check(name: str, value: float, ok: bool, rule: str) -> None:
    if not ok:
        raise ValueError(f"{name} == {value!r}, must be {rule}")


def fit_temperature(z: NDArray[np.float64], los: NDArray[np.bool_]) -> float:
    """T > 0 minimising the log loss of sigmoid(z / T), z = logit_LOS - logit_NLOS.

    Golden-section search on log T in [log 0.05, log 20]; the loss is convex
    in 1/T, so the search finds the optimum to ~1e-4 in log T.
    """
    s = np.where(los, 1.0, -1.0) * z

    def nll(log_t: float) -> float:
        return float(np.mean(np.logaddexp(0.0, -s / math.exp(log_t))))

    a, b = math.log(0.05), math.log(20.0)
    g = (math.sqrt(5) - 1) / 2
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = nll(c), nll(d)
    while b - a > 1e-4:
        if fc < fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = nll(c)
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = nll(d)
    return math.exp((a + b) / 2)


def pair_weights(
    de: NDArray[np.float64], los: NDArray[np.bool_], fit_idx: NDArray[np.int64], class_weight: str,
    power: float = DISTANCE_POWER,
) -> NDArray[np.float32]:
    """Per-pair loss weights, counted on ``fit_idx`` (the training part), for every pair.

    ``balanced``: ``n / (2 n_c)`` per class. ``distance``: that weight
    counted within each of ``DISTANCE_BINS`` bins of ``log1p(de)``, raised to
    ``power``. The training buildings' share of LOS at a distance
    (0.20 at 10-15 m in the shared plans, docs/MODEL.md) does not carry over to an open
    hall; fully balanced bins forget it, which loses in dense offices, so the
    weight goes halfway (in log). A bin holding one class keeps weight 1.
    ``none``: all 1.
    """
    w = np.ones(de.size, dtype=np.float32)
    if class_weight == "none":
        return w
    if class_weight == "balanced":
        bins = np.zeros(de.size, dtype=np.int64)
    else:
        u = np.log1p(de)
        edges = np.linspace(0.0, float(u[fit_idx].max()), DISTANCE_BINS + 1)[1:-1]
        bins = np.searchsorted(edges, u, side="right")
    nb = int(bins.max()) + 1
    counts = np.zeros((nb, 2))
    np.add.at(counts, (bins[fit_idx], los[fit_idx].astype(np.int64)), 1.0)
    both = (counts > 0).all(axis=1, keepdims=True)
    table = np.where(both, counts.sum(axis=1, keepdims=True) / (2.0 * np.maximum(counts, 1.0)), 1.0)
    if class_weight == "distance":
        table = table ** power
    return table[bins, los.astype(np.int64)].astype(np.float32)


def train_classifier(
    pairs: LabelledPairs,
    *,
    arch: str,
    seed: int,
    epochs: int = 10,
    batch_size: int = 2048,
    learning_rate: float = 1e-3,
    val_fraction: float = 0.1,
    patience: int = 3,
    class_weight: str = "distance",
    distance_power: float = DISTANCE_POWER,
    calibrate: str = "auto",
    input_transform: str = "log1p",
    val_layouts: list[str] | None = None,
    data_description: str | None = None,
    threads: int = 2,
    progress: bool = True,
) -> dict[str, Any]:
    """Train ``arch`` on ``pairs`` and return the checkpoint (see checkpoint.py).

    Steps: check the recipe, split off the validation pairs, make the tensors,
    fit with early stopping (:func:`_fit`), calibrate on the validation logits
    (:func:`_calibrate`), assemble the checkpoint.
    """
    import torch

    from deeplocnet.train.models import build_mlp

    layers = layers_for(arch)
    _check_recipe(epochs=epochs, batch_size=batch_size, learning_rate=learning_rate,
                  val_fraction=val_fraction, patience=patience, class_weight=class_weight,
                  calibrate=calibrate, distance_power=distance_power)
    is_val = _validation_mask(pairs, seed=seed, val_fraction=val_fraction, val_layouts=val_layouts)
    n_val = int(is_val.sum())

    torch.set_num_threads(threads)
    torch.manual_seed(seed)
    torch.use_deterministic_algorithms(True)
    gen = torch.Generator().manual_seed(seed)
    val_idx, tr_idx = np.flatnonzero(is_val), np.flatnonzero(~is_val)

    transform = InputTransform.fit(pairs.de[tr_idx], pairs.dr[tr_idx], kind=input_transform)
    x_all = torch.from_numpy(transform.apply(pairs.de, pairs.dr))
    y_all = torch.from_numpy((~pairs.los).astype(np.int64))  # class 0 = LOS, 1 = NLOS
    w_all = torch.from_numpy(pair_weights(pairs.de, pairs.los, tr_idx, class_weight, distance_power))
    train = _Part(x_all[tr_idx], y_all[tr_idx], w_all[tr_idx])
    val = _Part(x_all[val_idx], y_all[val_idx], w_all[val_idx])

    net = build_mlp(layers)
    fit = _fit(net, train, val, gen, arch=arch, epochs=epochs, batch_size=batch_size,
               learning_rate=learning_rate, patience=patience, progress=progress)
    temperature, metrics, ece_raw = _calibrate(fit.val_logits, pairs.los[val_idx], calibrate)
    metrics.update({"split": "validation", "ece_before_calibration": ece_raw,
                    "best_epoch": fit.best_epoch, "epochs_run": len(fit.history)})
    desc = data_description or pairs.describe()
    return make_checkpoint(
        arch=arch, layers=layers, state_dict=net.state_dict(),
        transform_meta=transform.to_meta(), temperature=temperature,
        training_data={"description": desc, "sha256": pairs.fingerprint(), "units": pairs.units},
        metrics=metrics,
        training={"seed": seed, "epochs": epochs, "batch_size": batch_size,
                  "learning_rate": learning_rate, "val_fraction": val_fraction,
                  "val_layouts": list(val_layouts or []), "patience": patience,
                  "class_weight": class_weight, "calibrate": calibrate,
                  **({"distance_power": distance_power} if class_weight == "distance" else {}),
                  "optimizer": "Adam", "loss": "cross-entropy", "n_train": int(len(train.x)),
                  "n_val": int(n_val), "parameters": parameter_count(layers),
                  "seconds": round(fit.seconds, 2), "history": fit.history},
    )


def _check_recipe(*, epochs: int, batch_size: int, learning_rate: float, val_fraction: float,
                  patience: int, class_weight: str, calibrate: str, distance_power: float) -> None:
    _check("epochs", epochs, epochs >= 1, ">= 1")
    _check("batch_size", batch_size, batch_size >= 1, ">= 1")
    _check("learning_rate", learning_rate, learning_rate > 0, "> 0")
    _check("val_fraction", val_fraction, 0 < val_fraction < 1, "in (0, 1)")
    _check("patience", patience, patience >= 1, ">= 1")
    _check("class_weight", class_weight, class_weight in CLASS_WEIGHTS, f"one of {CLASS_WEIGHTS}")
    _check("calibrate", calibrate, calibrate in CALIBRATE, f"one of {CALIBRATE}")
    _check("distance_power", distance_power, 0 <= distance_power <= 1, "in [0, 1]")


def _validation_mask(pairs: LabelledPairs, *, seed: int, val_fraction: float,
                     val_layouts: list[str] | None) -> NDArray[np.bool_]:
    """(n,) True for the validation pairs; both parts big enough and holding both classes."""
    n = len(pairs)
    if val_layouts:
        # validation = whole layouts the network never trains on, so early stopping and
        # calibration see the gap between buildings, not only between pairs
        is_val = pairs.layout_mask(val_layouts, "val_layouts")
    else:
        is_val = np.zeros(n, dtype=bool)
        is_val[np.random.default_rng(seed).permutation(n)[:int(round(n * val_fraction))]] = True
    n_val = int(is_val.sum())
    _check("len(pairs)", n, n >= 20 and n_val >= 10 and n - n_val >= 10,
           "enough for >= 10 training and >= 10 validation pairs")
    if pairs.los.all() or not pairs.los.any():
        raise ValueError("the training data holds only one class (all LOS or all NLOS)")
    if pairs.los[is_val].all() or not pairs.los[is_val].any():
        raise ValueError("the validation split holds only one class")
    out: NDArray[np.bool_] = is_val
    return out


@dataclass
class _Part:
    """Inputs, labels and loss weights of the training or the validation pairs (torch tensors)."""

    x: Any
    y: Any
    w: Any


@dataclass
class _Fit:
    history: list[dict[str, float]]
    best_epoch: int
    seconds: float
    val_logits: Any   # the best network's validation logits (torch, (n_val, 2))


def _fit(net: Any, train: _Part, val: _Part, gen: Any, *, arch: str, epochs: int, batch_size: int,
         learning_rate: float, patience: int, progress: bool) -> _Fit:
    """Adam on the weighted cross-entropy; early stopping on the validation loss (best state kept)."""
    import torch

    opt = torch.optim.Adam(net.parameters(), lr=learning_rate)
    per_pair = torch.nn.CrossEntropyLoss(reduction="none")

    def loss_fn(z: torch.Tensor, y: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
        return (per_pair(z, y) * w).sum() / w.sum()

    def val_loss_and_logits() -> tuple[float, torch.Tensor]:
        net.eval()
        with torch.no_grad():
            z = torch.cat([net(val.x[s:s + 65536]) for s in range(0, len(val.x), 65536)])
        net.train()
        return float(loss_fn(z, val.y, val.w)), z

    history: list[dict[str, float]] = []
    best_loss, best_state, best_epoch, bad = math.inf, None, 0, 0
    t0 = time.perf_counter()
    n_tr = len(train.x)
    steps = (n_tr + batch_size - 1) // batch_size
    for epoch in range(1, epochs + 1):
        order = torch.randperm(n_tr, generator=gen)
        # deeplocnet.progress: on stderr only when it is a terminal, off with --quiet
        pb = progress_bar(steps, desc=f"{arch} epoch {epoch}/{epochs}", mininterval=1.0) if progress else None
        total = 0.0
        for k in range(steps):
            idx = order[k * batch_size:(k + 1) * batch_size]
            opt.zero_grad(set_to_none=True)
            loss = loss_fn(net(train.x[idx]), train.y[idx], train.w[idx])
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(idx)
            if pb is not None:
                pb.update()
                if k % 50 == 0:
                    pb.set_postfix_str(f"loss={float(loss.detach()):.4f}")
        if pb is not None:
            pb.close()
        v_loss, _ = val_loss_and_logits()
        history.append({"epoch": epoch, "train_loss": total / n_tr, "val_loss": v_loss})
        if progress:
            print(f"{arch} epoch {epoch}/{epochs}: train loss {total / n_tr:.4f}, "
                  f"val loss {v_loss:.4f}", file=sys.stderr)
        if v_loss < best_loss - 1e-5:
            best_loss, best_epoch, bad = v_loss, epoch, 0
            best_state = {k: v.detach().clone() for k, v in net.state_dict().items()}
        else:
            bad += 1
            if bad >= patience:
                break
    seconds = time.perf_counter() - t0
    assert best_state is not None
    net.load_state_dict(best_state)
    _, z_va = val_loss_and_logits()
    return _Fit(history, best_epoch, seconds, z_va)


def _calibrate(z_va: Any, los_va: NDArray[np.bool_], calibrate: str
               ) -> tuple[float, dict[str, Any], float]:
    """(temperature, validation metrics after it, ECE before it): T fitted when ``calibrate`` asks."""
    zd = (z_va[:, 0] - z_va[:, 1]).double().numpy()
    p_raw = 0.5 * (1.0 + np.tanh(0.5 * zd))
    ece_raw = expected_calibration_error(los_va, p_raw)
    temperature = 1.0
    if calibrate == "always" or (calibrate == "auto" and ece_raw > ECE_LIMIT):
        temperature = fit_temperature(zd, los_va)
    p_va = 0.5 * (1.0 + np.tanh(0.5 * zd / temperature))
    return temperature, classification_metrics(los_va, p_va), ece_raw
