"""The app boundary: a JSON-lines bridge over the runtime, plus reference Java and Kotlin.

    from deeplocnet.android_stub import Bridge
    out = Bridge().handle(line)           # what a Kotlin app calls through Chaquopy

- :mod:`.bridge`: ``Bridge.handle(line) -> line``; console script ``deeplocnet-bridge``.
- :mod:`.protocol`: the line types and their validation (standard library only).
- :mod:`.bench`: ``bench_bridge(n_particles=1000)``, median cost per scan and per motion line.
- :mod:`.replay`: a recorded trial (aps.csv, wifi.csv, odom.csv) as bridge lines.
- ``java/``: a dependency-free reader of model.npz / lut.npz computing p_LOS (built and
  tested here with javac); ``kotlin/``: reference app code (not built here: no Android SDK).

Imports only the runtime, numpy and the standard library: this package runs on the phone.
"""

from __future__ import annotations

from typing import Any

__all__ = ["Bridge", "bench_bridge"]


def __getattr__(name: str) -> Any:
    # lazy, so importing the protocol alone does not load the runtime
    if name == "Bridge":
        from deeplocnet.android_stub.bridge import Bridge
        return Bridge
    if name == "bench_bridge":
        from deeplocnet.android_stub.bench import bench_bridge
        return bench_bridge
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
