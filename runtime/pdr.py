"""Pedestrian dead reckoning: steps from the accelerometer, length by Weinberg, heading from the
rotation vector. numpy and the standard library only; streaming; fixed-size state.

Canonical call (samples in time order, in chunks of any size; the two streams interleaved)::

    from deeplocnet.runtime.pdr import PDR
    pdr = PDR()                                   # k = WEINBERG_K (the filter's scale state refines it)
    pdr.feed_rotation(t, x, y, z)                 # TYPE_ROTATION_VECTOR values[0..2] (w optional)
    for ev in pdr.feed_accel(t, ax, ay, az):      # m/s^2, seconds
        ev.t, ev.length, ev.heading               # s, m, rad (map frame, counter-clockwise from +x)

The parts:

* :class:`StepDetector`: the acceleration magnitude, low-passed by a first-order filter whose
  coefficient follows each sample's time step (``LOWPASS_HZ``); a step is a local maximum of the
  filtered signal whose rise above the lowest value since the previous step (the *swing*) is at
  least ``max(MIN_SWING, ADAPT_FRAC * recent swing)``, and which comes at least
  ``MIN_STEP_INTERVAL_S`` after the previous step. The recent swing is an average over accepted
  steps (rate ``SWING_RATE``), forgotten after ``IDLE_RESET_S`` without a step. A gap in the
  samples longer than ``GAP_RESET_S`` restarts the filter. The step's time is its peak sample's.
* :func:`weinberg_length`: ``k * (a_max - a_min) ** 0.25`` over the step's filtered signal.
* :func:`heading_from_rotation_vector`: Android's azimuth (``SensorManager.getOrientation``,
  clockwise from north, of the phone's +y axis) to the map frame (x east, y north,
  counter-clockwise from +x): ``heading = pi/2 - azimuth``, unwrapped. The offset between the
  phone's north and the map's (declination, a building's magnetic field, how the phone is held)
  is left to the filter's heading state.
* :class:`PDR`: the three together. A step's heading is the mean of the (unwrapped) rotation
  headings since the previous step, from a fixed ring of recent rotation samples.

State is never NaN: samples with NaN/inf values, or times not after the previous sample's, are
skipped and counted (``n_bad``, ``n_bad_accel``, ``n_bad_rotation``). The constants below are the
algorithm; ``android_stub/kotlin/.../StepDetector.kt`` repeats them and a test checks that both
give the same step times on a real trace.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

# --- the step detector's constants (measured on site1/F1, 106 traces: experiments/pdr_eval.py) ---
# Low-pass cut-off of the magnitude: walking cadence is 1.5-2.5 Hz; 2 Hz keeps the step
# fundamental and drops the heel-strike ringing that made double peaks (per-trace spread of the
# fitted Weinberg constant, CV over 104 F1 traces: 3 Hz 0.109, 2 Hz 0.096, 1.5 Hz 0.087 but a
# weaker fundamental at a brisk pace; at min_swing 2, adapt 0.4, interval 0.3 s).
LOWPASS_HZ = 2.0
# Two steps at least this far apart: caps the cadence at 2.5 Hz (brisk walking is ~2.2 Hz);
# 0.3 s let the small bump between two steps through (CV 0.091 -> 0.084).
MIN_STEP_INTERVAL_S = 0.4
# Smallest peak-minus-valley swing (m/s^2) of the filtered magnitude that is a step. On F1 the
# swings are bimodal: 0.3-2 while the surveyor stands or shuffles at a waypoint, 3-16 walking.
# CV 0.5: 0.119, 1: 0.113, 2: 0.096, 3: 0.085 (2 Hz); 2 is kept for gentler walkers and phones.
MIN_SWING = 2.0
# Adaptive part: a step needs ADAPT_FRAC of the recent average swing (rejects the small bump
# between two strong steps without missing weak steps after a strong stretch). 0.3-0.6 differ
# by < 0.01 in CV; 0.5 with the 5 s idle reset was the best of the grid.
ADAPT_FRAC = 0.5
# Average of accepted swings: each step moves it this share of the way.
SWING_RATE = 0.25
# No step for this long: the walker stopped; the average swing is forgotten.
IDLE_RESET_S = 5.0
# A gap in the accelerometer samples longer than this restarts the filter.
GAP_RESET_S = 0.5
# Weinberg's constant (metres per (m/s^2)^(1/4)) for the magnitude filtered as above: the median
# of per-trace fits on site1/F1 (0.439; F2, held out, fits 0.422). A per-walker scale belongs to
# the filter's scale state.
WEINBERG_K = 0.44
# Rotation samples kept for a step's mean heading (5 s at 50 Hz; more than one step).
HEADING_RING = 256


class StepEvent(NamedTuple):
    t: float  # s, the step's peak
    length: float  # m
    heading: float  # rad, map frame, counter-clockwise from +x, unwrapped


def _finite_rows(*cols: NDArray[np.float64]) -> NDArray[np.bool_]:
    ok = np.ones(cols[0].shape, dtype=bool)
    for c in cols:
        ok &= np.isfinite(c)
    return ok


def _columns(name: str, n_cols: int, *values: ArrayLike) -> list[NDArray[np.float64]]:
    cols = [np.atleast_1d(np.asarray(v, dtype=np.float64)) for v in values]
    shape = cols[0].shape
    if len(cols) != n_cols or any(c.shape != shape or c.ndim != 1 for c in cols):
        raise ValueError(f"{name}: {n_cols} one-dimensional arrays of one length expected, "
                         f"got shapes {[c.shape for c in cols]}")
    return cols


class StepDetector:
    """Steps from accelerometer samples; see the module docstring for the algorithm.

    ``feed(t, ax, ay, az)`` takes a chunk (scalars or ``(n,)`` arrays, seconds and m/s^2) and
    returns ``(t_step, a_max, a_min)``, three ``(k,)`` arrays for the k steps found in it.
    """

    def __init__(
        self,
        *,
        lowpass_hz: float = LOWPASS_HZ,
        min_step_interval_s: float = MIN_STEP_INTERVAL_S,
        min_swing: float = MIN_SWING,
        adapt_frac: float = ADAPT_FRAC,
        swing_rate: float = SWING_RATE,
        idle_reset_s: float = IDLE_RESET_S,
        gap_reset_s: float = GAP_RESET_S,
    ) -> None:
        for name, v in [("lowpass_hz", lowpass_hz), ("min_step_interval_s", min_step_interval_s),
                        ("min_swing", min_swing), ("idle_reset_s", idle_reset_s),
                        ("gap_reset_s", gap_reset_s)]:
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} == {v!r}, must be finite and > 0")
        for name, v in [("adapt_frac", adapt_frac), ("swing_rate", swing_rate)]:
            if not (isinstance(v, (int, float)) and 0 <= v <= 1):
                raise ValueError(f"{name} == {v!r}, must be in [0, 1]")
        self.lowpass_hz = float(lowpass_hz)
        self.min_step_interval_s = float(min_step_interval_s)
        self.min_swing = float(min_swing)
        self.adapt_frac = float(adapt_frac)
        self.swing_rate = float(swing_rate)
        self.idle_reset_s = float(idle_reset_s)
        self.gap_reset_s = float(gap_reset_s)
        self.n_bad = 0  # samples skipped: NaN/inf, or time not after the previous sample's
        self.n_samples = 0
        self.n_steps = 0
        self.reset()

    def reset(self) -> None:
        """Forget the signal (counters are kept)."""
        self._t_last = -math.inf  # last sample's time
        self._f = 0.0  # filtered magnitude
        self._f_prev = 0.0  # its previous value
        self._t_prev = -math.inf  # the previous sample's time (a peak's time when detected)
        self._rising = False
        self._started = False
        self._valley = math.inf  # lowest filtered value since the last step
        self._t_step = -math.inf  # last step's time
        self._swing_avg = 0.0

    def _sample(self, t: float, m: float) -> tuple[float, float, float] | None:
        """One magnitude sample; returns (t_peak, a_max, a_min) if it closes a step."""
        dt = t - self._t_last
        self._t_last = t
        if not self._started or dt > self.gap_reset_s:
            # (re)start: the filter begins at the sample, no peak can be pending
            self._started = True
            self._f = self._f_prev = m
            self._t_prev = t
            self._rising = False
            self._valley = m
            return None
        # first-order low-pass with its coefficient from this sample's time step (exact for an
        # RC filter sampled at dt), so a phone's jittery 50 Hz does not shift the cut-off
        alpha = 1.0 - math.exp(-2.0 * math.pi * self.lowpass_hz * dt)
        f = self._f + alpha * (m - self._f)
        out = None
        if t - self._t_step > self.idle_reset_s:
            self._swing_avg = 0.0
        if self._rising and f < self._f_prev:
            # the previous sample was a local maximum
            peak = self._f_prev
            swing = peak - self._valley
            need = max(self.min_swing, self.adapt_frac * self._swing_avg)
            if swing >= need and self._t_prev - self._t_step >= self.min_step_interval_s:
                out = (self._t_prev, peak, self._valley)
                self._swing_avg += self.swing_rate * (swing - self._swing_avg)
                self._t_step = self._t_prev
                self._valley = f
                self.n_steps += 1
        if f < self._valley:
            self._valley = f
        if f > self._f_prev:
            self._rising = True
        elif f < self._f_prev:
            self._rising = False
        self._f_prev = f
        self._f = f
        self._t_prev = t
        return out

    def feed(
        self, t: ArrayLike, ax: ArrayLike, ay: ArrayLike, az: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        tt, x, y, z = _columns("feed(t, ax, ay, az)", 4, t, ax, ay, az)
        ok = _finite_rows(tt, x, y, z)
        # the magnitude is vectorised; the recursion runs per sample (python floats: no array
        # allocation per sample, and the same double arithmetic as the Kotlin port)
        mag = np.sqrt(x * x + y * y + z * z)
        steps: list[tuple[float, float, float]] = []
        for ti, mi, oki in zip(tt.tolist(), mag.tolist(), ok.tolist(), strict=True):
            if not oki or ti <= self._t_last:
                self.n_bad += 1
                continue
            self.n_samples += 1
            s = self._sample(ti, mi)
            if s is not None:
                steps.append(s)
        a = np.array(steps, dtype=np.float64).reshape(-1, 3)
        return a[:, 0].copy(), a[:, 1].copy(), a[:, 2].copy()


def weinberg_length(a_max: ArrayLike, a_min: ArrayLike, k: float = WEINBERG_K) -> NDArray[np.float64]:
    """Weinberg's step length ``k * (a_max - a_min) ** (1/4)`` in metres (a negative or non-finite
    swing gives 0). ``a_*`` in m/s^2, of the signal the constant was fitted on."""
    swing = np.asarray(a_max, dtype=np.float64) - np.asarray(a_min, dtype=np.float64)
    swing = np.where(np.isfinite(swing) & (swing > 0), swing, 0.0)
    return np.asarray(k * np.sqrt(np.sqrt(swing)), dtype=np.float64)


def azimuth_from_rotation_vector(
    x: ArrayLike, y: ArrayLike, z: ArrayLike, w: ArrayLike | None = None
) -> NDArray[np.float64]:
    """Android's azimuth (rad, clockwise from north, in (-pi, pi]) of a rotation vector, as
    ``SensorManager.getRotationMatrixFromVector`` then ``getOrientation`` give it:
    ``atan2(R[1], R[4])`` with ``R[1] = 2(xy - zw)``, ``R[4] = 1 - 2(x^2 + z^2)``.
    ``w`` defaults to ``sqrt(1 - x^2 - y^2 - z^2)`` (clipped at 0), as Android does; the
    quaternion is normalised first."""
    qx, qy, qz = (np.asarray(v, dtype=np.float64) for v in (x, y, z))
    if w is None:
        qw = np.sqrt(np.clip(1.0 - qx * qx - qy * qy - qz * qz, 0.0, None))
    else:
        qw = np.asarray(w, dtype=np.float64)
    n = np.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    n = np.where(n > 0, n, 1.0)
    qx, qy, qz, qw = qx / n, qy / n, qz / n, qw / n
    return np.asarray(np.arctan2(2.0 * (qx * qy - qz * qw), 1.0 - 2.0 * (qx * qx + qz * qz)))


def heading_from_rotation_vector(
    x: ArrayLike, y: ArrayLike, z: ArrayLike, w: ArrayLike | None = None
) -> NDArray[np.float64]:
    """Map-frame heading (rad, counter-clockwise from +x = east, y = north) of rotation-vector
    samples: ``pi/2 - azimuth``, unwrapped along the samples (scalars: wrapped to (-pi, pi])."""
    h = np.pi / 2 - azimuth_from_rotation_vector(x, y, z, w)
    if h.ndim == 0:
        return np.asarray(math.remainder(float(h), 2 * math.pi))
    return np.asarray(np.unwrap(h))


class PDR:
    """Steps with length and heading from accelerometer and rotation-vector streams.

    ``feed_rotation`` before (or interleaved with) ``feed_accel`` over the same time span: a
    step's heading is the mean rotation heading since the previous step. A step found before any
    rotation sample carries heading 0.0 and is counted in ``n_steps_without_heading``.
    Headings are continuous (unwrapped) across the stream.
    """

    def __init__(self, *, k: float = WEINBERG_K, detector: StepDetector | None = None) -> None:
        if not (isinstance(k, (int, float)) and math.isfinite(k) and k > 0):
            raise ValueError(f"k == {k!r}, must be finite and > 0")
        self.k = float(k)
        self.detector = detector if detector is not None else StepDetector()
        # fixed ring of recent rotation samples: time and unwrapped heading
        self._ring_t = np.full(HEADING_RING, -np.inf)
        self._ring_h = np.zeros(HEADING_RING)
        self._ring_i = 0
        self._heading = 0.0  # last unwrapped heading
        self._has_heading = False
        self._t_rot = -math.inf
        self._t_last_step = -math.inf
        self.n_bad_rotation = 0
        self.n_steps_without_heading = 0
        self.distance_m = 0.0

    @property
    def nbytes(self) -> int:
        """Bytes held in arrays (the heading ring); nothing grows with the stream."""
        return int(self._ring_t.nbytes + self._ring_h.nbytes)

    @property
    def n_bad_accel(self) -> int:
        return self.detector.n_bad

    @property
    def heading(self) -> float:
        """The latest rotation heading (rad, unwrapped; 0.0 before the first sample)."""
        return self._heading

    def feed_rotation(
        self, t: ArrayLike, x: ArrayLike, y: ArrayLike, z: ArrayLike, w: ArrayLike | None = None
    ) -> None:
        cols = _columns("feed_rotation(t, x, y, z[, w])", 4 if w is None else 5,
                        *((t, x, y, z) if w is None else (t, x, y, z, w)))
        tt = cols[0]
        ok = _finite_rows(*cols)
        ok &= (cols[1] ** 2 + cols[2] ** 2 + cols[3] ** 2 + (cols[4] ** 2 if w is not None else 0.0)) > 0
        h = np.pi / 2 - azimuth_from_rotation_vector(*cols[1:])
        for ti, hi, oki in zip(tt.tolist(), h.tolist(), ok.tolist(), strict=True):
            if not oki or ti <= self._t_rot:
                self.n_bad_rotation += 1
                continue
            self._t_rot = ti
            if self._has_heading:
                # unwrap against the previous heading: the nearest 2*pi multiple
                hi = self._heading + math.remainder(hi - self._heading, 2 * math.pi)
            else:
                hi = math.remainder(hi, 2 * math.pi)
                self._has_heading = True
            self._heading = hi
            self._ring_t[self._ring_i] = ti
            self._ring_h[self._ring_i] = hi
            self._ring_i = (self._ring_i + 1) % HEADING_RING

    def _step_heading(self, t0: float, t1: float) -> float:
        if not self._has_heading:
            self.n_steps_without_heading += 1
            return 0.0
        sel = (self._ring_t > t0) & (self._ring_t <= t1)
        if not sel.any():
            # no sample in the step: the latest one at or before its end, else the latest of all
            before = self._ring_t <= t1
            if before.any():
                return float(self._ring_h[np.argmax(np.where(before, self._ring_t, -np.inf))])
            return self._heading
        return float(self._ring_h[sel].mean())

    def feed_accel(self, t: ArrayLike, ax: ArrayLike, ay: ArrayLike, az: ArrayLike) -> list[StepEvent]:
        ts, amax, amin = self.detector.feed(t, ax, ay, az)
        lengths = weinberg_length(amax, amin, self.k)
        out: list[StepEvent] = []
        for ti, li in zip(ts.tolist(), lengths.tolist(), strict=True):
            # the heading window: since the previous step, at most one second back (a first step)
            t0 = max(self._t_last_step, ti - 1.0)
            out.append(StepEvent(ti, li, self._step_heading(t0, ti)))
            self._t_last_step = ti
            self.distance_m += li
        return out
