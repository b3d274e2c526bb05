"""Evaluation metrics against values worked out by hand on a small example."""

from __future__ import annotations

import math

import numpy as np
import pytest

from deeplocnet.train.metrics import (
    classification_metrics,
    confusion,
    expected_calibration_error,
    recall_by_band,
    roc_auc,
)

# five pairs: LOS, LOS, NLOS, NLOS, LOS
LOS = np.array([True, True, False, False, True])
P = np.array([0.9, 0.4, 0.6, 0.1, 0.9])


def test_confusion_by_hand() -> None:
    # predicted LOS (p >= 0.5): 0.9 (LOS, TP), 0.6 (NLOS, FP), 0.9 (LOS, TP)
    assert confusion(LOS, P) == {"TP": 2, "FP": 1, "TN": 1, "FN": 1}


def test_metrics_by_hand() -> None:
    m = classification_metrics(LOS, P)
    assert m["n"] == 5
    assert m["accuracy"] == pytest.approx(3 / 5)
    # recall LOS 2/3, recall NLOS 1/2
    assert m["balanced_accuracy"] == pytest.approx((2 / 3 + 1 / 2) / 2)
    # LOS scores 0.9, 0.4, 0.9 vs NLOS 0.6, 0.1: 5 of 6 pairs ordered right
    assert m["roc_auc"] == pytest.approx(5 / 6)
    # bins: [0.9]x2 (both LOS) |1.8-2|, [0.4] LOS |0.4-1|, [0.6] NLOS 0.6, [0.1] NLOS 0.1
    assert m["ece"] == pytest.approx((0.2 + 0.6 + 0.6 + 0.1) / 5)
    nll = -(2 * math.log(0.9) + math.log(0.4) + math.log(0.4) + math.log(0.9)) / 5
    assert m["nll"] == pytest.approx(nll)
    assert m["los_share"] == pytest.approx(0.6)


def test_auc_ties_count_half() -> None:
    assert roc_auc([True, False], [0.5, 0.5]) == pytest.approx(0.5)
    assert roc_auc([True, True, False], [0.7, 0.3, 0.3]) == pytest.approx(0.75)
    assert roc_auc([True, True], [0.2, 0.3]) is None


def test_auc_matches_pairwise_loop(rng: np.random.Generator) -> None:
    y = rng.random(300) < 0.3
    p = np.round(rng.random(300), 2)  # rounding makes ties
    pos, neg = p[y], p[~y]
    ref = np.mean([(a > b) + 0.5 * (a == b) for a in pos for b in neg])
    assert roc_auc(y, p) == pytest.approx(ref)


def test_ece_perfect_and_edge_bins() -> None:
    assert expected_calibration_error([True, False], [1.0, 0.0]) == 0.0
    y = np.array([True] * 3 + [False] * 7)
    assert expected_calibration_error(y, np.full(10, 0.3)) == pytest.approx(0.0)


def test_bad_inputs() -> None:
    with pytest.raises(ValueError, match="within"):
        classification_metrics([True], [1.5])
    with pytest.raises(ValueError, match="values"):
        classification_metrics([True, False], [0.5])


def test_recall_by_band_by_hand() -> None:
    los = [True, True, False, False, True, False]
    p = [0.9, 0.2, 0.1, 0.7, 0.6, 0.4]
    de = [1.0, 1.5, 1.9, 3.0, 4.0, 12.0]
    bands = recall_by_band(los, p, de, [0.0, 2.0, 5.0, 15.0])
    assert [b["de"] for b in bands] == [[0.0, 2.0], [2.0, 5.0], [5.0, 15.0]]
    # 0-2 m: LOS 0.9 right, 0.2 wrong; NLOS 0.1 right
    assert bands[0] == {"de": [0.0, 2.0], "n_los": 2, "n_nlos": 1, "los_recall": 0.5, "nlos_recall": 1.0}
    # 2-5 m: NLOS at 0.7 called LOS, LOS at 0.6 right
    assert bands[1]["los_recall"] == 1.0 and bands[1]["nlos_recall"] == 0.0
    # 5-15 m: no LOS pair, so no LOS recall
    assert bands[2]["n_los"] == 0 and bands[2]["los_recall"] is None and bands[2]["nlos_recall"] == 1.0
    with pytest.raises(ValueError, match="band edges"):
        recall_by_band(los, p, de, [0.0, 5.0, 5.0])
    with pytest.raises(ValueError, match="de holds 2 values"):
        recall_by_band(los, p, de[:2], [0.0, 5.0])
