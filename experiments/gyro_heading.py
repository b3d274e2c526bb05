"""Step headings from the gyroscope, aligned to the compass at the start (a heading source for PDR).

    steps = run_pdr(trace)[1]                      # (n, 3) t, length, compass heading (runtime PDR)
    steps = with_gyro_heading(steps, trace)        # same steps, heading from the integrated gyro

Why: in a mall the rotation vector's azimuth (magnetometer-fused) bends by
10-20 deg along a walk (steel, escalators, shop fittings; site1/F1 straight
segments: median 9.6 deg, p90 25 deg off, and removing each trace's median
offset does not shrink it), while the gyroscope's integrated yaw drifts by a
degree or so over a few minutes. So the heading is the yaw rate (the gyro
vector projected on "up", from the accelerometer averaged over the last
``GRAVITY_WINDOW_S``, so a phone not held quite flat still measures yaw)
integrated in time, plus one offset: the circular mean of compass minus gyro
over the first ``ALIGN_S`` seconds of the trace, taken causally (before that
time the mean so far). The filter's heading state absorbs what that offset
gets wrong.

Measured (site1/F1, folds 0-1 of 5, seed 0, known start, PF 1000 particles):
compass headings 2.86 m mean waypoint error, gyro + first-3 s offset 2.56 m;
a slowly adapting offset (EMA of compass minus gyro, time constant 10 / 30 /
60 s) 2.75 / 2.67 / 2.65 m. Dead reckoning alone is worse with it (4.89 m
against 3.93: the start offset is not corrected without the filter).
numpy only (it could move into runtime/pdr.py as a streaming stage).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from deeplocnet.runtime.pdr import heading_from_rotation_vector

ALIGN_S = 3.0            # s of compass used for the offset
GRAVITY_WINDOW_S = 1.0   # s of accelerometer averaged for "up"
MAX_DT_S = 0.2           # a gap in the gyro samples is not integrated across (no rotation assumed)


def gyro_heading(trace: Any) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
    """``(t, heading)`` at the gyro's sample times (rad, map frame, CCW from +x), or None when
    the trace lacks gyroscope, accelerometer or rotation-vector samples."""
    g, a, r = trace.gyro, trace.accel, trace.rotvec
    if len(g) < 2 or len(a) < 2 or len(r) < 1:
        return None
    t = g[:, 0]
    # up in the device frame: the accelerometer's trailing mean over GRAVITY_WINDOW_S (cumulative sums)
    ca = np.vstack([np.zeros((1, 3)), np.cumsum(a[:, 1:4], axis=0)])
    hi = np.searchsorted(a[:, 0], t, side="right")
    lo = np.searchsorted(a[:, 0], t - GRAVITY_WINDOW_S, side="left")
    hi = np.maximum(hi, lo + 1)
    hi = np.minimum(hi, len(a))
    lo = np.minimum(lo, hi - 1)
    up = (ca[hi] - ca[lo]) / (hi - lo)[:, None]
    norm = np.linalg.norm(up, axis=1, keepdims=True)
    up = np.where(norm > 0, up / np.where(norm > 0, norm, 1.0), np.array([0.0, 0.0, 1.0]))
    yaw_rate = np.einsum("ij,ij->i", g[:, 1:4], up)
    dt = np.clip(np.diff(t, prepend=t[0]), 0.0, MAX_DT_S)
    h_gyro = np.cumsum(yaw_rate * dt)
    compass = np.unwrap(heading_from_rotation_vector(r[:, 1], r[:, 2], r[:, 3]))
    # compass minus gyro, circular mean over the first ALIGN_S s, causally (the mean so far before it)
    d = np.exp(1j * (np.interp(t, r[:, 0], compass) - h_gyro))
    in_window = t <= t[0] + ALIGN_S
    mean_so_far = np.cumsum(np.where(in_window, d, 0.0))
    final = mean_so_far[np.flatnonzero(in_window)[-1]]
    offset = np.angle(np.where(in_window, mean_so_far, final))
    return t, np.unwrap(h_gyro + offset)


def with_gyro_heading(steps: NDArray[np.float64], trace: Any) -> NDArray[np.float64]:
    """``steps`` ``(n, 3)`` with column 2 replaced by the gyro heading at each step's time
    (unchanged when the trace has no gyro)."""
    gh = gyro_heading(trace)
    if gh is None or steps.shape[0] == 0:
        return steps
    out = steps.copy()
    out[:, 2] = np.interp(steps[:, 0], gh[0], gh[1])
    return out
