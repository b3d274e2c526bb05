"""Which classifier a run uses: the shipped model, a file, or an analytic stand-in.

    clf = ratio_rule_classifier()            # a LUT classifier, no training needed
    clf, text = resolve_classifier("default")   # or "ratio-rule", or a path
    clf.p_los(de, dr)                        # high when dr ~ de, low when dr >> de

Walls only add loss, so an NLOS link reads *farther* than it is: the rule is
a logistic in ``log(dr / de)``, ``p_LOS = 1 / (1 + exp((log(dr/de) - c) / w))``
with ``c = 0.35`` (about 3 dB of excess loss under FSPL) and ``w = 0.15``.
It knows nothing the filter does not already see; it is *not* the paper's
network and results made with it are labelled as such.
"""

from __future__ import annotations

import json
import os
import tempfile

import numpy as np

from deeplocnet.runtime.classifier import SCHEMA, Classifier


def ratio_rule_classifier(centre: float = 0.35, width: float = 0.15, n_nodes: int = 161,
                          max_distance_m: float = 400.0) -> Classifier:
    """The logistic-in-log-ratio rule tabulated on a log1p grid, loaded as a lut.npz."""
    if not (width > 0 and n_nodes >= 2 and max_distance_m > 0):
        raise ValueError(f"width == {width}, n_nodes == {n_nodes}, max_distance_m == {max_distance_m}: "
                         "must be > 0, >= 2, > 0")
    axis = np.expm1(np.linspace(0.0, np.log1p(max_distance_m), n_nodes))
    de, dr = np.meshgrid(axis, axis, indexing="ij")
    ratio = np.log(np.maximum(dr, 0.05) / np.maximum(de, 0.05))
    p = 1.0 / (1.0 + np.exp(np.clip((ratio - centre) / width, -60, 60)))
    meta = {"schema": SCHEMA, "kind": "lut", "axis_transform": "log1p", "max_error": 0.0,
            "source": {"arch": "ratio-rule stand-in", "centre": centre, "width": width}}
    # through a lut.npz file and Classifier.load: the public, validated path
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "ratio_rule_lut.npz")
        np.savez(path, de_axis=axis, dr_axis=axis, p_los=p.astype(np.float32),
                 meta=np.array(json.dumps(meta)))
        return Classifier.load(path)


STANDIN_NAME = "ratio-rule"


def resolve_classifier(spec: str | None, *, needed: bool = True) -> tuple[Classifier | None, str]:
    """``(classifier, description)`` for a ``--model`` value.

    ``None`` or ``"default"``: the shipped model (``Classifier.load_default()``);
    ``"ratio-rule"``: the analytic stand-in above; anything else: a path to a
    ``model.npz`` or ``lut.npz``. With ``needed`` False (nc only) nothing is
    loaded. A missing shipped model raises a one-line ``ValueError``.
    """
    if not needed:
        return None, "none (nc)"
    if spec is None or spec == "default":
        try:
            clf = Classifier.load_default()
        except (FileNotFoundError, OSError, ValueError) as exc:
            raise ValueError(
                "the shipped classifier (runtime/models/default_lut.npz) is not installed; "
                f"hc/sc/mix need it, or pass --model PATH ({str(exc).splitlines()[0]})"
            ) from None
        return clf, f"shipped default ({_describe(clf)})"
    if spec == STANDIN_NAME:
        return ratio_rule_classifier(), "ratio-rule stand-in (analytic, not the paper's network)"
    clf = Classifier.load(spec)
    return clf, f"{spec} ({_describe(clf)})"


def _describe(clf: Classifier) -> str:
    meta = getattr(clf, "meta", {}) or {}
    src = meta.get("source", meta) if isinstance(meta, dict) else {}
    arch = src.get("arch", "?") if isinstance(src, dict) else "?"
    kind = meta.get("kind", "?") if isinstance(meta, dict) else "?"
    return f"{kind}, arch {arch}"
