"""``export-model``: a trained checkpoint -> the files a phone carries.

    from deeplocnet.export import load_source, write_model_npz, write_lut
    model = load_source("model.pt")            # or a model.npz, or a checkpoint dict
    write_model_npz(model, "model.npz")        # W0.., b0.., meta (docs/FORMATS.md)
    write_lut(model, "lut.npz")                # p_LOS grid, max error <= 2e-3
    write_onnx(model, "model.onnx")            # deeplocnet.export.onnx_export (torch)

Every writer is atomic (temp name, then rename) and returns the ``meta`` it
wrote. Parity checks live in :mod:`deeplocnet.export.parity`; the command
line is :mod:`deeplocnet.export.cli`. ``onnx_export``, ``torch_model``,
``mobile`` and the parity reference need torch / onnx; ``write_model_npz``
needs numpy alone, and ``write_lut`` uses torch only to tabulate faster.
"""

from deeplocnet.export.lut import write_lut
from deeplocnet.export.npz import predict_proba, write_model_npz
from deeplocnet.export.source import ExportModel, default_model_path, load_source

__all__ = [
    "ExportModel",
    "default_model_path",
    "load_source",
    "predict_proba",
    "write_lut",
    "write_model_npz",
]
