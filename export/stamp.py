"""Add one key to the ``meta`` of an existing ``model.npz`` or ``lut.npz``; every array untouched.

    stamp_meta("runtime/models/default_model.npz", "nlos_range", obj)   # meta["nlos_range"] = obj
    stamp_meta("runtime/models/default_lut.npz", "nlos_range", obj)     # meta["source"]["nlos_range"]
    python -m deeplocnet.export.stamp --data all.npz default_model.npz default_lut.npz  # fit + stamp

For a model fitted beside a shipped network (the NLOS range model of
``deeplocnet.train.nlos_range``) without retraining or re-tabulating it: a
LUT re-exported from the checkpoint could differ in the last bit of the
network's float32 arithmetic (thread count, library), so the table is not
rebuilt but carried over. The file is rewritten atomically with the same
compression as before; after writing, every array is read back and checked
equal, byte for byte, to the original (``ValueError`` and the original left in
place otherwise). A lut's key goes into ``source`` (the meta of the model it
was made from, docs/FORMATS.md), where ``Classifier`` looks for it.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import zipfile
from typing import Any

import numpy as np

from deeplocnet.export._io import atomic_path, jsonable
from deeplocnet.runtime._npz import read_archive, read_meta
from deeplocnet.runtime.classifier import MAX_UNCOMPRESSED_BYTES, SCHEMA, Classifier


def stamp_meta(path: str | os.PathLike[str], key: str, value: Any) -> dict[str, Any]:
    """Set ``key`` in the file's model meta; returns ``{"path", "kind", "compressed", "arrays"}``."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ValueError(f"{path}: no such file")
    if not zipfile.is_zipfile(path):
        raise ValueError(f"{path}: not an .npz file")
    with zipfile.ZipFile(path) as z:
        compressed = any(i.compress_type != zipfile.ZIP_STORED for i in z.infolist())
    # the runtime's reader: the same size, pickle and damage checks as Classifier.load
    arrays = read_archive(path, MAX_UNCOMPRESSED_BYTES, "a model file")
    meta = read_meta(path, arrays.get("meta"), "deeplocnet model file")
    if meta.get("schema") != SCHEMA:
        raise ValueError(f"{path}: meta schema == {meta.get('schema')!r}, expected {SCHEMA}")
    kind = meta.get("kind", "mlp" if "W0" in arrays else "lut")
    if kind == "mlp":
        meta[key] = jsonable(value)
    elif kind == "lut":
        if not isinstance(meta.get("source"), dict):
            raise ValueError(f"{path}: lut meta has no 'source' object to hold {key!r}")
        meta["source"][key] = jsonable(value)
    else:
        raise ValueError(f"{path}: meta kind == {kind!r}, must be 'mlp' or 'lut'")
    new = dict(arrays)
    new["meta"] = np.array(json.dumps(jsonable(meta), sort_keys=True))  # 0-d unicode, as the writers
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            (np.savez_compressed if compressed else np.savez)(f, **new)
        with np.load(tmp, allow_pickle=False) as z:
            for k, a in arrays.items():
                if k == "meta":
                    continue
                b = z[k]
                if b.dtype != a.dtype or b.shape != a.shape or b.tobytes() != a.tobytes():
                    raise ValueError(f"{path}: array {k!r} changed on rewrite; file left as it was")
        Classifier.load(tmp)  # the runtime still reads it (and validates a known key such as nlos_range)
    return {"path": path, "kind": kind, "compressed": compressed,
            "arrays": sorted(k for k in arrays if k != "meta")}


def main(argv: list[str] | None = None) -> int:
    """Fit the NLOS range model (train/nlos_range.py) on ``--data`` and stamp it into FILES."""
    from deeplocnet.sim.dataset import load_pairs
    from deeplocnet.train import nlos_range as nr

    ap = argparse.ArgumentParser(prog="python -m deeplocnet.export.stamp", description=main.__doc__)
    ap.add_argument("--data", required=True, help="labelled pairs (data.npz from 'deeplocnet simulate')")
    ap.add_argument("--max-distance", type=float, default=nr.DEFAULT_MAX_DISTANCE,
                    help=f"fit on NLOS pairs with de <= this, m (default {nr.DEFAULT_MAX_DISTANCE:g})")
    ap.add_argument("--degree", type=int, default=nr.DEFAULT_DEGREE)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("files", nargs="+", help="model.npz / lut.npz files to rewrite (meta only)")
    args = ap.parse_args(argv)

    def run() -> int:
        model = nr.fit_nlos_range(load_pairs(args.data), max_distance=args.max_distance,
                                  degree=args.degree, seed=args.seed)
        files = [stamp_meta(f, nr.META_KEY, model.to_meta()) for f in args.files]
        out = {"command": "stamp", "data": args.data, nr.META_KEY: model.to_meta(), "files": files}
        print(json.dumps(jsonable(out), indent=1) if args.json else
              "\n".join(f"stamped {f['path']} ({f['kind']})" for f in files))
        return 0

    from deeplocnet.cli_support import guarded

    return guarded("python -m deeplocnet.export.stamp", run)


if __name__ == "__main__":
    sys.exit(main())
