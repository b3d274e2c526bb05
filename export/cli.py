"""``export-model``: checkpoint -> model.onnx, model.npz, lut.npz, checked.

    export-model --checkpoint model.pt --out phone/          # all three formats
    export-model --out phone/ --formats npz,lut --fp16       # the shipped default
    export-model --checkpoint model.pt --out d --int8 --ort --json

Every file is written under a hidden temp name, checked (parity against the
torch network on 100,000 inputs, the LUT against its bound, the parameter
count), and renamed to its final name only if every check passes. The table
(file, bytes, check, max error) goes to stdout, or to stderr with ``--json``
(then one JSON object on stdout). Exit 0 when all checks pass, 1 when one
fails, 2 on bad input (one line on stderr naming the file or option).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import json
import os
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from deeplocnet.cli_support import HelpFormatter, deprecated_alias, guarded
from deeplocnet.export._io import jsonable, temp_name
from deeplocnet.output import dumps

FORMATS = ("onnx", "npz", "lut")
NAMES = {
    "onnx": "model.onnx",
    "npz": "model.npz",
    "lut": "lut.npz",
    "fp16": "model_fp16.npz",
    "int8": "model_int8.onnx",
    "ort": "model.ort",
    "int8_ort": "model_int8.ort",
}


def build_parser() -> argparse.ArgumentParser:
    from deeplocnet.export import lut

    p = argparse.ArgumentParser(
        prog="export-model",
        description=__doc__.splitlines()[0],
        epilog="examples:\n  export-model --out phone/   (the shipped network D: model.onnx, model.npz, "
        "lut.npz)\n"
        "  export-model --checkpoint model.pt --out phone/ --int8 --ort --json",
        formatter_class=HelpFormatter,
    )
    p.add_argument(
        "--checkpoint",
        metavar="PATH",
        help="a .pt checkpoint or a model.npz (default: the shipped default model)",
    )
    p.add_argument("--out", metavar="DIR", help="folder for the files (created if needed; required)")
    p.add_argument("--formats", default="onnx,npz,lut", help="comma list of onnx, npz, lut")
    p.add_argument(
        "--lut-grid",
        type=int,
        metavar="N",
        help="LUT nodes per axis (default: the smallest 2^k+1 within --lut-tol)",
    )
    p.add_argument(
        "--lut-tol",
        type=float,
        default=lut.TOLERANCE,
        help="LUT max abs error in p_LOS (default %(default)g)",
    )
    p.add_argument(
        "--lut-transform",
        choices=("log1p", "none"),
        help="LUT axis spacing (default: whichever needs the smaller grid)",
    )
    p.add_argument("--de-max", type=float, default=lut.DE_MAX_M, help="LUT de range, m")
    p.add_argument("--dr-max", type=float, default=lut.DR_MAX_M, help="LUT dr range, m")
    p.add_argument("--opset", type=int, default=18, help="ONNX opset, >= 17 (default 18)")
    p.add_argument("--fp16", action="store_true", help="also write model_fp16.npz")
    p.add_argument("--int8", action="store_true", help="also write model_int8.onnx (dynamic int8)")
    p.add_argument("--ort", action="store_true", help="also write model.ort (ORT format)")
    p.add_argument(
        "--data", metavar="PATH", help="labelled pairs (data.npz): report each file's accuracy change"
    )
    p.add_argument(
        "--lut-rebuild",
        action="store_true",
        help="run the LUT grid search even when the shipped default_lut.npz is this model's table",
    )
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress lines or bars on stderr")
    deprecated_alias(p, "--out-dir", "--out")
    return p


def parse_formats(text: str) -> list[str]:
    names = [f.strip().lower() for f in text.split(",") if f.strip()]
    if not names:
        raise ValueError(f"--formats == {text!r}, name at least one of {', '.join(FORMATS)}")
    for f in names:
        if f not in FORMATS:
            raise ValueError(f"--formats: unknown format {f!r} (choose from {', '.join(FORMATS)})")
    return list(dict.fromkeys(names))


def check_out_dir(path: str) -> None:
    """Create ``path`` if needed and prove it is writable, before any work."""
    if os.path.exists(path) and not os.path.isdir(path):
        raise ValueError(f"--out {path}: exists and is not a folder")
    try:
        os.makedirs(path, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".export-model-probe"):
            pass
    except OSError as exc:
        raise ValueError(f"--out {path}: not writable ({exc.strerror or exc})") from None


def resolve_source(arg: str | None) -> str:
    if arg:
        return arg
    from deeplocnet.export.source import default_model_path

    path = default_model_path()
    if not path.is_file():
        raise ValueError(f"no default model is shipped yet ({path} not found); pass --checkpoint model.pt")
    return str(path)


def _log(msg: str) -> None:
    if not QUIET[0]:
        print(f"export-model: {msg}", file=sys.stderr, flush=True)


QUIET = [False]  # --quiet: no progress lines or bars, only the table (or the JSON)


def lut_meta(path: str | os.PathLike[str]) -> dict[str, Any]:
    import numpy as np

    with np.load(path, allow_pickle=False) as z:
        out: dict[str, Any] = json.loads(str(z["meta"]))
    return out


def shipped_lut(model: Any, src: str, args: argparse.Namespace) -> Path | None:
    """The shipped ``default_lut.npz`` when it is the table this export would compute, else None.

    That is when the source is the shipped default model, the shipped table was
    made from it (its ``meta.source`` equals the model's meta) with the same
    options (range, tolerance, grid, axis spacing), and ``--lut-rebuild`` is
    not given. The table is the project's own export of this model (the one the
    runtime loads), so searching again would spend minutes of network D to make
    what is already there; the copy is still checked against the network, with
    the requested tolerance, like a new one.
    """
    from deeplocnet.export.source import default_model_path

    path = default_model_path().with_name("default_lut.npz")
    if args.lut_rebuild or not path.is_file():
        return None
    if os.path.realpath(src) != os.path.realpath(default_model_path()):
        return None
    try:
        meta = lut_meta(path)
    except (OSError, ValueError, KeyError):
        return None
    want = {"de_max": args.de_max, "dr_max": args.dr_max, "tolerance": args.lut_tol}
    if any(meta.get(k) != v for k, v in want.items()):
        return None
    if args.lut_grid is not None and meta.get("shape") != [args.lut_grid, args.lut_grid]:
        return None
    if args.lut_transform is not None and meta.get("axis_transform") != args.lut_transform:
        return None
    source = dict(model.meta)
    source["parameters"] = model.parameters
    if meta.get("source") != jsonable(source):
        return None
    return path


def require_extras(formats: list[str], args: argparse.Namespace) -> None:
    """One line naming the extra when torch (always) or onnx/onnxruntime (ONNX files) is missing."""
    need = ["torch"]  # the reference outputs every file is checked against
    if "onnx" in formats:
        need += ["onnx", "onnxruntime", "onnxscript"]
    missing = [m for m in need if importlib.util.find_spec(m) is None]
    if missing:
        raise ModuleNotFoundError(
            f"export-model needs {', '.join(missing)}, not installed here: "
            'pip install "deeplocnet[export]"'
        )


def run(args: argparse.Namespace) -> int:
    if not args.out:
        raise ValueError("--out DIR is required (the folder for the files)")
    QUIET[0] = bool(args.quiet)
    if args.quiet:
        from deeplocnet.progress import set_quiet

        set_quiet()
    formats = parse_formats(args.formats)
    if (args.int8 or args.ort) and "onnx" not in formats:
        raise ValueError("--int8 and --ort convert model.onnx: add onnx to --formats")
    if args.lut_grid is not None and args.lut_grid < 2:
        raise ValueError(f"--lut-grid == {args.lut_grid}, must be >= 2")
    if not args.lut_tol > 0 or not args.de_max > 0 or not args.dr_max > 0:
        raise ValueError("--lut-tol, --de-max and --dr-max must be > 0")
    if args.opset < 17:
        raise ValueError(f"--opset == {args.opset}, must be >= 17")
    require_extras(formats, args)
    src = resolve_source(args.checkpoint)

    from deeplocnet.export.source import load_source

    model = load_source(src)  # before touching --out: a bad source creates nothing
    check_out_dir(args.out)
    temps: dict[str, str] = {}
    try:
        report = _export(model, src, formats, args, temps)
        if report["ok"]:
            for key, tmp in temps.items():
                os.replace(tmp, os.path.join(args.out, NAMES[key]))
            temps.clear()
    finally:
        for tmp in temps.values():  # a failure leaves nothing under a final name
            with contextlib.suppress(OSError):
                os.remove(tmp)
    _print(report, args.json)
    return 0 if report["ok"] else 1


# the export measured every cell centre already (they are nodes of its twice-refined grid), so
# the file check re-reads the written table through both readers at fresh random points and this
# many of the centres: 300,000 network evaluations instead of 4.3 million for a 2049 x 2049 table
CHECK_CENTRES = 200_000


@dataclass
class _Job:
    """What the export steps share: the model, its reference outputs, the rows so far."""

    model: Any
    src: str
    args: argparse.Namespace
    temps: dict[str, str]
    x: Any = None
    ref: Any = None
    fp32: Any = None  # onnxruntime's output on x, for the int8 comparison
    rows: list[Any] = field(default_factory=list)
    extras: dict[str, Any] = field(default_factory=dict)

    def tmp(self, key: str) -> str:
        self.temps[key] = temp_name(os.path.join(self.args.out, NAMES[key]))
        return self.temps[key]


def _export(
    model: Any, src: str, formats: list[str], args: argparse.Namespace, temps: dict[str, str]
) -> dict[str, Any]:
    """Write and check each requested file under a temp name; the report (not yet renamed)."""
    from deeplocnet.export import parity

    t0 = time.perf_counter()
    job = _Job(model, src, args, temps)
    job.x = parity.domain_inputs(de_max=args.de_max, dr_max=args.dr_max)
    job.ref = parity.reference_probs(model, job.x)
    steps = [
        ("npz" in formats, _write_npz),
        (args.fp16, _write_fp16),
        ("onnx" in formats, _write_onnx),
        ("onnx" in formats and args.int8, _write_int8),
        ("onnx" in formats and args.ort, _write_ort),
        ("lut" in formats, _write_lut),
        (bool(args.data), _accuracy),
    ]
    for wanted, step in steps:
        if wanted:
            step(job)
    return {
        "ok": all(r.ok for r in job.rows),
        "source": src,
        "arch": model.meta.get("arch"),
        "parameters": model.parameters,
        "out_dir": os.path.abspath(args.out),
        "files": [r.as_dict() for r in job.rows],
        "seconds": round(time.perf_counter() - t0, 2),
        **job.extras,
    }


def _write_npz(job: _Job) -> None:
    from deeplocnet.export import parity
    from deeplocnet.export.npz import write_model_npz

    _log("writing model.npz")
    write_model_npz(job.model, job.tmp("npz"))
    job.rows.append(parity.check_parameters(job.temps["npz"], NAMES["npz"]))
    job.rows.append(parity.check_npz(job.temps["npz"], job.ref, job.x, NAMES["npz"]))


def _write_fp16(job: _Job) -> None:
    import numpy as np

    from deeplocnet.export import parity
    from deeplocnet.export.npz import _save, model_arrays

    _log("writing model_fp16.npz")
    _save(model_arrays(job.model, np.float16), job.tmp("fp16"), compressed=False)
    row = parity.check_npz(job.temps["fp16"], job.ref, job.x, NAMES["fp16"], bound=None,
                           label="fp16 vs torch")
    job.rows.append(row)
    job.extras["fp16"] = {"max_abs_dp": row.max_error}


def _write_onnx(job: _Job) -> None:
    from deeplocnet.export import parity
    from deeplocnet.export.onnx_export import onnx_predict, write_onnx

    _log(f"writing model.onnx (opset {job.args.opset})")
    write_onnx(job.model, job.tmp("onnx"), opset=job.args.opset)
    job.rows.append(parity.check_onnx(job.temps["onnx"], job.ref, job.x, NAMES["onnx"]))
    job.fp32 = onnx_predict(job.temps["onnx"], job.x)


def _write_int8(job: _Job) -> None:
    from deeplocnet.export import parity
    from deeplocnet.export.mobile import compare, quantize_int8
    from deeplocnet.export.onnx_export import onnx_predict

    _log("quantising to model_int8.onnx")
    quantize_int8(job.temps["onnx"], job.tmp("int8"))
    row = parity.check_onnx(job.temps["int8"], job.ref, job.x, NAMES["int8"], bound=None,
                            label="int8 vs torch")
    job.extras["int8"] = compare(job.fp32, onnx_predict(job.temps["int8"], job.x))
    row.note = (
        f"flipped {job.extras['int8']['flipped']:.3%} of decisions, "
        f"mean |dp| {job.extras['int8']['mean_abs_dp']:.1e}"
    )
    job.rows.append(row)


def _write_ort(job: _Job) -> None:
    from deeplocnet.export import parity
    from deeplocnet.export.mobile import to_ort

    pairs = [("onnx", "ort", "ort vs torch", parity.PARITY_TOL)]
    if "int8" in job.temps:
        pairs.append(("int8", "int8_ort", "int8 ort vs torch", None))
    for src_key, key, label, bound in pairs:
        _log(f"converting to {NAMES[key]}")
        to_ort(job.temps[src_key], job.tmp(key))
        job.rows.append(parity.check_onnx(job.temps[key], job.ref, job.x, NAMES[key], bound=bound,
                                          full=False, ort_format=True, label=label))


def _write_lut(job: _Job) -> None:
    from deeplocnet.export import parity
    from deeplocnet.export.lut import write_lut

    args = job.args
    shipped = shipped_lut(job.model, job.src, args)
    if shipped is not None:
        _log(f"lut.npz: the shipped table of this model ({shipped.name}, same options), re-checked")
        shutil.copyfile(shipped, job.tmp("lut"))
        meta = lut_meta(job.temps["lut"])
    else:
        _log("tabulating lut.npz (grid search; each stage shows a bar on a terminal)")
        meta = write_lut(job.model, job.tmp("lut"), de_max=args.de_max, dr_max=args.dr_max,
                         tolerance=args.lut_tol, grid=args.lut_grid, axis_transform=args.lut_transform,
                         strict=False)
    job.rows.append(parity.check_lut(job.temps["lut"], job.model, NAMES["lut"], max_centres=CHECK_CENTRES,
                                     tolerance=args.lut_tol))  # the bound asked for, not the file's
    job.extras["lut"] = {
        k: meta[k] for k in ("shape", "axis_transform", "max_error", "tolerance", "de_max", "dr_max")
    }
    job.extras["lut"]["reused_shipped"] = shipped is not None


def _accuracy(job: _Job) -> None:
    from deeplocnet.export.accuracy import file_accuracies

    _log(f"accuracy on {job.args.data}")
    files = {NAMES[k]: v for k, v in job.temps.items()}
    job.extras["accuracy"] = file_accuracies(job.model, files, job.args.data)


def _fmt(v: float | None) -> str:
    return "-" if v is None else f"{v:.2e}"


def table(report: dict[str, Any]) -> str:
    head = ("file", "bytes", "check", "max error", "bound", "status", "note")
    rows = [head] + [
        (
            r["file"],
            str(r["bytes"]),
            r["check"],
            _fmt(r["max_error"]),
            _fmt(r["bound"]),
            "ok" if r["ok"] else "FAIL",
            r["note"],
        )
        for r in report["files"]
    ]
    widths = [max(len(r[i]) for r in rows) for i in range(len(head) - 1)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r[:-1], widths, strict=False)) + "  " + r[-1] for r in rows]
    for name, a in report.get("accuracy", {}).items():
        lines.append(f"accuracy {name}: {a['accuracy']:.4f} ({a['change']:+.4f} vs torch)")
    verdict = "all checks passed" if report["ok"] else "CHECKS FAILED: no files written"
    lines.append(
        f"{report['arch']} ({report['parameters']} parameters) from {report['source']}: "
        f"{verdict} in {report['seconds']} s"
    )
    return "\n".join(lines)


def _print(report: dict[str, Any], as_json: bool) -> None:
    if as_json:
        print(table(report), file=sys.stderr)
        print(dumps(report, schema="deeplocnet-export-model/1"))
    else:
        print(table(report))


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return guarded("export-model", lambda: run(args))


if __name__ == "__main__":
    sys.exit(main())
