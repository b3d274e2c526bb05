"""The app boundary: a JSON-lines bridge over the runtime, plus reference Java and Kotlin.

    from deeplocnet.android_stub import Bridge
    out = Bridge().handle(line)           # what a Kotlin app calls through Chaquopy

- :mod:`.bridge`: ``Bridge.handle(line) -> line``; console script ``deeplocnet-bridge``.
- :mod:`.protocol`: the line types and their validation (standard library only).
- its benchmark is ``deeplocnet.bench.bridge``; its replay of a recorded trial is
  ``deeplocnet.experiments.android_replay``.
- ``java/``: a dependency-free reader of model.npz / lut.npz computing p_LOS (built and
  tested here with javac); ``kotlin/``: reference app code (not built here: no Android SDK).

Imports only the runtime, numpy and the standard library: this package runs on the phone.
"""

from __future__ import annotations

from typing import Any

__all__ = ["Bridge"]


def __getattr__(name: str) -> Any:
    # lazy, so importing the protocol alone does not load the runtime
    if name == "Bridge":
        from deeplocnet.android_stub.bridge import Bridge
        return Bridge
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
