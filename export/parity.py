"""Checks that every exported file computes what the network computes.

    x = domain_inputs()                         # (100000, 2) over the LUT domain
    ref = reference_probs(model, x)             # torch, as trained
    rows = [check_npz(path, ref, x), check_onnx(path, ref, x), check_lut(path, model)]
    all(r.ok for r in rows)

Bounds: onnxruntime and numpy (the runtime's ``Classifier``, the one numpy
forward pass) each within ``PARITY_TOL`` (1e-5) of torch on every probability;
the LUT within the tolerance stored in its ``meta`` (2e-3) at
fresh random points and at every cell centre (the export itself measured
every node of the twice-refined grid), or within the caller's ``tolerance``,
with its stated ``max_error`` no more than ``STATED_SLACK`` below what is
measured here; the ``parameters`` in ``meta`` equal to the arrays' sizes;
ONNX at opset ``MIN_OPSET`` or newer with the contract's signature and
metadata. A file a reader refuses (the exporter's, the runtime's,
onnxruntime's) gives a failing row naming the refusal, not an exception:
every check is meant to be handed bad files (tests/test_export_parity_bad_files.py).
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from deeplocnet.export import lut as lutmod
from deeplocnet.export.source import ExportModel, from_npz

PARITY_TOL = 1e-5
N_PARITY = 100_000
# a LUT's stated max_error may be this much below the error measured here: the export measured
# the twice-refined nodes and its own random points, this check other random points, which on a
# coarse grid can find up to 4 % more (17x17: 1.038x; the grids the export picks: 1.000x)
STATED_SLACK = 1.25


@dataclass
class Check:
    """One row of the export table."""

    file: str
    bytes: int
    check: str
    max_error: float | None
    bound: float | None
    ok: bool
    note: str = ""

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def domain_inputs(
    n: int = N_PARITY,
    de_max: float = lutmod.DE_MAX_M,
    dr_max: float = lutmod.DR_MAX_M,
    seed: int = 1,
) -> NDArray[np.float32]:
    """``(n, 2)`` float32 raw ``(de, dr)``: half uniform in metres, half log-uniform."""
    de, dr = lutmod.random_points(de_max, dr_max, n, seed)
    x: NDArray[np.float32] = np.stack([de, dr], axis=1).astype(np.float32)
    return x


def reference_probs(model: ExportModel, x: NDArray[np.float32]) -> NDArray[np.float32]:
    """The torch module as trained (unfolded, logits / T) on ``x``."""
    from deeplocnet.export.torch_model import reference_module, torch_predict

    return torch_predict(reference_module(model), x)


def _size(path: str | os.PathLike[str]) -> int:
    return os.path.getsize(path) if os.path.exists(path) else 0


def _name(path: str | os.PathLike[str], name: str | None) -> str:
    return name or os.path.basename(os.fspath(path))


def check_parameters(path: str | os.PathLike[str], name: str | None = None) -> Check:
    """``meta.parameters`` == the sum of the W/b arrays' sizes, read back without pickle."""
    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(str(z["meta"]))
        total = sum(int(z[k].size) for k in z.files if k != "meta")
        layers = meta.get("layers", [])
    from_layers = sum(a * b + b for a, b in zip(layers[:-1], layers[1:], strict=False))
    ok = int(meta.get("parameters", -1)) == total == from_layers
    note = f"meta {meta.get('parameters')} arrays {total} layers {from_layers}"
    return Check(_name(path, name), _size(path), "parameters", 0.0 if ok else None, 0.0, ok, note)


def check_npz(
    path: str | os.PathLike[str],
    ref: NDArray[np.float32],
    x: NDArray[np.float32],
    name: str | None = None,
    bound: float | None = PARITY_TOL,
    label: str = "numpy vs torch",
) -> Check:
    """The file as the runtime reads it (``Classifier.load``, the one numpy forward pass) vs ``ref``.

    ``from_npz`` validates the file as the exporter reads it back, too.
    """
    from deeplocnet.runtime.classifier import Classifier

    try:
        from_npz(os.fspath(path))
    except ValueError as exc:
        return _refused(path, name, label, bound, f"the exporter's reader refuses it: {exc}")
    try:
        clf = Classifier.load(path)
    except ValueError as exc:
        return _refused(path, name, label, bound, f"the runtime Classifier refuses it: {exc}")
    err = float(np.abs(clf.predict_proba(x[:, 0], x[:, 1]) - ref).max())
    note = f"runtime Classifier, {x.shape[0]} inputs"
    return Check(_name(path, name), _size(path), label, err, bound, bound is None or err <= bound, note)


def _refused(path: str | os.PathLike[str], name: str | None, label: str, bound: float | None,
             why: str) -> Check:
    return Check(_name(path, name), _size(path), label, None, bound, False, why)


def check_onnx(
    path: str | os.PathLike[str],
    ref: NDArray[np.float32],
    x: NDArray[np.float32],
    name: str | None = None,
    bound: float | None = PARITY_TOL,
    label: str = "onnxruntime vs torch",
    full: bool = True,
    ort_format: bool = False,
) -> Check:
    """Checker (full), signature, opset, metadata, and onnxruntime vs ``ref``."""
    from deeplocnet.export.onnx_export import (
        INPUT_NAME,
        MIN_OPSET,
        OUTPUT_NAME,
        check_onnx_file,
        onnx_predict,
        session,
    )

    problems = []
    if full:
        try:
            proto = check_onnx_file(path)
        except Exception as exc:  # noqa: BLE001 - onnx raises DecodeError, ValidationError, ...
            return _refused(path, name, label, bound, f"onnx refuses it: {type(exc).__name__}: {exc}")
        g = proto.graph
        opset = max((o.version for o in proto.opset_import if o.domain in ("", "ai.onnx")), default=0)
        if opset < MIN_OPSET:
            problems.append(f"opset {opset} < {MIN_OPSET}")
        if [i.name for i in g.input] != [INPUT_NAME] or [o.name for o in g.output] != [OUTPUT_NAME]:
            problems.append("input/output names")
        for v in list(g.input) + list(g.output):
            t = v.type.tensor_type
            dims = t.shape.dim
            if t.elem_type != 1 or len(dims) != 2 or dims[0].HasField("dim_value") or dims[1].dim_value != 2:
                problems.append(f"{v.name} is not float32 [batch, 2]")
        props = {p.key for p in proto.metadata_props}
        if "deeplocnet_meta" not in props or "parameters" not in props:
            problems.append("metadata_props lack the meta")
    try:  # onnxruntime's errors are plain Exception subclasses (Fail, InvalidArgument, ...)
        sess = session(path, ort_format=ort_format)
        got = onnx_predict(sess, x)
    except Exception as exc:  # noqa: BLE001
        return _refused(path, name, label, bound, "; ".join(
            [*problems, f"onnxruntime refuses it: {type(exc).__name__}: {exc}"]))
    err = float(np.abs(got - ref).max())
    # a batch of one: the dynamic dimension really is dynamic
    try:
        got1 = onnx_predict(sess, x[:1])
        err = max(err, float(np.abs(got1 - ref[:1]).max()))
    except Exception as exc:  # noqa: BLE001
        problems.append(f"a batch of 1 fails: {type(exc).__name__}")
    what = "full checker ok" if full else "ORT format loads"
    note = "; ".join(problems) or f"{what}, {x.shape[0]} inputs"
    ok = (bound is None or err <= bound) and not problems
    return Check(_name(path, name), _size(path), label, err, bound, ok, note)


def check_lut(
    path: str | os.PathLike[str],
    model: ExportModel,
    name: str | None = None,
    n_random: int = N_PARITY,
    seed: int = 7,
    max_centres: int | None = None,
    tolerance: float | None = None,
) -> Check:
    """The LUT against the network at fresh random points and every cell centre.

    Uses :func:`deeplocnet.export.lut.interpolate` (independent of the
    runtime's arithmetic) and also the runtime's reader; both must be within
    ``tolerance`` (default: the one the file states), and so must its stored
    ``max_error``, which must also be true: at least the error measured here
    over ``STATED_SLACK``. ``max_centres`` checks a seeded sample of the
    centres instead of all.
    """
    from deeplocnet.runtime.classifier import Classifier

    label = "lut vs network"
    try:
        with np.load(path, allow_pickle=False) as z:
            de_a, dr_a, table = z["de_axis"], z["dr_axis"], z["p_los"]
            meta = json.loads(str(z["meta"]))
        transform = meta["axis_transform"]
        tol = float(meta.get("tolerance", lutmod.TOLERANCE)) if tolerance is None else float(tolerance)
        clf = Classifier.load(path)
    except (KeyError, TypeError, ValueError, OSError) as exc:
        return _refused(path, name, label, tolerance, f"the runtime Classifier or this check refuses it: "
                        f"{type(exc).__name__}: {exc}")
    de_r, dr_r = lutmod.random_points(float(de_a[-1]), float(dr_a[-1]), n_random, seed)
    # every cell centre (the export measured nodes, edge midpoints and other random points)
    u = [lutmod.forward(transform, a) for a in (de_a, dr_a)]
    c_de, c_dr = (lutmod.inverse(transform, 0.5 * (t[1:] + t[:-1])) for t in u)
    mde, mdr = (m.ravel() for m in np.meshgrid(c_de, c_dr, indexing="ij"))
    if max_centres is not None and max_centres < mde.size:  # a seeded sample, for quick tests
        pick = np.random.default_rng(seed).choice(mde.size, size=max_centres, replace=False)
        mde, mdr = mde[pick], mdr[pick]
    de = np.concatenate([de_r, mde])
    dr = np.concatenate([dr_r, mdr])
    fn, _ = lutmod.as_predictor(model)
    truth = lutmod.evaluate(fn, de, dr)
    err_ref = float(np.abs(lutmod.interpolate(de_a, dr_a, table, transform, de, dr) - truth).max())
    rt = clf.predict_proba(de, dr)[:, 0].astype(np.float64)
    err_rt = float(np.abs(rt - truth).max())
    err = max(err_ref, err_rt)
    stated_v = meta.get("max_error")
    is_number = isinstance(stated_v, (int, float)) and not isinstance(stated_v, bool)
    stated = float(stated_v) if is_number else np.inf
    honest = bool(np.isfinite(stated)) and err <= STATED_SLACK * stated + 1e-6
    ok = err <= tol and stated <= tol and honest
    note = (
        f"{table.shape[0]}x{table.shape[1]} {transform}, stated {stated:.2e}, "
        f"runtime {err_rt:.2e}, {de.size} points"
    )
    if not honest:
        note += f"; the stated max_error is false: {err:.2e} measured"
    return Check(_name(path, name), _size(path), label, err, tol, ok, note)
