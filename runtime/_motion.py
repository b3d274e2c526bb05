"""Motion: ``predict`` / ``predict_odometry`` / ``predict_step``, the pose state's walk and heading
read-outs, and the floor map's wall penalty on the steps that cross a wall.

MotionMixin; the choices (pose, hard and soft walls) are in runtime/_base.py's notes.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deeplocnet.runtime import _checks
from deeplocnet.runtime._state import FilterState
from deeplocnet.runtime.pose import wrap

# a soft wall penalty scales the normalised weights by exp(-penalty) if that is at least this
# (a penalty under ~690); beyond, and for math.inf, the weights are renormalised from logw
MIN_WALL_FACTOR = 1e-300


class MotionMixin(FilterState):
    """FilterBase's predict step, pose read-outs and wall penalty (the state: runtime/_state.py)."""

    def predict(self, delta: ArrayLike, motion_std: ArrayLike | None = None) -> None:
        """Move every particle by ``delta`` (metres, ``(dim,)``, map frame) plus Gaussian noise.

        With ``pose=True`` the x, y part is rotated by each particle's heading offset and
        scaled by its scale; with a ``floor_map`` blocked steps are penalised.
        """
        step = _checks.vector("delta", delta, self.dim)
        std = self._motion_std(motion_std)                  # validated before any state changes
        if step[0] != 0.0 or step[1] != 0.0:
            self.heading_reference = math.atan2(step[1], step[0])
        self._apply_step(step, std)

    def predict_odometry(self, forward: float, left: float, dtheta: float,
                         motion_std: ArrayLike | None = None) -> None:
        """Body-frame odometry: ``forward``, ``left`` metres and ``dtheta`` radians (CCW).

        The body's map-frame heading is ``heading_reference`` (from ``initial_heading``,
        integrated here); the displacement is taken at the mid-point heading
        ``heading_reference + dtheta / 2``, then (with ``pose=True``) rotated by each
        particle's offset and scaled. A 3D filter moves in x, y (z gets its motion noise).
        """
        f = _checks.finite_float("forward", forward)
        lft = _checks.finite_float("left", left)
        dth = _checks.finite_float("dtheta", dtheta)
        psi = self.heading_reference + 0.5 * dth
        c, s = math.cos(psi), math.sin(psi)
        step = np.zeros(self.dim)
        step[0], step[1] = f * c - lft * s, f * s + lft * c
        self._apply_step(step, self._motion_std(motion_std))
        self.heading_reference = wrap(self.heading_reference + dth)

    def predict_step(self, length: float, heading: float, motion_std: ArrayLike | None = None) -> None:
        """A pedestrian step of ``length`` metres (>= 0) along map-frame ``heading`` radians
        (with ``pose=True``, up to each particle's offset and scale)."""
        n = _checks.non_negative_float("length", length)
        h = _checks.finite_float("heading", heading)
        step = np.zeros(self.dim)
        step[0], step[1] = n * math.cos(h), n * math.sin(h)
        self._apply_step(step, self._motion_std(motion_std))
        self.heading_reference = wrap(h)

    def _motion_std(self, motion_std: ArrayLike | None) -> NDArray[np.float64]:
        if motion_std is None:
            return self.motion_std
        return _checks.per_item("motion_std", motion_std, self.dim, _checks.MAX_STD_M)

    def _apply_step(self, step: NDArray[np.float64], std: NDArray[np.float64]) -> None:
        """Move by the map-frame ``step`` with noise ``std``: the paper's filter without pose and map."""
        if self._pose is None and self.floor_map is None:
            self.rng.standard_normal(out=self._noise)
            self._noise *= std[:, None]
            self._noise += step[:, None]
            self._pos += self._noise
            self._clip()
            return
        self._move(step, std)

    def _move(self, step: NDArray[np.float64], std: NDArray[np.float64]) -> None:
        """predict with the pose state and/or the floor map (draws: pose walk, then motion noise)."""
        if self.floor_map is not None:
            self._pos_next[:2] = self._pos[:2]       # where each step starts (free until resampling)
        if self._pose is not None:
            self._pose.walk(self.rng, math.hypot(step[0], step[1]))
        self.rng.standard_normal(out=self._noise)
        self._noise *= std[:, None]
        if self._pose is not None:
            self._pose.rotate_into(step[0], step[1], self._noise[0], self._noise[1])
            if self.dim == 3:
                self._noise[2] += step[2]
        else:
            self._noise += step[:, None]
        self._pos += self._noise
        self._clip()
        if self.floor_map is not None:
            self._walls()

    def _walls(self) -> None:
        """Penalise the particles whose step ended in, or crossed, an occupied cell."""
        assert self.floor_map is not None
        start = self._pos_next
        blocked = self.floor_map.segment_blocked(start[0], start[1], self._pos[0], self._pos[1],
                                                 out=self._blocked)
        if not blocked.any():
            return
        if math.isinf(self.wall_penalty):
            np.subtract(self.logw, self.wall_penalty, out=self.logw, where=blocked)
        else:                                        # logw - 0 is logw: cheaper than where= here
            step = self._noise[0]                    # scratch: the motion noise is applied
            np.multiply(blocked, self.wall_penalty, out=step)
            self.logw -= step
        factor = math.exp(-self.wall_penalty)
        if factor >= MIN_WALL_FACTOR:                # soft: on the weights, no exp per particle
            self._penalise_weights(blocked, factor)
        else:                                        # hard (or as good as): from logw
            self._renormalise()
        self._settle(resample=math.isinf(self.wall_penalty))   # hard walls: the dead are replaced at once

    def _penalise_weights(self, blocked: NDArray[np.bool_], factor: float) -> None:
        """A soft wall penalty on the normalised weights: ``w *= factor`` where blocked, then
        ``w /= s``, ``s = sum w`` (the step's evidence, ``log s``): what :meth:`_renormalise`
        gives from ``logw`` (``w`` is always ``logw`` normalised, and max ``logw`` 0, when a
        step starts; kept so), to rounding, without its exp over every particle.
        ``s >= factor >= MIN_WALL_FACTOR`` (``w`` sums to 1), so it is never 0."""
        w = self.w
        np.multiply(w, factor, out=w, where=blocked)
        s = float(w.sum())
        w /= s
        self.ess = float(1.0 / np.dot(w, w))
        self.log_evidence += math.log(s)
        top = float(self.logw.max())                 # keep normalise's max(logw) == 0
        if top != 0.0:
            self.logw -= top

    def estimate_heading(self) -> tuple[float, float]:
        """Weighted circular mean and std (radians) of each particle's heading.

        The heading is ``heading_reference`` (the body's odometry heading, the last step's
        heading, or the last ``delta``'s direction) plus the particle's offset; the std is
        the circular one, ``sqrt(-2 ln R)``. Without ``pose``: ``(heading_reference, 0.0)``.
        """
        if self._pose is None:
            return self.heading_reference, 0.0
        return self._pose.circular(self.w, self.heading_reference)

    @property
    def heading_offsets(self) -> NDArray[np.float64] | None:
        """Per-particle heading offset (rad), drift rate (rad/m) and log-scale, ``(3, N)``:
        a read-only view valid until the next predict or update (None without ``pose``)."""
        if self._pose is None:
            return None
        view = self._pose.state.view()
        view.flags.writeable = False
        return view
