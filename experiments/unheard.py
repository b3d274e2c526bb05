"""The "not heard" evidence for simulated trials: an AP missing from a scan is probably far.

    PF = unheard_filter(ParticleFilter)          # or FastSLAM
    pf = PF(aps, unheard_penalty=3.0, unheard_margin_m=1.0, sensing_range=15.0, ...)
    pf.update(rssi)                              # NaN entries: APs not heard in this scan

The runtime's filters use only the APs a scan heard. The simulated device of
``experiments.localize`` hears every AP within ``sensing_range`` (the paper's R,
15 m) unless the reading falls below the chip's sensitivity, so a missing AP
says the device is probably farther than R from it. Before each scan's own
update, each particle loses, per AP that was not heard,

    unheard_penalty * clip(R - unheard_margin_m - d, 0, 1)        (d in metres)

in log-weight: nothing beyond ``R - margin``, the full penalty closer than
``R - margin - 1 m``, a linear ramp between (soft, so an AP lost below the
sensitivity, or a prior AP position off by a metre, costs a factor, not the
particle). FastSLAM uses its prior AP map here (the AP positions it was given).

Why here and not in the runtime: the runtime (helper B's, issue 13) has no term
for missing readings; this subclass adds one for the simulated trials only, through
the filters' internal arrays (``_pos``, ``logw``), and is meant to move into the
runtime as a likelihood option (see the report of issue 13's simulated part). A real
phone's "not heard" is weaker evidence (scan throttling, channel hopping): a real-data
default would need its own measurement.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from deeplocnet.runtime import FastSLAM, ParticleFilter
from deeplocnet.runtime.weights import normalise

__all__ = ["unheard_filter"]

_CACHE: dict[type, type] = {}


def unheard_filter(base: type[ParticleFilter] | type[FastSLAM]) -> Any:
    """A subclass of ``base`` that also weighs the APs a scan did not hear (see module doc)."""
    if base in _CACHE:
        return _CACHE[base]

    class Unheard(base):  # type: ignore[valid-type,misc]
        def __init__(self, *args: Any, unheard_penalty: float = 3.0, unheard_margin_m: float = 1.0,
                     heard_penalty: float = 0.0, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            for name, v in (("unheard_penalty", unheard_penalty), ("unheard_margin_m", unheard_margin_m),
                            ("heard_penalty", heard_penalty)):
                if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                    raise ValueError(f"{name} == {v!r}, must be finite and >= 0")
            self.unheard_penalty = float(unheard_penalty)
            self.unheard_margin_m = float(unheard_margin_m)
            self.heard_penalty = float(heard_penalty)
            n = self.n_particles
            self._uh_d = np.empty(n)          # per-particle distance, then the ramp
            self._uh_t = np.empty(n)          # per-axis difference

        def update(self, rssi_dbm: ArrayLike) -> int:
            r = np.asarray(rssi_dbm, dtype=np.float64)
            ok = r.shape == (self.n_aps,) and self.unheard_penalty > 0
            unheard = np.flatnonzero(np.isnan(r)) if ok else np.empty(0, dtype=np.intp)
            heard = (np.flatnonzero(np.isfinite(r) & (r < 0)) if ok and self.heard_penalty > 0
                     else np.empty(0, dtype=np.intp))
            for j, sign, pen in ([(j, 1.0, self.unheard_penalty) for j in unheard]
                                 + [(j, -1.0, self.heard_penalty) for j in heard]):
                d, t = self._uh_d, self._uh_t
                d.fill(0.0)
                for a in range(self.dim):
                    np.subtract(self._pos[a], self.aps[j, a], out=t)
                    np.square(t, out=t)
                    d += t
                np.sqrt(d, out=d)
                # unheard: 1 closer than R - margin - 1 m, 0 beyond R - margin;
                # heard: 1 farther than R + margin + 1 m, 0 within R + margin
                np.subtract(d, self.sensing_range, out=d)
                d *= -sign
                d -= self.unheard_margin_m
                np.clip(d, 0.0, 1.0, out=d)
                d *= pen
                self.logw -= d
            used = int(super().update(rssi_dbm))
            if used == 0 and unheard.size:   # the runtime left the weights alone: normalise here
                self.ess = normalise(self.logw, self.w)
                if self.ess < self.resample_threshold * self.n_particles:
                    self._resample()
            return used

    Unheard.__name__ = Unheard.__qualname__ = f"Unheard{base.__name__}"
    _CACHE[base] = Unheard
    return Unheard
