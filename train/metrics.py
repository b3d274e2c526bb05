"""Classification metrics for p_LOS, in numpy (LOS is the positive class).

    m = classification_metrics(los, p_los)     # los: (n,) bool, p_los: (n,) in [0, 1]
    m["balanced_accuracy"], m["confusion"]["TP"], m["ece"]

A pair is predicted LOS when ``p_los >= threshold`` (0.5). ``roc_auc`` is the
Mann-Whitney statistic with tied scores counted one half; ``ece`` is the
expected calibration error of p_LOS over ``n_bins`` equal-width bins on
[0, 1] (the last bin includes 1.0). Metrics undefined for the data (AUC with
one class present) are ``None`` so the result stays valid JSON.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deeplocnet.output import jsonable


def _inputs(los: ArrayLike, p_los: ArrayLike) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    y = np.asarray(los).astype(bool).ravel()
    p = np.asarray(p_los, dtype=np.float64).ravel()
    if y.shape != p.shape:
        raise ValueError(f"los has {y.size} values, p_los has {p.size}")
    if not np.all(np.isfinite(p)) or np.any(p < 0) or np.any(p > 1):
        raise ValueError("p_los must be finite and within [0, 1]")
    return y, p


def confusion(los: ArrayLike, p_los: ArrayLike, *, threshold: float = 0.5) -> dict[str, int]:
    """TP/FP/TN/FN with LOS as the positive class."""
    y, p = _inputs(los, p_los)
    pred = p >= threshold
    return {
        "TP": int(np.sum(pred & y)), "FP": int(np.sum(pred & ~y)),
        "TN": int(np.sum(~pred & ~y)), "FN": int(np.sum(~pred & y)),
    }


def roc_auc(los: ArrayLike, p_los: ArrayLike) -> float | None:
    """Probability a random LOS pair scores above a random NLOS pair (ties count 1/2)."""
    y, p = _inputs(los, p_los)
    n_pos, n_neg = int(y.sum()), int((~y).sum())
    if n_pos == 0 or n_neg == 0:
        return None
    order = np.argsort(p, kind="mergesort")
    sorted_p = p[order]
    ranks = np.empty(p.size, dtype=np.float64)
    # average ranks (1-based) over runs of tied scores
    _, start, counts = np.unique(sorted_p, return_index=True, return_counts=True)
    avg = start + (counts + 1) / 2.0
    ranks[order] = np.repeat(avg, counts)
    u = ranks[y].sum() - n_pos * (n_pos + 1) / 2.0
    return float(u / (n_pos * n_neg))


def expected_calibration_error(los: ArrayLike, p_los: ArrayLike, *, n_bins: int = 10) -> float:
    """Sum over bins of (bin share) * |mean p_LOS - LOS frequency|."""
    if n_bins < 1:
        raise ValueError(f"n_bins == {n_bins}, must be >= 1")
    y, p = _inputs(los, p_los)
    if p.size == 0:
        return float("nan")
    idx = np.minimum((p * n_bins).astype(np.int64), n_bins - 1)
    sum_p = np.bincount(idx, weights=p, minlength=n_bins)
    sum_y = np.bincount(idx, weights=y.astype(np.float64), minlength=n_bins)
    return float(np.sum(np.abs(sum_p - sum_y)) / p.size)


def classification_metrics(
    los: ArrayLike, p_los: ArrayLike, *, threshold: float = 0.5, n_bins: int = 10
) -> dict[str, Any]:
    """accuracy, balanced_accuracy, confusion, roc_auc, ece, nll, los_share, n."""
    y, p = _inputs(los, p_los)
    c = confusion(y, p, threshold=threshold)
    n = int(y.size)
    recalls = []
    if c["TP"] + c["FN"]:
        recalls.append(c["TP"] / (c["TP"] + c["FN"]))
    if c["TN"] + c["FP"]:
        recalls.append(c["TN"] / (c["TN"] + c["FP"]))
    # log loss with p clipped away from 0 and 1 (float32 softmax saturates)
    pc = np.clip(np.where(y, p, 1.0 - p), 1e-7, 1.0)
    return {
        "n": n,
        "accuracy": (c["TP"] + c["TN"]) / n if n else None,
        "balanced_accuracy": float(np.mean(recalls)) if recalls else None,
        "confusion": c,
        "roc_auc": roc_auc(y, p),
        "ece": expected_calibration_error(y, p, n_bins=n_bins) if n else None,
        "nll": float(-np.mean(np.log(pc))) if n else None,
        "los_share": float(y.mean()) if n else None,
    }


def check_band_edges(edges: list[float]) -> None:
    if len(edges) < 2 or any(not b > a for a, b in zip(edges[:-1], edges[1:], strict=True)):
        raise ValueError(f"band edges == {edges!r}, must be at least two increasing values")


def recall_by_band(
    los: ArrayLike, p_los: ArrayLike, de: ArrayLike, edges: list[float], *, threshold: float = 0.5
) -> list[dict[str, Any]]:
    """Per distance band ``[edges[i], edges[i+1])``: pairs and recall of each class.

    Shows where a classifier errs: which class, at what range. A recall is
    ``None`` when its band holds no pair of that class.
    """
    y, p = _inputs(los, p_los)
    d = np.asarray(de, dtype=np.float64).reshape(-1)
    if d.size != y.size:
        raise ValueError(f"de holds {d.size} values for {y.size} labels")
    check_band_edges(edges)
    out = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        m = (d >= a) & (d < b)
        called_los = p[m] >= threshold
        n_los, n_nlos = int(y[m].sum()), int((~y[m]).sum())
        out.append({
            "de": [a, b], "n_los": n_los, "n_nlos": n_nlos,
            "los_recall": float(called_los[y[m]].mean()) if n_los else None,
            "nlos_recall": float((~called_los[~y[m]]).mean()) if n_nlos else None,
        })
    return out


def json_safe(value: Any) -> Any:
    """``value`` as plain JSON types (NaN/inf as None): :func:`deeplocnet.output.jsonable`."""
    return jsonable(value)
