"""The filters by name, declared once: argparse ``choices``, the bridge protocol and the experiments read it.

    from deeplocnet.runtime.algorithms import ALGOS, FILTERS
    parser.add_argument("--algo", choices=ALGOS)
    cls = FILTERS[args.algo]              # ParticleFilter or FastSLAM

``"pf"`` is :class:`ParticleFilter` (known AP positions), ``"fastslam"`` is
:class:`FastSLAM` (AP positions mapped per particle). The modes are
``runtime._checks.MODES``; the NLOS models and draws ``runtime.measurement``'s
``NLOS_MODELS`` and ``NLOS_DRAWS``.
"""

from __future__ import annotations

from deeplocnet.runtime.fastslam import FastSLAM
from deeplocnet.runtime.particle_filter import ParticleFilter

ALGOS = ("pf", "fastslam")
FILTERS: dict[str, type[ParticleFilter] | type[FastSLAM]] = {"pf": ParticleFilter, "fastslam": FastSLAM}

__all__ = ["ALGOS", "FILTERS"]
