"""RSSI likelihood in dBm (``likelihood="db"``): log-distance model, LOS/NLOS mixture, device offset.

    pf = ParticleFilter(aps, likelihood="db", mode="mix", classifier=clf,
                        ref_dbm=-40.0, path_loss_exponent=2.0, db_std=6.0,   # scalars or (M,)
                        device_offset="marginal", offset_std_db=6.0, seed=0)

Per heard AP j and particle n at distance d = max(|x_n - a_j|, db_min_distance_m):

    mu_j(d) = ref_dbm_j - 10 n_j log10(d / 1 m)          (the level at 1 m, the exponent)
    e_jn    = rssi_j - mu_j(d)                           residual, dB
    LOS:    e - b ~ N(0, db_std_j^2)           or Student-t with ``db_dof`` degrees of freedom
    NLOS:   e - b ~ N(-nlos_loss_db, nlos_db_std^2)      (walls only take power away)

Multi-wall term (``wall_loss_db > 0`` on the filters, which need a ``floor_map``): the model
level also loses ``wall_loss_db`` per wall between the AP and the particle (Motley-Keenan,
one loss for every wall: the runtime knows no materials),

    mu_jn = ref_dbm_j - 10 n_j log10(d) - wall_loss_db * count(j, cell(x_n))

with ``count`` read from a per-AP raster built once from the floor map and the AP positions
(runtime/wallcount.py: walls crossed by the segment from the cell's centre to the AP, capped
at ``max_walls``; FastSLAM builds it from its prior AP positions). The LOS/NLOS branches stay
on top, for what the count does not explain (the walls' real losses differ, furniture, people);
the classifier is unchanged (its dr is per AP, not per pair). ``wall_loss_db = 0`` (default)
builds no raster and leaves every number as it was, bit for bit.

``b`` is the scan's device offset (phones read several dB apart, and an uncalibrated
``ref_dbm`` is the same thing seen from the AP side). Modes:

    nc   LOS only
    hc   pairs the classifier calls NLOS (p_LOS < 0.5) are dropped (they give exactly 0)
    sc, mix   log(p N_LOS + (1 - p) N_NLOS): sc is mix here (the paper's sc mixes ranges)

The classifier still decides from (de, dr): de the particle-AP distance, dr the same
model inverted at the reading corrected by the scan's offset estimate,
``dr_j = 10 ** ((ref_dbm_j - (rssi_j - b_scan)) / (10 n_j))``. ``b_scan`` is one number per
scan (the weighted mean over particles of each particle's LOS-only offset estimate): a
per-pair dr would double the classifier's cost (its LUT resolves dr once per AP).

Device offset (``device_offset="marginal"``, prior b ~ N(0, offset_std_db^2)): per particle,
b_n is the precision-weighted least-squares offset (each pair weighted by its expected
precision: 1 / var for LOS, p / var + (1 - p) / var_nlos in sc/mix, where an NLOS pair
says ``e + nlos_loss_db``), and the scan's log-likelihood is the Laplace form

    sum_j ll_j(e_jn - b_n) - b_n^2 / (2 tau^2) - log(1 + tau^2 sum_j w_j) / 2

which is the exact marginal over b for the Gaussian LOS model (nc and hc, where w_j is
1 / var for the pairs kept); for the mixture and Student-t it is the Laplace
approximation at the weighted estimate (measured against quadrature in
tests/test_runtime_db.py). Chosen over a quadrature of the offset (every pair evaluated
at several offsets: several times the cost) and over the profile maximum alone (no
Occam factor: it would favour particles whose pairs are few or uncertain).
``device_offset="none"``: b = 0.

The Gaussian's normalising constant cancels between particles in the PF's nc/hc (one
constant per AP), so they use the bare kernel, as the range modes do; FastSLAM passes the
innovation variance S per pair and gets ``-log(S / var) / 2`` as well; mix carries both
branches' ``-log(std)``. The mixture is summed exactly, in a form that needs one exp and
one log per pair: ``m + log(q + (1 - q) exp(-|a - b|))``, m the larger branch and q its
weight (p floored to [1e-6, 1 - 1e-6]), finite whatever the branches. For a Student-t with
1 to 5 degrees of freedom (``ROOT_POWER_DOFS``; the replay's 4) the two branches' logs and
that exp fold into one power of the branches' ratio, ``-h log A + log(p + (1 - p) c (A/B)^h)``
with ``h = (dof + 1) / 2`` a whole or half power (multiplies and one sqrt): two logs per pair
instead of four, the same value to float32 rounding (``_student_mixture``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from deeplocnet.runtime.wallcount import WallCounts

F32 = np.float32
LIKELIHOODS = ("range", "db")              # declared once: the filters' checks read them
DEVICE_OFFSETS = ("marginal", "none")
MIN_DB_VARIANCE = 1e-2                     # (0.1 dB)^2: keeps e^2 / var finite in float32
P_FLOOR = 1e-6                             # p_LOS kept in [1e-6, 1 - 1e-6] in the mixture
LN10 = math.log(10.0)
# Student-t degrees of freedom whose mixture takes the two-log form (_student_mixture): the
# density's power (dof + 1) / 2 is then a whole or half power, a few multiplies and one sqrt
ROOT_POWER_DOFS = (1.0, 2.0, 3.0, 4.0, 5.0)
MAX_NLOS_RATIO = 1e30                      # the two-log form's cap on the NLOS-to-LOS density ratio
# ... whose two logs are one, log(t / A^h), when every A = 1 + z^2 / (dof var) is at most this
# (A^h <= 1e30 for h <= 3, so t / A^h >= 1e-36 stays a normal float32); a larger A is a
# residual of over 10^5 Student-t scales, and the call takes the two logs
MAX_ONE_LOG_A = 1e10


@dataclass(frozen=True)
class DbModel:
    """The dB model's constants, per AP in float32 (``(M,)``), built once by the filter."""

    ref_dbm: NDArray[np.float32]
    c10n: NDArray[np.float32]              # 10 n_j
    cn: NDArray[np.float32]                # 10 n_j / ln 10: the model in natural logs
    var: NDArray[np.float32]               # db_std_j^2, floored
    dof: float | None                      # Student-t degrees of freedom; None = Gaussian
    nlos_loss_db: float
    nlos_var: float                        # nlos_db_std^2, floored
    offset_var: float | None               # tau^2; None = no device offset
    min_distance_m: float
    walls: WallCounts | None = None        # the multi-wall term's counts (None: off)
    wall_loss_db: float = 0.0              # dB per wall counted
    # every AP's var (cn) the same float32 value (a scalar db_std, path_loss_exponent): the
    # per-AP columns are then multiplied as one scalar, the same products, without numpy's
    # buffered (k, 1) broadcast (about 2x a scalar operand at 3000 particles)
    var_uniform: bool = False
    cn_uniform: bool = False

    @classmethod
    def build(cls, *, ref_dbm: NDArray[np.float64], path_loss_exponent: NDArray[np.float64],
              db_std: NDArray[np.float64], db_dof: float | None, nlos_loss_db: float,
              nlos_db_std: float, device_offset: str, offset_std_db: float,
              min_distance_m: float) -> DbModel:
        cn = (10.0 / LN10 * path_loss_exponent).astype(F32)
        var = np.maximum(db_std**2, MIN_DB_VARIANCE).astype(F32)
        return cls(
            ref_dbm=ref_dbm.astype(F32), c10n=(10.0 * path_loss_exponent).astype(F32),
            cn=cn, var=var, dof=db_dof,
            nlos_loss_db=float(nlos_loss_db), nlos_var=max(float(nlos_db_std) ** 2, MIN_DB_VARIANCE),
            offset_var=(float(offset_std_db) ** 2 if device_offset == "marginal" else None),
            min_distance_m=float(min_distance_m),
            var_uniform=bool(np.all(var == var[0])), cn_uniform=bool(np.all(cn == cn[0])),
        )

    @property
    def nbytes(self) -> int:
        return int(self.ref_dbm.nbytes + self.c10n.nbytes + self.cn.nbytes + self.var.nbytes)

    def classifier_range(self, idx: NDArray[np.intp], r: NDArray[np.float64], b_scan: float,
                         ) -> NDArray[np.float32]:
        """``(k, 1)`` dr for the classifier: the model inverted at ``r - b_scan`` (metres)."""
        expo = (self.ref_dbm[idx].astype(np.float64) - (r - b_scan)) / self.c10n[idx]
        dr = np.power(10.0, np.minimum(expo, 5.0))            # <= 100 km, as the range path's cap
        return np.maximum(dr, 0.05).astype(F32)[:, None]


def residual(model: DbModel, idx: NDArray[np.intp], r: NDArray[np.float64], de: NDArray[np.float32],
             out: NDArray[np.float32]) -> NDArray[np.float32]:
    """``out = r - mu(de)`` per pair, ``de`` ``(k, N)`` metres, ``r`` ``(k,)`` dBm; with the
    multi-wall term, ``mu`` at the particles of the walls' last ``locate`` (the filter's)."""
    # clip with an upper bound of inf is maximum (NaN stays NaN): numpy 2.4's float32 maximum
    # with a scalar runs ~4x slower than clip here (no SIMD loop for a scalar operand)
    de.clip(F32(model.min_distance_m), F32(np.inf), out=out)   # the method: np.clip adds 3.6 us
    np.log(out, out=out)                                    # float32 log10 costs 3.4x log here
    out *= model.cn[0] if model.cn_uniform else model.cn[idx][:, None]
    out += (r - model.ref_dbm[idx]).astype(F32)[:, None]    # e = r - ref + 10 n log10 d
    if model.walls is not None:
        model.walls.add_loss(idx, model.wall_loss_db, out)  # + wall_loss_db * count
    return out


def kernel(z: NDArray[np.float32], inv_var: NDArray[Any], dof: float | None,
           out: NDArray[np.float32]) -> NDArray[np.float32]:
    """Bare log-kernel of the residual: Gaussian ``-z^2/(2 var)`` or Student-t
    ``-(dof + 1)/2 log(1 + z^2 / (dof var))`` (no ``-log std``, no constant)."""
    np.square(z, out=out)
    out *= inv_var
    if dof is None:
        out *= F32(-0.5)
    else:
        out *= F32(1.0 / dof)
        out += F32(1.0)
        np.log(out, out=out)                               # log1p is 6x slower in float32 here
        out *= F32(-0.5 * (dof + 1.0))
    return out


def los_offset(e: NDArray[np.float32], inv_var: NDArray[Any], tau2: float,
               num: NDArray[np.float32], den: NDArray[np.float32], tmp: NDArray[np.float32],
               ) -> None:
    """Every pair as LOS: ``num = sum_j e inv_var``, ``den = 1/tau^2 + sum_j inv_var`` (per particle)."""
    if inv_var.shape[1] == 1:       # per-AP precisions: a matrix-vector product (see loglik)
        np.dot(inv_var[:, 0], e, out=num)
        den.fill(F32(1.0 / tau2) + F32(inv_var.sum(dtype=F32)))
    else:
        np.multiply(e, inv_var, out=tmp)
        np.add.reduce(tmp, axis=0, out=num)
        np.add.reduce(inv_var, axis=0, out=den)
        den += F32(1.0 / tau2)


def loglik(model: DbModel, mode: str, e: NDArray[np.float32], p: NDArray[np.float32],
           inv_var: NDArray[Any], inv_varn: NDArray[Any], var_ref: NDArray[Any] | None,
           out: NDArray[np.float32], t: NDArray[np.float32], u: NDArray[np.float32],
           nwork: NDArray[np.float32], ll: NDArray[np.float32], uniform: bool = False) -> None:
    """The scan's log-likelihood per particle into ``ll`` ``(N,)`` (float32).

    ``e`` ``(k, N)``: residuals, turned into the offset-corrected residuals ``z`` (the
    innovation FastSLAM's EKF needs). ``p``: p_LOS (hc/sc/mix), clipped in place to
    [1e-6, 1 - 1e-6] in sc/mix. After the call ``t`` holds the kept-pair mask (1/0) for
    nc/hc (the EKF update's). ``inv_var`` and ``inv_varn`` (LOS and NLOS precisions)
    broadcast against ``e``: ``(k, 1)`` in the PF, ``(k, N)`` in FastSLAM, which passes
    ``var_ref`` ``(k, 1)`` (nc/hc then add ``-log(var / var_ref) / 2``). ``nwork``:
    ``(3, N)`` float32 scratch. ``uniform``: the caller's ``(k, 1)`` ``inv_var`` holds one value
    in every row, and so does ``inv_varn`` (the PF with ``model.var_uniform``): the same numbers,
    computed with scalar operands.
    """
    tau2 = model.offset_var
    num, den, b = nwork[0], nwork[1], nwork[2]
    # the PF's per-AP (k, 1) precisions turn the offset's sums over APs into matrix-vector
    # products (BLAS): ~6x faster than the broadcast passes and axis-0 reductions they replace.
    # OpenBLAS 0.3.31 gives the same bits at 1 and 2 threads up to 45 x 10,000 pairs, not at
    # 200 x 50,000 (it splits the sums there): huge filters then vary with the thread count
    per_ap = inv_var.shape[1] == 1 and inv_varn.shape[1] == 1
    if mode == "hc":
        np.greater_equal(p, F32(0.5), out=t)                # 1 where LOS, 0 dropped
    elif mode != "nc":
        p.clip(F32(P_FLOOR), F32(1.0 - P_FLOOR), out=p)
    if tau2 is not None:
        if mode == "nc":
            los_offset(e, inv_var, tau2, num, den, u)
        elif mode == "hc" and per_ap:                       # kept precision t / var
            np.dot(inv_var[:, 0], t, out=den)
            den += F32(1.0 / tau2)
            np.multiply(t, e, out=u)
            np.dot(inv_var[:, 0], u, out=num)
        elif mode == "hc":
            np.multiply(t, inv_var, out=u)                  # kept precision
            np.add.reduce(u, axis=0, out=den)
            den += F32(1.0 / tau2)
            u *= e
            np.add.reduce(u, axis=0, out=num)
        elif per_ap:
            _expected_offset_sums(model.nlos_loss_db, tau2, e, p, inv_var[:, 0], inv_varn[:, 0],
                                  num, den, b, t)
        else:                                               # expected precision; NLOS says e + L
            np.subtract(inv_var, inv_varn, out=t)
            t *= p
            t += inv_varn                                   # w = p/var + (1-p)/varn
            np.add.reduce(t, axis=0, out=den)
            den += F32(1.0 / tau2)
            t *= e
            np.subtract(F32(1.0), p, out=u)
            u *= inv_varn
            u *= F32(model.nlos_loss_db)
            t += u                                          # w e + (1-p) L / varn
            np.add.reduce(t, axis=0, out=num)
        np.divide(num, den, out=b)
        e -= b                                              # z = e - b
    rest = 0.0
    if mode in ("nc", "hc"):
        kernel(e, inv_var, model.dof, out)
        if var_ref is not None:                             # -log(var / var_ref)/2 = log(inv_var var_ref)/2
            np.multiply(inv_var, var_ref, out=u)
            np.log(u, out=u)
            u *= F32(0.5)
            out += u
        if mode == "hc":
            out *= t
        else:
            t.fill(1.0)
    else:   # the per-AP -log std of the Student-t mixture comes back as one number per scan
        rest = _mixture(model, e, p, inv_var, inv_varn, out, t, u, fold=per_ap,
                        uniform=uniform and per_ap)
    np.add.reduce(out, axis=0, out=ll)
    if rest:
        ll += F32(rest)
    if tau2 is not None:                                    # -b^2/(2 tau^2) - log(tau^2 den)/2
        den *= F32(tau2)
        np.log(den, out=den)
        den *= F32(-0.5)
        ll += den
        np.square(b, out=num)
        num *= F32(-0.5 / tau2)
        ll += num


def _expected_offset_sums(nlos_loss_db: float, tau2: float, e: NDArray[np.float32],
                          p: NDArray[np.float32], iv: NDArray[np.float32], ivn: NDArray[np.float32],
                          num: NDArray[np.float32], den: NDArray[np.float32], tmp: NDArray[np.float32],
                          pe: NDArray[np.float32]) -> None:
    """sc/mix with per-AP precisions ``iv``, ``ivn`` (``(k,)``): with ``w = p iv + (1 - p) ivn``,
    ``den = 1/tau^2 + sum_j w`` and ``num = sum_j w e + (1 - p) ivn L``, expanded into products
    of ``p``, ``p e`` and ``e`` with per-AP vectors. ``tmp`` (N,) and ``pe`` (k, N): scratch."""
    d = iv - ivn
    ivn_l = ivn * F32(nlos_loss_db)
    np.dot(d, p, out=den)
    den += F32(1.0 / tau2) + ivn.sum(dtype=F32)
    np.multiply(p, e, out=pe)
    np.dot(d, pe, out=num)                                  # sum p (iv - ivn) e
    np.dot(ivn, e, out=tmp)
    num += tmp                                              # + sum ivn e
    np.dot(ivn_l, p, out=tmp)
    num -= tmp                                              # - sum p ivn L
    num += ivn_l.sum(dtype=F32)                             # + sum ivn L


def _add_half_log(x: NDArray[np.float32], inv_var: NDArray[Any], tmp: NDArray[np.float32]) -> None:
    """``x += log(inv_var) / 2`` (the density's ``-log std``); a per-AP column costs k logs."""
    if inv_var.shape == x.shape:
        np.log(inv_var, out=tmp)
        tmp *= F32(0.5)
        x += tmp
    else:
        x += (F32(0.5) * np.log(inv_var)).astype(F32)


def _mixture(model: DbModel, z: NDArray[np.float32], p: NDArray[np.float32], inv_var: NDArray[Any],
             inv_varn: NDArray[Any], out: NDArray[np.float32], t: NDArray[np.float32],
             u: NDArray[np.float32], fold: bool = False, uniform: bool = False) -> float:
    """``out = log(p N(z; 0, var) + (1-p) N(z + L; 0, varn))`` per pair, exactly (``z``, ``p`` kept).

    ``fold`` (per-AP ``(k, 1)`` precisions): the Student-t form may leave out its last term,
    the per-AP ``-log std``, and return its sum over the APs (the same for every particle),
    for the caller to add to the sum over the APs; otherwise, and what it returns, 0.
    ``uniform``: per-AP precisions with one value each (see :func:`loglik`)."""
    if model.dof is not None and model.dof in ROOT_POWER_DOFS:
        return _student_mixture(model.dof, model.nlos_loss_db, z, p, inv_var, inv_varn, out, t, u,
                                fold, uniform)
    kernel(z, inv_var, model.dof, out)
    _add_half_log(out, inv_var, u)                          # a = LOS log-density (no 2 pi)
    np.add(z, F32(model.nlos_loss_db), out=t)
    kernel(t, inv_varn, model.dof, t)
    _add_half_log(t, inv_varn, u)                           # b = NLOS log-density
    # log(p e^a + (1-p) e^b) = m + log(q + (1-q) e^{-|a-b|}), m = max(a, b), q = the weight of m
    np.subtract(t, out, out=u)                              # b - a
    np.maximum(out, t, out=out)                             # m
    np.greater(u, F32(0.0), out=t)                          # s = 1 where NLOS is the larger branch
    t -= p
    np.abs(t, out=t)                                        # q = |s - p|: p or 1 - p
    np.abs(u, out=u)
    np.negative(u, out=u)
    np.exp(u, out=u)                                        # x = e^{-|a-b|} in (0, 1]
    np.subtract(F32(1.0), u, out=u)                         # 1 - x
    t *= u
    t -= u
    t += F32(1.0)                                           # q (1 - x) + x = q + (1 - q) x
    np.log(t, out=t)                                        # >= log(1e-6): finite
    out += t
    return 0.0


def _student_mixture(dof: float, nlos_loss_db: float, z: NDArray[np.float32], p: NDArray[np.float32],
                     inv_var: NDArray[Any], inv_varn: NDArray[Any], out: NDArray[np.float32],
                     t: NDArray[np.float32], u: NDArray[np.float32], fold: bool = False,
                     uniform: bool = False) -> float:
    """The Student-t mixture with two logs instead of four (``dof`` in ROOT_POWER_DOFS).

    With ``A = 1 + z^2 / (dof var)``, ``B = 1 + (z + L)^2 / (dof varn)``, ``h = (dof + 1) / 2``:

        log(p A^-h / std + (1 - p) B^-h / std_n)
            = -h log A - log std + log(p + (1 - p) (std / std_n) (A / B)^h)

    The NLOS-to-LOS ratio ``(std / std_n) (A / B)^h`` is capped at MAX_NLOS_RATIO (1e30, a
    float32 overflow becomes the cap; for ``std <= std_n`` only a residual of over 10^5 LOS
    standard deviations gets there), and a vanishing one leaves ``log p``. When every ``A`` of
    the call is at most MAX_ONE_LOG_A (any residual under 10^5 scales), ``-h log A + log t`` is
    taken as ``log(t / A^h)``, ``A^h`` by the same root powers: one log per pair (with the
    PF's per-AP precisions as ``log(p / A^h + (1 - p) / (kappa B)^h)``, the same sum with no
    ratio to cap, ``kappa = c^(-2/e)``). Agrees
    with the four-log form to ~2e-6 per pair (tests/test_runtime_db_mixture.py).
    """
    e = int(dof) + 1                                   # the power is e / 2
    per_ap = inv_var.shape != z.shape                  # (k, 1) precisions: fold the constants
    kappa: Any
    ka: Any
    kb: Any
    if per_ap:   # c R^h = (A / (kappa B))^h with kappa = c^(-2/e): kappa goes into B's terms
        kappa = np.power(inv_varn / inv_var, -1.0 / e).astype(F32)
        ka = (inv_var * F32(1.0 / dof)).astype(F32)
        kb = (inv_varn * kappa * F32(1.0 / dof)).astype(F32)
        if uniform:                 # one value down each column: the same products, scalar operands
            kappa, ka, kb = kappa[0, 0], ka[0, 0], kb[0, 0]
    np.square(z, out=out)
    if per_ap:
        out *= ka
    else:
        out *= inv_var
        out *= F32(1.0 / dof)
    out += F32(1.0)                                    # A
    np.add(z, F32(nlos_loss_db), out=t)
    np.square(t, out=t)
    if per_ap:
        t *= kb
        t += kappa                                     # kappa B
    else:
        t *= inv_varn
        t *= F32(1.0 / dof)
        t += F32(1.0)                                  # B
    one_log = float(np.maximum.reduce(out, axis=None)) <= MAX_ONE_LOG_A   # every A (NaN: False)
    if per_ap and one_log:
        # the same sum as p / A^h + (1 - p) / (kappa B)^h ((kappa B)^h = B^h / c): one log, no
        # ratio to cap; p / A^h >= 1e-6 / 1e30 is a normal float32, an overflowing (kappa B)^h
        # leaves p / A^h (its term is then below 1e-38)
        _root_power(out, e, u)                         # A^h
        _root_power(t, e, u)                           # (kappa B)^h
        np.divide(p, out, out=u)
        np.subtract(F32(1.0), p, out=out)
        out /= t
        out += u
        np.log(out, out=out)
    else:
        np.divide(out, t, out=t)                       # R = A / B (per AP: A / (kappa B))
        _root_power(t, e, u)                           # R^(e/2)
        if not per_ap:                                 # c = std / std_n = sqrt(inv_varn / inv_var)
            np.divide(inv_varn, inv_var, out=u)
            np.sqrt(u, out=u)
            t *= u
        # an overflow (inf) becomes the cap; t >= 0, so clip is minimum (faster: see residual)
        t.clip(F32(0.0), F32(MAX_NLOS_RATIO), out=t)
        np.subtract(F32(1.0), p, out=u)
        t *= u
        t += p                                         # in [1e-6, 1e30]
        if one_log:                                    # -h log A + log t = log(t / A^h)
            _root_power(out, e, u)                     # A^h <= 1e30: t / A^h >= 1e-36, normal
            np.divide(t, out, out=out)
            np.log(out, out=out)
        else:                                          # a huge residual (or NaN): two logs
            np.log(t, out=t)                           # >= log(1e-6): finite
            np.log(out, out=out)
            out *= F32(-0.5 * e)
            out += t
    if fold and per_ap:                                # -log std: sum_j log(inv_var_j) / 2,
        return float(0.5 * np.log(inv_var.astype(np.float64)).sum())   # added once per particle
    _add_half_log(out, inv_var, u)                     # -log std
    return 0.0


def _root_power(t: NDArray[np.float32], e: int, u: NDArray[np.float32]) -> None:
    """``t <- t ** (e / 2)`` in place for a whole ``e >= 2``: powers of ``sqrt(t)`` (``u``), left to right."""
    np.sqrt(t, out=u)                                  # b; t is b^2
    bits = bin(e)[2:]
    if bits[1] == "1":
        t *= u                                         # b^3
    for bit in bits[2:]:
        t *= t
        if bit == "1":
            t *= u
