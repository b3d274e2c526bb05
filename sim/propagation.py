"""RSSI (dBm) and exact LOS labels for many receivers x many APs, vectorised.

    prop = Propagator(lay, PropagationParams(shadowing_sigma_db=4.0))
    field = prop.shadowing_field(rng)          # one per trial: spatially correlated, per AP
    rssi, los = prop.scan(rx, rng, shadowing=field)   # rx (N, 3) m -> (N, K) dBm (NaN = not heard), bool
    links = prop.links(rx)                     # the deterministic part: distance, walls, floors, mean RSSI

    rssi, los = simulate_rssi(lay, rx, rng=rng)      # one-off call (builds a Propagator)

The model (multi-wall, COST 231 / Motley-Keenan form), per receiver i and AP k:

    RSSI = P_tx - PL0 - 10 n log10(d / d0)           log-distance; n = 2, PL0 = FSPL(d0) is free space
           - sum of the losses of the walls the ray crosses (``materials``: COST 231 / ITU-R P.2040)
           - L_f n_f^((n_f + 2)/(n_f + 1) - b)      floors crossed (COST 231: L_f = 18.3 dB, b = 0.46)
           + sigma X                                 log-normal shadowing, X ~ N(0, 1)
           + 10 log10(mean of M fading powers)       Rician (K factor) if LOS, Rayleigh if NLOS
    then rounded to whole dBm (phones report integers) and NaN below the sensitivity floor.

Shadowing is spatially correlated with Gudmundson's exponential autocorrelation
``rho(dx) = exp(-|dx| / d_corr)``: ``ShadowingField`` is a stationary random
field per AP (random Fourier features of that kernel; fixed for a trial,
sampled anywhere, the same value when a place is revisited) and
``Ar1Shadowing`` is Gudmundson's AR(1) recursion along a path. Without one,
each call draws independent shadowing. Defaults: sigma 3 dB for LOS links
and 4 dB for NLOS links (the wall losses are explicit, so this is the residual
spread; WINNER II A1 indoor office gives 3 dB LOS and 4 dB room-to-corridor
NLOS, 3GPP InH 3 / 8 dB; indoor spreads are 3-8 dB),
d_corr 4 m (WINNER II A1: 3 m LOS, 4 m NLOS), K = 6 dB (3GPP InH LOS ~7 dB),
M = 4 fading samples averaged per scan, sensitivity -95 dBm.

Every draw comes from the ``np.random.Generator`` passed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deeplocnet.runtime.ranging import free_space_loss_db
from deeplocnet.sim import materials as mat
from deeplocnet.sim.layout import Layout

__all__ = [
    "PropagationParams", "Propagator", "Links", "ShadowingField", "Ar1Shadowing",
    "simulate_rssi", "fading_gain_db",
]


@dataclass(frozen=True)
class PropagationParams:
    """Every knob of the radio model (units in the names). See the module docstring."""

    path_loss_exponent: float = 2.0          # n; 2 = free space, plus explicit walls (multi-wall)
    reference_distance_m: float = 1.0        # d0
    reference_loss_db: float | None = None   # PL0 at d0; None = free-space loss at each AP's frequency
    tx_power_dbm: float | None = None        # None = each AP's PtdBm from the .ini
    min_distance_m: float = 0.1              # distances are clamped up to this (near field)
    wall_loss_scale: float = 1.0             # multiplies every wall loss (sensitivity studies)
    floor_loss_db: float = mat.COST231_FLOOR_LOSS_DB   # L_f per floor plate
    floor_loss_b: float = mat.COST231_FLOOR_B
    shadowing_sigma_db: float = 3.0          # log-normal spread of LOS links (and NLOS when None below)
    shadowing_sigma_nlos_db: float | None = 4.0   # NLOS links; None = shadowing_sigma_db
    decorrelation_distance_m: float = 4.0    # Gudmundson d_corr, correlation 1/e at this distance
    shadowing_features: int = 64             # random Fourier features per AP in ShadowingField
    fading: bool = True                      # small-scale fading on/off
    rician_k_db: float = 6.0                 # LOS Rician K factor; NLOS is Rayleigh (K = 0)
    scan_samples: int = 4                    # fading samples averaged (in power) per scan
    quantize: bool = True                    # round to whole dBm
    sensitivity_dbm: float = -95.0           # weaker readings are not heard (NaN)

    def __post_init__(self) -> None:
        positive = ("path_loss_exponent", "reference_distance_m", "min_distance_m",
                    "decorrelation_distance_m")
        for name in positive:
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} == {v!r}, must be > 0")
        for name in ("wall_loss_scale", "floor_loss_db", "shadowing_sigma_db"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} == {v!r}, must be >= 0")
        s = self.shadowing_sigma_nlos_db
        if s is not None and not (math.isfinite(s) and s >= 0):
            raise ValueError(f"shadowing_sigma_nlos_db == {s!r}, must be >= 0 or None")
        for name in ("shadowing_features", "scan_samples"):
            v = getattr(self, name)
            if not (isinstance(v, int) and not isinstance(v, bool) and v >= 1):
                raise ValueError(f"{name} == {v!r}, must be an integer >= 1")
        for name in ("rician_k_db", "sensitivity_dbm", "floor_loss_b"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name} == {getattr(self, name)!r}, must be finite")
        for name in ("tx_power_dbm", "reference_loss_db"):
            v = getattr(self, name)
            if v is not None and not math.isfinite(v):
                raise ValueError(f"{name} == {v!r}, must be finite or None")

    def replace(self, **changes: object) -> PropagationParams:
        """A copy with ``changes`` (validated); unknown names raise ``ValueError``."""
        names = {f.name for f in fields(self)}
        bad = sorted(set(changes) - names)
        if bad:
            raise ValueError(f"unknown propagation parameter(s) {', '.join(bad)}")
        return PropagationParams(**{**{n: getattr(self, n) for n in names}, **changes})  # type: ignore[arg-type]


class Shadowing(Protocol):
    def __call__(self, rx: NDArray[np.float64]) -> NDArray[np.float64]: ...


class ShadowingField:
    """Unit-variance Gaussian field per AP with correlation ``exp(-|dx| / d_corr)``.

    ``field(rx)`` -> (N, K). Random Fourier features: the spectral density of
    the exponential kernel in 3D is a multivariate Cauchy (Student t, 1 dof)
    with scale 1/d_corr, so ``omega = g / (d_corr |u|)`` with g ~ N(0, I3),
    u ~ N(0, 1); ``sqrt(2/M) sum cos(omega . x + phi)`` has variance exactly 1
    and, for M of a few dozen, a near-Gaussian marginal.
    """

    def __init__(
        self, n_aps: int, rng: np.random.Generator, *, decorrelation_distance_m: float = 4.0,
        n_features: int = 64,
    ) -> None:
        if not decorrelation_distance_m > 0:
            raise ValueError(f"decorrelation_distance_m == {decorrelation_distance_m!r}, must be > 0")
        if n_features < 1 or n_aps < 0:
            raise ValueError(f"n_features == {n_features!r}, n_aps == {n_aps!r}: must be >= 1, >= 0")
        g = rng.standard_normal((n_aps, n_features, 3))
        u = np.abs(rng.standard_normal((n_aps, n_features, 1)))
        self.omega = g / (decorrelation_distance_m * np.maximum(u, 1e-12))  # rad/m, (K, M, 3)
        self.phase = rng.uniform(0.0, 2.0 * np.pi, (n_aps, n_features))
        self.scale = math.sqrt(2.0 / n_features)

    def __call__(self, rx: NDArray[np.float64]) -> NDArray[np.float64]:
        x = np.asarray(rx, dtype=np.float64).reshape(-1, 3)
        arg = np.einsum("nd,kmd->nkm", x, self.omega) + self.phase
        out: NDArray[np.float64] = self.scale * np.cos(arg).sum(axis=-1)
        return out


class Ar1Shadowing:
    """Gudmundson's AR(1) along a path: ``s_t = rho s_{t-1} + sqrt(1 - rho^2) e_t``.

    ``rho = exp(-|x_t - x_{t-1}| / d_corr)``. Rows of each call are successive
    positions; the state carries over between calls. Unit variance, (N, K).
    """

    def __init__(self, n_aps: int, rng: np.random.Generator, *,
                 decorrelation_distance_m: float = 4.0) -> None:
        if not decorrelation_distance_m > 0:
            raise ValueError(f"decorrelation_distance_m == {decorrelation_distance_m!r}, must be > 0")
        self.rng = rng
        self.d_corr = float(decorrelation_distance_m)
        self.state: NDArray[np.float64] | None = None
        self.last: NDArray[np.float64] | None = None
        self.n_aps = n_aps

    def __call__(self, rx: NDArray[np.float64]) -> NDArray[np.float64]:
        x = np.asarray(rx, dtype=np.float64).reshape(-1, 3)
        out = np.empty((x.shape[0], self.n_aps))
        for i, p in enumerate(x):
            e = self.rng.standard_normal(self.n_aps)
            if self.state is None or self.last is None:
                self.state = e
            else:
                rho = math.exp(-float(np.linalg.norm(p - self.last)) / self.d_corr)
                self.state = rho * self.state + math.sqrt(1.0 - rho * rho) * e
            self.last = p
            out[i] = self.state
        return out


def fading_gain_db(
    los: NDArray[np.bool_], rng: np.random.Generator, *, k_db: float, samples: int
) -> NDArray[np.float64]:
    """10 log10 of the mean of ``samples`` fading powers (unit mean): Rician K if LOS, else Rayleigh.

    The mean of M Rician powers is a scaled noncentral chi-square:
    ``chi2'(2M, 2MK) / (2M (K + 1))`` (K = 0: Rayleigh, a Gamma(M, 1/M)).
    """
    k = np.where(los, 10.0 ** (k_db / 10.0), 0.0)
    m = float(samples)
    p = rng.noncentral_chisquare(2.0 * m, 2.0 * m * k) / (2.0 * m * (k + 1.0))
    out: NDArray[np.float64] = 10.0 * np.log10(np.maximum(p, 1e-12))
    return out


@dataclass
class Links:
    """The deterministic part of every receiver x AP link, all (N, K)."""

    distance_m: NDArray[np.float64]
    n_walls: NDArray[np.int64]
    n_floors: NDArray[np.int64]
    wall_loss_db: NDArray[np.float64]
    los: NDArray[np.bool_]
    mean_rssi_dbm: NDArray[np.float64]   # before shadowing, fading, quantisation and the floor


class Propagator:
    """A layout's radio model, with per-AP geometry and losses precomputed for fast scans."""

    def __init__(self, layout: Layout, params: PropagationParams | None = None) -> None:
        self.layout = layout
        self.params = params if params is not None else PropagationParams()
        p = self.params
        blk = layout.blocks
        self.ap = layout.ap_pos.astype(np.float64)
        k = self.ap.shape[0]
        xy, self.seg_z = layout.seg_xy[blk], layout.seg_z[blk]
        ax, ay = xy[:, 0, 0], xy[:, 0, 1]
        self.sx, self.sy = xy[:, 1, 0] - ax, xy[:, 1, 1] - ay                  # (W,)
        # Rays run from the AP (t = 0) to the receiver (t = 1): AP-dependent terms once.
        self.dx = ax[None, :] - self.ap[:, 0:1]                                # (K, W)
        self.dy = ay[None, :] - self.ap[:, 1:2]
        self.t_num = self.dx * self.sy - self.dy * self.sx
        self.loss_kw = layout.wall_loss_db(layout.ap_freq_mhz)[:, blk] * p.wall_loss_scale if k \
            else np.zeros((0, int(blk.sum())))
        self.tx = (np.full(k, p.tx_power_dbm) if p.tx_power_dbm is not None
                   else layout.ap_tx_dbm.astype(np.float64))
        self.pl0 = (np.full(k, p.reference_loss_db) if p.reference_loss_db is not None
                    else free_space_loss_db(p.reference_distance_m, layout.ap_freq_mhz))
        self.plates = layout.floor_plates
        self.sigma_los = p.shadowing_sigma_db
        self.sigma_nlos = (p.shadowing_sigma_nlos_db if p.shadowing_sigma_nlos_db is not None
                           else p.shadowing_sigma_db)

    @property
    def n_aps(self) -> int:
        return int(self.ap.shape[0])

    def _hits(self, rx: NDArray[np.float64]) -> NDArray[np.bool_]:
        """(N, K, W) blocking-wall crossings, AP -> receiver (the kernel of ``geometry``).

        Temporaries are reused in place (this is the hot loop of dataset
        generation), and the height test is skipped for AP-wall pairs whose
        wall spans every height the ray can have.
        """
        r = rx[:, None, :] - self.ap[None, :, :]                               # (N, K, 3)
        rxx, ryy = r[..., 0:1], r[..., 1:2]
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = rxx * self.sy
            tmp = ryy * self.sx
            inv -= tmp
            np.divide(1.0, inv, out=inv)                 # 1 / cross(r, s); inf when parallel
            t = self.t_num * inv                         # along the ray (0 at the AP)
            u = np.multiply(self.dx, ryy, out=tmp)       # along the wall
            u -= self.dy * rxx
            u *= inv
            hit = t > 1e-9
            hit &= t < 1.0 - 1e-9
            hit &= u >= 0.0
            hit &= u <= 1.0
            zr = rx[:, 2]
            lo = np.minimum(self.ap[:, 2], zr.min())[:, None]                     # (K, 1)
            hi = np.maximum(self.ap[:, 2], zr.max())[:, None]
            need_z = (self.seg_z[:, 0] > lo) | (self.seg_z[:, 1] < hi)            # (K, W)
            if need_z.any():
                z = t
                z *= r[..., 2:3]
                z += self.ap[None, :, 2:3]
                ok = (z >= self.seg_z[:, 0]) & (z <= self.seg_z[:, 1])
                hit &= ok | ~need_z
        out: NDArray[np.bool_] = hit
        return out

    def links(self, rx: ArrayLike) -> Links:
        """Distances, walls, floors, LOS and mean RSSI for rx (N, 3) x every AP."""
        x = np.asarray(rx, dtype=np.float64).reshape(-1, 3)
        p = self.params
        n, k = x.shape[0], self.n_aps
        n_walls = np.zeros((n, k), dtype=np.int64)
        wall_loss = np.zeros((n, k))
        w = self.sx.shape[0]
        if w and k:
            step = max(1, (1 << 21) // (k * w))
            for i in range(0, n, step):
                h = self._hits(x[i:i + step])
                n_walls[i:i + step] = h.sum(axis=-1)
                wall_loss[i:i + step] = np.einsum("nkw,kw->nk", h, self.loss_kw)
        diff = x[:, None, :] - self.ap[None, :, :]
        d = np.sqrt(np.einsum("nkd,nkd->nk", diff, diff))
        lo = np.minimum(x[:, None, 2], self.ap[None, :, 2])
        hi = np.maximum(x[:, None, 2], self.ap[None, :, 2])
        n_floors = np.zeros((n, k), dtype=np.int64)
        for z0, z1 in self.plates:
            n_floors += (lo < z1) & (hi > z0)
        floor = (mat.floor_loss_db(n_floors, per_floor_db=p.floor_loss_db, b=p.floor_loss_b)
                 if len(self.plates) else 0.0)
        dd = np.maximum(d, p.min_distance_m)
        mean = (self.tx - self.pl0 - 10.0 * p.path_loss_exponent
                * np.log10(dd / p.reference_distance_m) - wall_loss - floor)
        los = (n_walls == 0) & (n_floors == 0)
        return Links(d, n_walls, n_floors, wall_loss, los, mean)

    def shadowing_field(self, rng: np.random.Generator) -> ShadowingField:
        """A fresh per-AP shadowing field (unit variance) for one trial."""
        return ShadowingField(self.n_aps, rng,
                              decorrelation_distance_m=self.params.decorrelation_distance_m,
                              n_features=self.params.shadowing_features)

    def finish(
        self, links: Links, rng: np.random.Generator, unit_shadowing: NDArray[np.float64] | None,
    ) -> NDArray[np.float64]:
        """Add shadowing and fading to ``links``, quantise and apply the sensitivity floor.

        ``unit_shadowing`` (N, K) is a unit-variance draw (a field sampled at the
        receivers); None draws it independently per link.
        """
        p = self.params
        shape = links.mean_rssi_dbm.shape
        s = unit_shadowing if unit_shadowing is not None else rng.standard_normal(shape)
        sigma = np.where(links.los, self.sigma_los, self.sigma_nlos)
        rssi = links.mean_rssi_dbm + sigma * s
        if p.fading:
            rssi = rssi + fading_gain_db(links.los, rng, k_db=p.rician_k_db, samples=p.scan_samples)
        if p.quantize:
            rssi = np.floor(rssi + 0.5)   # round half up: phones report whole dBm
        out: NDArray[np.float64] = np.where(rssi >= p.sensitivity_dbm, rssi, np.nan)
        return out

    def scan(
        self, rx: ArrayLike, rng: np.random.Generator, *, shadowing: Shadowing | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """One scan at each receiver: (RSSI dBm with NaN = not heard, exact LOS), both (N, K)."""
        x = np.asarray(rx, dtype=np.float64).reshape(-1, 3)
        links = self.links(x)
        unit = None if shadowing is None else shadowing(x)
        return self.finish(links, rng, unit), links.los


def simulate_rssi(
    layout: Layout, rx: ArrayLike, *, rng: np.random.Generator,
    params: PropagationParams | None = None, shadowing: Shadowing | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """RSSI (N, K) dBm (NaN = not heard) and exact LOS (N, K) for receivers ``rx`` (N, 3)."""
    return Propagator(layout, params).scan(rx, rng, shadowing=shadowing)
