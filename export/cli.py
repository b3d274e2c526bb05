"""``export-model``: checkpoint -> model.onnx, model.npz, lut.npz, checked.

    export-model --checkpoint model.pt --out-dir phone/          # all three formats
    export-model --out-dir phone/ --formats npz,lut --fp16       # the shipped default
    export-model --checkpoint model.pt --out-dir d --int8 --ort --json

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
import json
import os
import sys
import tempfile
import time
from typing import Any

from deeplocnet.cli_support import guarded
from deeplocnet.export._io import temp_name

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

    p = argparse.ArgumentParser(prog="export-model", description=__doc__.splitlines()[0])
    p.add_argument(
        "--checkpoint",
        metavar="PATH",
        help="a .pt checkpoint or a model.npz (default: the shipped default model)",
    )
    p.add_argument("--out-dir", required=True, metavar="DIR", help="folder for the files")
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
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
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
        raise ValueError(f"--out-dir {path}: exists and is not a folder")
    try:
        os.makedirs(path, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".export-model-probe"):
            pass
    except OSError as exc:
        raise ValueError(f"--out-dir {path}: not writable ({exc.strerror or exc})") from None


def resolve_source(arg: str | None) -> str:
    if arg:
        return arg
    from deeplocnet.export.source import default_model_path

    path = default_model_path()
    if not path.is_file():
        raise ValueError(f"no default model is shipped yet ({path} not found); pass --checkpoint model.pt")
    return str(path)


def _log(msg: str) -> None:
    print(f"export-model: {msg}", file=sys.stderr, flush=True)


def run(args: argparse.Namespace) -> int:
    formats = parse_formats(args.formats)
    if (args.int8 or args.ort) and "onnx" not in formats:
        raise ValueError("--int8 and --ort convert model.onnx: add onnx to --formats")
    if args.lut_grid is not None and args.lut_grid < 2:
        raise ValueError(f"--lut-grid == {args.lut_grid}, must be >= 2")
    if not args.lut_tol > 0 or not args.de_max > 0 or not args.dr_max > 0:
        raise ValueError("--lut-tol, --de-max and --dr-max must be > 0")
    if args.opset < 17:
        raise ValueError(f"--opset == {args.opset}, must be >= 17")
    src = resolve_source(args.checkpoint)

    from deeplocnet.export.source import load_source

    model = load_source(src)  # before touching --out-dir: a bad source creates nothing
    check_out_dir(args.out_dir)
    temps: dict[str, str] = {}
    try:
        report = _export(model, src, formats, args, temps)
        if report["ok"]:
            for key, tmp in temps.items():
                os.replace(tmp, os.path.join(args.out_dir, NAMES[key]))
            temps.clear()
    finally:
        for tmp in temps.values():  # a failure leaves nothing under a final name
            with contextlib.suppress(OSError):
                os.remove(tmp)
    _print(report, args.json)
    return 0 if report["ok"] else 1


def _export(
    model: Any, src: str, formats: list[str], args: argparse.Namespace, temps: dict[str, str]
) -> dict[str, Any]:
    from deeplocnet.export import parity
    from deeplocnet.export.lut import write_lut
    from deeplocnet.export.npz import write_model_npz

    def tmp(key: str) -> str:
        temps[key] = temp_name(os.path.join(args.out_dir, NAMES[key]))
        return temps[key]

    t0 = time.perf_counter()
    x = parity.domain_inputs(de_max=args.de_max, dr_max=args.dr_max)
    ref = parity.reference_probs(model, x)
    rows: list[parity.Check] = []
    extras: dict[str, Any] = {}
    if "npz" in formats:
        _log("writing model.npz")
        write_model_npz(model, tmp("npz"))
        rows.append(parity.check_parameters(temps["npz"], NAMES["npz"]))
        rows.append(parity.check_npz(temps["npz"], ref, x, NAMES["npz"]))
    if args.fp16:
        import numpy as np

        from deeplocnet.export.npz import _save, model_arrays

        _save(model_arrays(model, np.float16), tmp("fp16"), compressed=False)
        row = parity.check_npz(temps["fp16"], ref, x, NAMES["fp16"], bound=None, label="fp16 vs torch")
        rows.append(row)
        extras["fp16"] = {"max_abs_dp": row.max_error}
    if "onnx" in formats:
        from deeplocnet.export.onnx_export import onnx_predict, write_onnx

        _log(f"writing model.onnx (opset {args.opset})")
        write_onnx(model, tmp("onnx"), opset=args.opset)
        rows.append(parity.check_onnx(temps["onnx"], ref, x, NAMES["onnx"]))
        fp32 = onnx_predict(temps["onnx"], x)
        if args.int8:
            from deeplocnet.export.mobile import compare, quantize_int8

            _log("quantising to model_int8.onnx")
            quantize_int8(temps["onnx"], tmp("int8"))
            row = parity.check_onnx(temps["int8"], ref, x, NAMES["int8"], bound=None, label="int8 vs torch")
            got = onnx_predict(temps["int8"], x)
            extras["int8"] = compare(fp32, got)
            row.note = (
                f"flipped {extras['int8']['flipped']:.3%} of decisions, "
                f"mean |dp| {extras['int8']['mean_abs_dp']:.1e}"
            )
            rows.append(row)
        if args.ort:
            from deeplocnet.export.mobile import to_ort

            _log("converting to model.ort")
            to_ort(temps["onnx"], tmp("ort"))
            rows.append(
                parity.check_onnx(
                    temps["ort"], ref, x, NAMES["ort"], full=False, ort_format=True, label="ort vs torch"
                )
            )
            if args.int8:
                to_ort(temps["int8"], tmp("int8_ort"))
                rows.append(
                    parity.check_onnx(
                        temps["int8_ort"],
                        ref,
                        x,
                        NAMES["int8_ort"],
                        bound=None,
                        full=False,
                        ort_format=True,
                        label="int8 ort vs torch",
                    )
                )
    if "lut" in formats:
        _log("tabulating lut.npz")
        meta = write_lut(
            model,
            tmp("lut"),
            de_max=args.de_max,
            dr_max=args.dr_max,
            tolerance=args.lut_tol,
            grid=args.lut_grid,
            axis_transform=args.lut_transform,
            strict=False,
        )
        rows.append(parity.check_lut(temps["lut"], model, NAMES["lut"]))
        extras["lut"] = {
            k: meta[k] for k in ("shape", "axis_transform", "max_error", "tolerance", "de_max", "dr_max")
        }
    if args.data:
        from deeplocnet.export.accuracy import file_accuracies

        _log(f"accuracy on {args.data}")
        files = {NAMES[k]: v for k, v in temps.items()}
        extras["accuracy"] = file_accuracies(model, files, args.data)
    return {
        "ok": all(r.ok for r in rows),
        "source": src,
        "arch": model.meta.get("arch"),
        "parameters": model.parameters,
        "out_dir": os.path.abspath(args.out_dir),
        "files": [r.as_dict() for r in rows],
        "seconds": round(time.perf_counter() - t0, 2),
        **extras,
    }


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
        print(json.dumps(report))
    else:
        print(table(report))


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return guarded("export-model", lambda: run(args))


if __name__ == "__main__":
    sys.exit(main())
