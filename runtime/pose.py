"""Per-particle pose state: heading offset, heading drift rate, odometry scale (fixed size, float64).

    pf = ParticleFilter(aps, pose=True, heading_std=0.005, initial_heading_std=0.05,
                        initial_drift_std=0.02, initial_scale_std=0.02, seed=0)
    pf.predict([dx, dy])                     # map-frame displacement, rotated and scaled per particle
    pf.predict_odometry(forward, left, dtheta)   # body frame (robot odometry), metres and radians
    pf.predict_step(length, heading)         # pedestrian step: metres, map-frame heading in radians
    mean, std = pf.estimate_heading()        # radians, circular

Each particle ``n`` carries three numbers, rows of one ``(3, N)`` array:

    theta_n   heading offset (rad): the motion's map-frame direction is off by it
    drift_n   heading drift rate (rad per metre travelled): odometry's steady gyro/wheel bias
    logs_n    log of the step/odometry scale: the displacement is multiplied by exp(logs_n)

On every predict, with ``u`` = the distance travelled in metres (``pose_noise="per_metre"``,
the default) or 1 (``"per_predict"``) and ``dist`` the nominal distance travelled:

    theta += drift * dist + heading_std * sqrt(u) * N(0, 1)
    drift += drift_std * sqrt(u) * N(0, 1)
    logs  += scale_std * sqrt(u) * N(0, 1)
    (dx, dy) <- exp(logs) * R(theta) (dx, dy)        then the motion noise, as without the pose

(the walk first, so a step already uses its own offset; the draws in this order, then the
motion noise). The prior: theta ~ N(0, initial_heading_std^2), drift ~ N(0,
initial_drift_std^2), logs ~ N(0, initial_scale_std^2), drawn on construction, reset and
for the particles a recovery re-scatters. A 3D filter's pose acts on x and y only.

Priors for real data (the defaults are the robot's): the NAME building's robot odometry
drifts about 0.86 deg/m (0.015 rad/m) and is 0.7 % long (issue 13's study of trial 1). On a
simulated four-room office with that drift, 1 % scale error, 2 m doors, a 12-AP dB scan
every 10 m, soft walls and 2000 particles (5 seeds), ``initial_drift_std`` 0.005 / 0.01 /
0.02 / 0.04 rad/m gave 2.18 / 1.29 / 1.23 / 1.51 m mean error: too narrow a prior costs more
than too wide, hence 0.02. A phone (``predict_step`` with runtime/pdr.py's steps) has no
steady drift but a heading offset of about 10 deg (pdr.py's median error on straight
segments) and step lengths within about 10 %: ``initial_heading_std=0.2``,
``initial_drift_std=0.0``, ``initial_scale_std=0.1``, ``heading_std=0.01`` are the matching
priors.

Why a log-normal scale: the scale stays positive whatever the walk does, and a 2 % error
is as likely either way. Why per metre by default: the errors of odometry and step
counting grow with the distance travelled, not with the rate at which motion arrives.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

POSE_NOISE = ("per_metre", "per_predict")   # declared once: the filters' checks read it


class PoseState:
    """The ``(3, N)`` pose rows, their resampling target and work rows, sized once."""

    def __init__(self, n: int, *, heading_std: float, initial_heading_std: float, drift_std: float,
                 initial_drift_std: float, scale_std: float, initial_scale_std: float,
                 noise: str) -> None:
        self.n = n
        self.walk_std = (heading_std, drift_std, scale_std)
        self.prior_std = (initial_heading_std, initial_drift_std, initial_scale_std)
        self.per_metre = noise == "per_metre"
        self.state = np.zeros((3, n))
        self._next = np.empty((3, n))
        self._work = np.empty((3, n))     # noise draws, products, the prior's fresh draws
        # s cos(theta), s sin(theta) and theta in float32: float32 cos/sin/exp cost a fifth of
        # float64's here, and a 6e-8 relative error in a displacement is far below any motion noise
        self._trig = np.empty((3, n), dtype=np.float32)

    @property
    def nbytes(self) -> int:
        return int(sum(a.nbytes for a in self.arrays))

    def init(self, rng: np.random.Generator) -> None:
        """Every particle from the prior."""
        rng.standard_normal(out=self.state)
        for r, s in enumerate(self.prior_std):
            self.state[r] *= s

    def reinit(self, rng: np.random.Generator, chosen: NDArray[np.intp]) -> None:
        """The ``chosen`` particles from the prior (a recovery re-scatters them)."""
        k = chosen.size
        fresh = self._work.reshape(-1)[: 3 * k].reshape(3, k)
        rng.standard_normal(out=fresh)
        for r, s in enumerate(self.prior_std):
            fresh[r] *= s
        self.state[:, chosen] = fresh

    def gather(self, idx: NDArray[np.intp]) -> None:
        self.state.take(idx, axis=1, out=self._next, mode="clip")
        self.state, self._next = self._next, self.state

    @property
    def arrays(self) -> list[NDArray[Any]]:
        return [self.state, self._next, self._work, self._trig]

    def walk(self, rng: np.random.Generator, dist: float) -> None:
        """One predict's random walk; ``dist`` the nominal distance travelled (metres).

        Leaves ``s cos(theta)``, ``s sin(theta)`` in the work rows for :meth:`rotate_into`.
        """
        theta, drift, logs = self.state
        c = self._work[0]
        root_u = math.sqrt(dist) if self.per_metre else 1.0
        hs, ds, ss = self.walk_std
        if hs > 0.0 and root_u > 0.0:
            rng.standard_normal(out=c)
            c *= hs * root_u
            theta += c
        if dist > 0.0:
            np.multiply(drift, dist, out=c)
            theta += c
        if ds > 0.0 and root_u > 0.0:
            rng.standard_normal(out=c)
            c *= ds * root_u
            drift += c
        if ss > 0.0 and root_u > 0.0:
            rng.standard_normal(out=c)
            c *= ss * root_u
            logs += c
        c32, s32, t32 = self._trig
        t32[...] = logs
        np.exp(t32, out=t32)
        c32[...] = theta
        np.sin(c32, out=s32)
        np.cos(c32, out=c32)
        c32 *= t32
        s32 *= t32                          # s_n cos theta_n, s_n sin theta_n

    def rotate_into(self, dx: float, dy: float, out_x: NDArray[np.float64],
                    out_y: NDArray[np.float64]) -> None:
        """``out += s R(theta) (dx, dy)`` per particle (after :meth:`walk`)."""
        c, s = self._trig[0], self._trig[1]
        k = self._work[0]
        np.multiply(c, dx, out=k)
        out_x += k
        np.multiply(s, dy, out=k)
        out_x -= k                          # x += s (cos dx - sin dy)
        np.multiply(s, dx, out=k)
        out_y += k
        np.multiply(c, dy, out=k)
        out_y += k                          # y += s (sin dx + cos dy)

    def circular(self, w: NDArray[np.float64], reference: float) -> tuple[float, float]:
        """Weighted circular mean and std of ``reference + theta_n`` (radians)."""
        c, s, _ = self._work
        np.cos(self.state[0], out=c)
        np.sin(self.state[0], out=s)
        cm, sm = float(np.dot(w, c)), float(np.dot(w, s))
        r = min(math.hypot(cm, sm), 1.0)
        mean = wrap(reference + math.atan2(sm, cm))
        std = math.sqrt(-2.0 * math.log(r)) if r > 0.0 else math.inf
        return mean, std


def wrap(angle: float) -> float:
    """``angle`` in [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi
