"""Kidnapped device: notice that the scans stopped fitting the estimate, and re-draw part
of the cloud where the scan says the device is (the filters' ``kidnap_detection``).

    state = KidnapState(n_aps, n_particles, dim, fraction=0.2)
    z2 = state.misfit(aps, mean, idx, dr)     # each scan; keeps the scan's ranges
    if state.observe(z2):                     # suspect: the misfit rose
        fill state.cand                       # the filter: N points over its bounds
        state.weigh_candidates(aps)           # state.loglik <- each one's fit to the scan
        if state.gain() > threshold and state.offset() > KAPPA: ...   # kidnapped: re-draw

The test has two stages. First the misfit ``ln(dr / de)^2`` averaged over the heard APs
at the estimate (``dr`` the reading's range, ``de`` the distance from the estimate, both
floored at 1 m) feeds a fast and a slow running mean (weights ``FAST`` and ``SLOW`` a
scan); after ``WARMUP`` scans, the fast one ``SUSPECT_RISE`` above the slow one makes a
suspicion. Log-distance shadowing makes ``ln(dr / d)`` Gaussian, so the mean is not
ruled by the long tail of far APs' ranges as the scan's evidence is. The rise alone
cannot tell a kidnap from a stretch of NLOS scans (both raise it); the second stage can:
``N`` candidates over the bounds are weighed by a Student-t on ``ln(dr / de)`` (``DOF``
degrees of freedom, its squared scale the slow mean, i.e. the misfit the filter showed
while tracking), and the device is kidnapped only if the best candidate explains the scan
``threshold`` (log-likelihood) better than the estimate does, and the estimate lies more
than ``KAPPA`` spreads of the scan's fix from it (the fix: the candidates' mean weighted
by their fits; its spread: their weighted rms distance from it, several metres here).
Under NLOS no place fits much better than the estimate; after a jump one does. The
second condition tells a jump from a tracking lapse: a lapse leaves the estimate a few
metres off, within what one scan resolves (the next scans mend it), a kidnap puts it far
outside; without it the issue's normal walks fired once in 100 (a 6 m lapse, the
estimate 2.6 spreads from the fix), with it none.

The re-draw: ``fraction`` of the cloud (after a resampling) is drawn from the candidates
by their weights (systematic resampling, jittered by ``JITTER`` candidate spacings), the
rest kept, every weight 1/N; the next scans decide between the two. A uniform re-scatter
leaves a few particles near the device and converges at the rate of a global start; these
start where the scan points. The test then waits ``HOLD`` scans.

What does not pay (tests/test_runtime_kidnap.py's scenario, scratch measurements in
docs/RESULTS.md): a larger ``fraction`` (0.5, 1), less jitter, the re-drawn particles
weighed at once by the firing scan, or the candidates' fits summed over the scans of a
held suspicion (which catches every late jump but fires in 17 of 100 normal walks). The
runs that are slow to return start, like a filter reset 5 m from the truth, from one
scan's fix; the PF's convergence from there, not the detection, sets the pace.

Cost: the misfit is ``(k,)`` work per scan; a suspicion weighs ``N x k`` candidate-AP
pairs, about three updates' time (a scratch timing, 3000 particles, 20 APs: 8 ms against
2.5 ms a step), and comes in about 4 scans in a hundred of the issue's normal walks
(``SUSPECT_RISE`` 0.10; 0.15 had 0.8 in a hundred, but caught 4 of 76 more jumps a scan or
more late), a third of Table II's NLOS-heavy scans. Memory: every
buffer is sized here, once (``arrays``); per scan only ``(k,)`` temporaries (with a floor
map a suspicion's candidates come from its sampler, which allocates ``(N,)`` ones, as at a
start).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from deeplocnet.runtime.weights import normalise

FAST, SLOW = 0.5, 0.05
WARMUP, HOLD = 10, 3
# the rise of the fast mean over the slow one that has the candidates weighed
SUSPECT_RISE = 0.10
DEFAULT_THRESHOLD = 12.0
DEFAULT_FRACTION = 0.2
# the candidates' Student-t: degrees of freedom, and a floor on its squared scale (ln units)
DOF = 4.0
MIN_SCALE2 = 0.02
# jitter of a drawn candidate, in candidate spacings ((volume of the bounds / N)^(1/dim))
JITTER = 1.0
# a kidnap puts the estimate more than KAPPA spreads of the scan's fix (the candidates'
# weighted rms distance from their weighted mean) from that fix; nearer, a better fit is a
# tracking lapse within what one scan resolves, which the next scans mend by themselves
KAPPA = 3.0


class KidnapState:
    """The running test and the buffers of the re-draw."""

    def __init__(self, n_aps: int, n_particles: int, dim: int, fraction: float) -> None:
        self.fraction = fraction
        self.ranges = np.empty(n_aps)                  # the last scan's ranges, heard APs first
        self.z2 = np.empty(n_aps)                      # ... and ln(dr / de)^2 at the estimate
        self.heard = np.empty(n_aps, dtype=np.intp)    # ... and their AP indices
        self.n_heard = 0
        self.at = np.zeros(dim)                        # ... and the estimate it was judged at
        self.cand = np.empty((dim, n_particles))       # candidates, filled by the filter
        self.loglik = np.empty(n_particles)
        self._d2 = np.empty(n_particles)
        self._t = np.empty(n_particles)
        self.pick = np.empty(n_particles, dtype=np.intp)
        self.judged = 0                 # scans the test judged (armed, not holding), ever
        self.reset()

    @property
    def arrays(self) -> list[NDArray[np.generic]]:
        return [self.ranges, self.z2, self.heard, self.at, self.cand, self.loglik, self._d2, self._t,
                self.pick]

    def reset(self) -> None:
        self.fast = self.slow = 0.0
        self.seen = 0                   # scans in the running means
        self.hold = 0                   # scans the test still waits after firing

    def misfit(self, aps: NDArray[np.float64], mean: NDArray[np.float64], idx: NDArray[np.intp],
               dr: NDArray[np.float64]) -> float:
        """Mean of ``ln(dr / de)^2`` over the heard APs ``idx`` (ranges ``dr``, ``(k,)``) at
        ``mean``; keeps ``idx`` and ``dr`` for :meth:`weigh_candidates`."""
        k = idx.size
        self.n_heard = k
        self.heard[:k] = idx
        self.at[...] = mean
        np.maximum(dr, 1.0, out=self.ranges[:k])
        de = np.sqrt(((aps[idx] - mean) ** 2).sum(axis=1))
        z2 = self.z2[:k]
        np.log(self.ranges[:k] / np.maximum(de, 1.0), out=z2)
        np.square(z2, out=z2)
        return float(np.mean(z2))

    def observe(self, inc: float) -> bool:
        """Add the last scan's misfit to the running means: True = suspect a kidnap."""
        if not math.isfinite(inc):    # tempered (its scan is scaled) or nothing usable
            return False
        self.seen += 1
        if self.seen == 1:
            self.fast = self.slow = inc
        else:
            self.fast += FAST * (inc - self.fast)
            self.slow += SLOW * (inc - self.slow)
        if self.hold > 0:
            self.hold -= 1
            return False
        if self.seen < WARMUP:
            return False
        self.judged += 1
        return self.fast - self.slow > SUSPECT_RISE

    def fired(self) -> None:
        """After a re-scatter: the slow level is what tracking looked like; start the fast
        one again from it, and wait ``HOLD`` scans."""
        self.fast = self.slow
        self.hold = HOLD

    def gain(self) -> float:
        """How much better the best candidate explains the scan than the estimate does
        (the Student-t log-fits of :meth:`weigh_candidates`, which must have run)."""
        scale2 = DOF * max(self.slow, MIN_SCALE2)
        at_estimate = -0.5 * (DOF + 1.0) * float(np.log1p(self.z2[:self.n_heard] / scale2).sum())
        return float(self.loglik.max()) - at_estimate

    def offset(self) -> float:
        """The estimate's distance from the scan's fix (the candidates' mean weighted by
        ``exp(loglik)``) in units of the fix's spread (their weighted rms distance from it)."""
        w, d = self._t, self._d2
        normalise(self.loglik, w)                      # loglik shifted to max 0: gain() is done
        spread2 = off2 = 0.0
        for a in range(self.cand.shape[0]):
            mu = float(np.dot(self.cand[a], w))
            np.subtract(self.cand[a], mu, out=d)
            np.square(d, out=d)
            spread2 += float(np.dot(d, w))
            off2 += (float(self.at[a]) - mu) ** 2
        return math.sqrt(off2 / max(spread2, 1e-12))

    def weigh_candidates(self, aps: NDArray[np.float64]) -> None:
        """``loglik`` <- each candidate's Student-t log-fit of ``ln(dr / de)`` over the APs
        heard in the scan kept by :meth:`misfit` (per AP: ``-(DOF + 1) / 2 ln(1 + z^2 /
        (DOF s^2))``, ``s^2`` the slow mean, floored at ``MIN_SCALE2``)."""
        scale2 = DOF * max(self.slow, MIN_SCALE2)
        half = 0.5 * (DOF + 1.0)
        ll, d2, t = self.loglik, self._d2, self._t
        ll.fill(0.0)
        for j in range(self.n_heard):
            ap = aps[self.heard[j]]
            d2.fill(0.0)
            for a in range(self.cand.shape[0]):
                np.subtract(self.cand[a], ap[a], out=t)
                np.square(t, out=t)
                d2 += t
            np.maximum(d2, 1.0, out=d2)
            np.log(d2, out=d2)                         # ln de^2
            np.subtract(2.0 * math.log(self.ranges[j]), d2, out=t)
            np.square(t, out=t)                        # (2 z)^2
            t *= 0.25 / scale2
            np.log1p(t, out=t)
            t *= half
            ll -= t

    def spread(self, rng: np.random.Generator, fresh: NDArray[np.float64],
               bounds: NDArray[np.float64]) -> None:
        """Jitter the drawn candidates ``fresh`` (``(dim, n)``) by ``JITTER`` candidate
        spacings (Gaussian), clipped to ``bounds``: a draw repeats the best candidates, and
        the repeats should not wait for the motion noise to part."""
        lo, hi = bounds
        dim, n = fresh.shape
        h = JITTER * (float(np.prod(hi - lo)) / self.cand.shape[1]) ** (1.0 / dim)
        t = self._t[:n]
        for a in range(dim):
            rng.standard_normal(out=t)
            t *= h
            fresh[a] += t
        np.clip(fresh, lo[:, None], hi[:, None], out=fresh)
