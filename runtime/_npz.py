"""Reading the runtime's ``.npz`` files safely: one reader for the model, floor-map and magnetic-map files.

    arrays = read_archive(path, max_bytes, "a model file")   # every entry, checked, no pickle
    meta = read_meta(path, arrays.pop("meta", None), "deeplocnet model file")

Refused with a ``ValueError`` naming the file: not a zip archive (a bare ``.npy``, a truncated
or foreign file), entries declaring more than ``max_bytes`` uncompressed (the central
directory's sizes, checked before any entry is read: a compression bomb costs nothing), a
pickled entry, a damaged one; a ``meta`` entry that is missing, not a 0-d unicode string, not
JSON (or nested too deep to read), or not a JSON object. The callers check the fields.
"""

from __future__ import annotations

import json
import zipfile
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

# reads one entry another way (the LUT's table, transposed while read), or None for np.load's
EntryReader = Callable[[zipfile.ZipFile, str], "NDArray[Any] | None"]


def read_archive(path: str, max_bytes: int, what: str,
                 read_entry: EntryReader | None = None) -> dict[str, NDArray[Any]]:
    """Every entry of the ``.npz`` at ``path`` (an existing file), after the module's checks;
    ``what`` names the kind of file in the size refusal ("a model file")."""
    if not zipfile.is_zipfile(path):
        # np.load would return a bare .npy array, or refuse a pickle without naming the file
        with open(path, "rb") as fh:
            head = fh.read(6)
        why = "a bare .npy array" if head == b"\x93NUMPY" else "truncated, or not a zip archive"
        raise ValueError(f"{path}: not an .npz archive ({why}): not a readable .npz file")
    try:
        with zipfile.ZipFile(path) as zf:
            total = sum(int(info.file_size) for info in zf.infolist())
    except Exception as exc:  # noqa: BLE001 - a damaged directory, in one of many ways
        raise ValueError(f"{path}: not a readable .npz file ({type(exc).__name__}: {exc})") from None
    if total > max_bytes:
        raise ValueError(f"{path}: refused, its entries declare {total:_} bytes uncompressed, more "
                         f"than the {max_bytes:_} {what} may hold")
    out: dict[str, NDArray[Any]] = {}
    k = "?"
    try:
        with np.load(path, allow_pickle=False) as z:
            for k in z.files:
                held = read_entry(z.zip, k + ".npy") if read_entry is not None else None
                out[k] = z[k] if held is None else held
    except ValueError as exc:
        if "pickle" in str(exc):  # object arrays need pickle: refuse them
            raise ValueError(f"{path}: refused, entry {k!r} holds pickled objects") from None
        raise ValueError(f"{path}: entry {k!r} is damaged ({exc})") from None
    except Exception as exc:  # noqa: BLE001 - zipfile and zlib fail in many ways on damaged bytes
        raise ValueError(f"{path}: not a readable .npz file (truncated or damaged: "
                         f"{type(exc).__name__}: {exc})") from None
    for name, value in out.items():
        if not isinstance(value, np.ndarray):  # a member whose name lost its .npy: raw bytes
            raise ValueError(f"{path}: entry {name!r} is not an array (damaged archive?)")
    return out


def read_meta(path: str, value: NDArray[Any] | None, what: str) -> dict[str, Any]:
    """The ``meta`` entry (a 0-d unicode JSON object) as a dict; ``what`` names the file kind."""
    if value is None:
        raise ValueError(f"{path}: field 'meta' is missing (no 'meta' entry: not a {what})")
    if value.shape != () or value.dtype.kind != "U":
        raise ValueError(f"{path}: field 'meta' has {value.dtype} {value.shape}, must be a 0-d "
                         "unicode string")
    try:
        meta = json.loads(str(value))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: field 'meta' is not valid JSON ({exc})") from None
    except RecursionError:
        raise ValueError(f"{path}: field 'meta' JSON nests too deep to read (a damaged or hostile "
                         "file)") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{path}: field 'meta' is not a JSON object")
    return meta
