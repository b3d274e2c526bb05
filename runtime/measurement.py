"""The DeepLocNet measurement model on (k APs heard) x (N particles) arrays.

Algorithm 1 of the paper with the errata fixed (NOTES 3-5): per pair,

    nc:  dz = |dr - de|
    hc:  dz = |dr - de| where the classifier says LOS; NLOS pairs are dropped
    sc:  dz = p_LOS |dr - de| + p_NLOS |dr - dn|,  dn ~ N(R, 3^2)
    ll  = -dz^2 / (2 var)                         (summed over APs by the caller)

and one principled mode beyond the paper,

    mix: ll = log( p_LOS N(dr; de, var) + p_NLOS q(dr | de) ),
         q: log(dr / de) ~ N(nlos_log_bias, nlos_log_std^2)  (walls only add loss)
         or, with ``nlos_model="learned"``, q: log(dr / de) ~ N(mu(de), sigma(de)^2),
         the classifier file's fitted NLOS range model (runtime/nlos_range.py)

sc draws dn per particle-AP pair (``nlos_draw="per_pair"``, the default,
Algorithm 1 literally) or once per AP and scan, shared by all particles
(``"per_ap"``): each particle's dn has the same distribution, but per pair
the draws rank the particles at random (median ESS 2 of 2000 on a corridor
with walls, tests/test_runtime_filters.py). Per AP is faster and keeps the
ESS, and on Table II it is better for the PF but worse for FastSLAM
(docs/RESULTS.md), so the paper's draw stays the default.

The Gaussian's normalising constant is a per-AP constant that cancels in the
weights, so the PF's nc/hc/sc use the bare kernel; FastSLAM's variance S
differs between particles, so it passes ``var_ref`` and gets the
``-log(S / sigma^2) / 2`` term too; mix needs both densities normalised.
hc and the optional range gate drop a pair by giving it exactly 0.
Everything is computed in place in float32 work buffers; the callers floor
the variances (``MIN_VARIANCE_M2`` in _base) so the kernel stays finite.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from deeplocnet.runtime.classifier import Classifier
from deeplocnet.runtime.nlos_range import NLOSRange

F32 = np.float32
NLOS_DRAWS = ("per_ap", "per_pair")
NLOS_MODELS = ("fixed", "learned")
# learned q: dr floored here (1 mm) so log(dr) stays finite; rangings are far above it in practice
MIN_RANGE_Q_M = 1e-3


@dataclass(frozen=True)
class MeasurementConfig:
    mode: str
    classifier: Classifier | None
    sensing_range: float
    nlos_range_std: float = 3.0      # sigma_n of dn ~ N(R, sigma_n^2), the paper's value
    nlos_log_bias: float = 0.7       # mix: median NLOS dr/de = e^0.7 ~ 2 (about 6 dB of walls)
    nlos_log_std: float = 0.6        # mix: spread of log(dr/de) under NLOS
    range_gate: bool = False         # Algorithm 1 literally: drop pairs with de > R
    nlos_draw: str = "per_pair"      # sc's dn: "per_pair" (Algorithm 1) or "per_ap" (shared)
    nlos_model: str = "fixed"        # mix's q: "fixed" (the two constants above) or "learned"
    nlos_range: NLOSRange | None = None  # the learned q (the classifier's), needed for "learned"


def pair_loglik(
    cfg: MeasurementConfig, de: NDArray[np.float32], dr: NDArray[Any], var: NDArray[Any],
    out: NDArray[np.float32], work: list[NDArray[np.float32]], rng: np.random.Generator,
    var_ref: NDArray[Any] | None = None,
) -> NDArray[np.float32]:
    """Log-likelihood of each pair into ``out`` (shape of ``de``).

    ``dr`` and ``var`` broadcast against ``de`` ((k, 1) for the PF, (k, N) for
    FastSLAM). ``work`` holds three float32 buffers of ``de``'s shape. The
    LOS probability used is left in ``work[0]`` (hc/sc/mix) and the pair's
    inclusion mask (1 kept, 0 dropped by hc or the range gate) in ``work[1]``
    for callers that weight their map updates by them.

    ``var_ref``: when ``var`` differs between particles (FastSLAM's innovation
    variance), nc/hc/sc add the Gaussian's normaliser ``-log(var / var_ref) / 2``
    so particles with an uncertain map are not favoured; mix always carries it.
    Dropped pairs contribute exactly 0.
    """
    p, t, u = work[0], work[1], work[2]
    np.subtract(de, dr, out=out)
    np.abs(out, out=out)                                # |dr - de|
    if cfg.mode != "nc":
        assert cfg.classifier is not None
        res = cfg.classifier.p_los(de, dr, out=p)
        if res is not None and res is not p:  # a user classifier may return its answer, not write it
            np.copyto(p, res, casting="unsafe")
    if cfg.mode == "sc":
        if cfg.nlos_draw == "per_pair":
            dn = t
        else:  # k draws in the head of u's buffer, broadcast over the particles
            dn = u.reshape(-1)[:de.shape[0]].reshape(-1, 1)
        rng.standard_normal(out=dn, dtype=F32)
        dn *= F32(cfg.nlos_range_std)
        dn += F32(cfg.sensing_range)
        np.subtract(dn, dr, out=t)
        np.abs(t, out=t)                                # |dr - dn|
        np.subtract(out, t, out=out)
        out *= p
        out += t                                        # p|dr-de| + (1-p)|dr-dn|
    if cfg.mode == "mix":
        if cfg.nlos_model == "learned":
            assert cfg.nlos_range is not None
            _mixture_learned(cfg.nlos_range, de, dr, var, out, p, t, u)
        else:
            _mixture(cfg, de, dr, var, out, p, t, u)
    else:
        np.square(out, out=out)
        np.divide(out, var, out=out)
        out *= F32(-0.5)
        if var_ref is not None:
            np.divide(var, var_ref, out=u)
            np.log(u, out=u)
            u *= F32(-0.5)
            out += u
    # the mask in t, by comparison straight into the float buffer (numpy casts
    # through a small internal chunk, not a full-size temporary); heaviside has
    # no SIMD loop and cost 30x more per step (deeplocnet.bench.candidates)
    if cfg.mode == "hc":
        np.greater_equal(p, F32(0.5), out=t)            # 1 where LOS (p_LOS >= 0.5), 0 dropped
    else:
        t.fill(1.0)
    if cfg.range_gate:
        np.less_equal(de, F32(cfg.sensing_range), out=u)  # 1 where de <= R
        t *= u
    if cfg.mode == "hc" or cfg.range_gate:
        out *= t  # safe: with floored variances every term above is finite
    return out


def _los_branch(d: NDArray[np.float32], var: NDArray[Any], p: NDArray[np.float32],
                t: NDArray[np.float32]) -> None:
    """mix's LOS branch in place: ``d <- log p + log N(dr; de, var)`` from ``d = |dr - de|``.

    Without the ``-log(2 pi)/2`` both branches omit; ``t`` is scratch.
    """
    np.square(d, out=d)
    np.divide(d, var, out=d)
    d *= F32(-0.5)
    np.log(var, out=t)
    t *= F32(0.5)
    d -= t
    np.maximum(p, F32(1e-6), out=t)
    np.log(t, out=t)
    d += t


def _mixture(
    cfg: MeasurementConfig, de: NDArray[np.float32], dr: NDArray[Any], var: NDArray[Any],
    out: NDArray[np.float32], p: NDArray[np.float32], t: NDArray[np.float32],
    u: NDArray[np.float32],
) -> None:
    _los_branch(out, var, p, t)                         # out held |dr - de|
    # NLOS branch: log(1-p) + log q(dr | de), q log-normal in dr / de
    np.maximum(de, F32(0.05), out=u)
    np.divide(dr, u, out=u)
    np.log(u, out=u)
    u -= F32(cfg.nlos_log_bias)
    u *= F32(1.0 / cfg.nlos_log_std)
    np.square(u, out=u)
    u *= F32(-0.5)
    np.subtract(F32(1.0), p, out=t)
    np.maximum(t, F32(1e-6), out=t)
    np.log(t, out=t)
    u += t
    u -= F32(math.log(cfg.nlos_log_std))
    np.log(np.broadcast_to(dr, u.shape), out=t)         # Jacobian 1/dr of the log-normal
    u -= t
    np.logaddexp(out, u, out=out)  # both branches omit the same -log(2 pi)/2


def _mixture_learned(
    q: NLOSRange, de: NDArray[np.float32], dr: NDArray[Any], var: NDArray[Any],
    out: NDArray[np.float32], p: NDArray[np.float32], t: NDArray[np.float32],
    u: NDArray[np.float32],
) -> None:
    """mix with the learned q: the NLOS branch first (it needs three buffers), then the LOS one.

    NLOS: log(1-p) - z^2/2 - log sigma(de) - log dr, z = (log(dr/de) - mu(de)) / sigma(de),
    mu and log sigma polynomials in log(de) clamped to the fitted range (Horner, in place).
    """
    # NLOS branch in out
    np.maximum(de, F32(0.05), out=t)
    np.log(t, out=t)                                    # log de (floored as the fixed q)
    np.maximum(dr, F32(MIN_RANGE_Q_M), out=out)         # dr broadcast to the pairs' shape
    np.log(out, out=out)
    out -= t                                            # y = log(dr / de)
    np.clip(t, F32(math.log(q.de_min)), F32(math.log(q.de_max)), out=t)   # x, clamped
    _horner_into(q.mu, t, u)                            # mu(x)
    out -= u
    _horner_into(q.log_sigma, t, u)                     # log sigma(x); x no longer needed
    np.negative(u, out=t)
    np.exp(t, out=t)                                    # 1 / sigma: |log sigma| <= 10 (checked at load)
    out *= t                                            # z
    np.square(out, out=out)
    out *= F32(-0.5)
    out -= u
    np.subtract(F32(1.0), p, out=t)
    np.maximum(t, F32(1e-6), out=t)
    np.log(t, out=t)
    out += t
    np.maximum(dr, F32(MIN_RANGE_Q_M), out=t)
    np.log(t, out=t)                                    # Jacobian 1/dr of the log-normal
    out -= t
    # LOS branch in u, as the fixed form
    np.subtract(de, dr, out=u)
    np.abs(u, out=u)
    _los_branch(u, var, p, t)
    np.logaddexp(out, u, out=out)  # both branches omit the same -log(2 pi)/2


def _horner_into(coef: tuple[float, ...], x: NDArray[np.float32], out: NDArray[np.float32]) -> None:
    """``out <- coef[0] + coef[1] x + ...`` in place (coefficients lowest order first)."""
    out.fill(coef[-1])
    for c in coef[-2::-1]:
        out *= x
        out += F32(c)
