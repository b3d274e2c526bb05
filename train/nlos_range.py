"""The NLOS range model for ``mix``: a regression of ``log(dr / de)`` on distance, NLOS pairs only.

    model = fit_nlos_range(pairs)                 # NLOSRange (runtime/nlos_range.py)
    ckpt["nlos_range"] = model.to_meta()          # stored with the classifier (docs/FORMATS.md)
    mean_nll(model, de, dr)                       # nats per pair, of y = log(dr / de)

    python -m deeplocnet.train.nlos_range fit --data all.npz --json [--plot band.png]
    python -m deeplocnet.train.nlos_range crossval --data all.npz --folds 4 --json
    python -m deeplocnet.export.stamp --data all.npz FILE.npz ...   # add to existing files (export/)
    python -m deeplocnet.train.nlos_range attach --data all.npz --checkpoint in.pt --out out.pt

This is the useful form of the paper's promised "ranging bias regression" (NOTES
erratum 8): predicting ``dr - de`` from ``(de, dr)`` is trivial, but ``mix`` needs
the *distribution* of an NLOS reading's range given the true distance,
``q(dr | de, NLOS)``. We model it as heteroscedastic log-normal,

    y = log(dr / de) ~ N(mu(de), sigma(de)^2),   mu, log sigma polynomials in x = log de,

fitted by maximum likelihood (the Gaussian negative log-likelihood, mean over pairs)
with full-batch L-BFGS in float64 torch, from a least-squares start.

Why this form and not a network: the runtime evaluates q for every particle-AP
pair at every scan, in place in float32 work buffers. A polynomial of degree 2
is five in-place passes (Horner) per coefficient set and needs no buffer of its
own; a network would need activations per pair. The data do not ask for more:
binned by distance, the mean of y moves by about 0.4 over 1-15 m and its std by
about 0.6 (high near the AP, where a wall next to it adds its loss to a small
distance, and narrower far out), which a quadratic in log de follows; the spread
*between buildings* at one distance (per-layout means 0.6 to 3.5 in the shipped
data) is far larger and no function of distance can model it (docs/MODEL.md).
``log de`` because wall loss is multiplicative in distance and the pairs span
0.3-15 m. Degree 2 is the default: on layouts left out (``crossval --degrees
0,1,2,3``, docs/MODEL.md) degrees 0 to 3 score within 0.01 nats of each other
(the distance dependence is small next to the spread between buildings), and 2
is the lowest order that follows the binned in-sample shape (a rise to about
4 m, a narrower spread beyond) at two Horner passes per coefficient set;
``--degree`` changes it (at most 3).

Only pairs with ``de <= max_distance`` are used (default 15 m: the sensing
range, the pairs the filter sees; an AP farther away is not heard); the model
clamps ``de`` to the fitted range ``[de_min, de_max]`` when evaluated, so the
polynomials are never extrapolated. Deterministic for a seed (which only picks
the subsample when ``max_pairs`` is given); torch runs on one thread.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deeplocnet import __version__
from deeplocnet.cli_support import guarded
from deeplocnet.runtime.measurement import MeasurementConfig
from deeplocnet.runtime.nlos_range import MAX_DEGREE, NLOSRange
from deeplocnet.runtime.nlos_range import META_KEY as META_KEY
from deeplocnet.sim.dataset import LabelledPairs

DEFAULT_MAX_DISTANCE = 15.0
DEFAULT_DEGREE = 2
# the runtime's fixed q, for comparisons
FIXED_BIAS, FIXED_STD = MeasurementConfig.nlos_log_bias, MeasurementConfig.nlos_log_std
MIN_PAIRS_PER_COEFFICIENT = 10
REPORT_DISTANCES = (1.0, 2.0, 4.0, 8.0, 12.0, 15.0)
_LOG_2PI_HALF = 0.5 * math.log(2.0 * math.pi)


def nlos_samples(pairs: LabelledPairs, max_distance: float = DEFAULT_MAX_DISTANCE
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(de, y = log(dr / de))`` of the NLOS pairs with ``0 < de <= max_distance`` and ``dr > 0``."""
    if not isinstance(pairs, LabelledPairs):
        raise ValueError(f"pairs == {type(pairs).__name__}, must be LabelledPairs (sim.dataset.load_pairs)")
    if not (isinstance(max_distance, (int, float)) and math.isfinite(max_distance) and max_distance > 0):
        raise ValueError(f"max_distance == {max_distance!r}, must be finite and > 0")
    if len(pairs) == 0:
        raise ValueError("pairs is empty")
    nlos = ~pairs.los
    if not nlos.any():
        raise ValueError(f"no NLOS pairs in the data ({pairs.describe()})")
    keep = nlos & (pairs.de <= max_distance)
    if not keep.any():
        raise ValueError(f"no NLOS pairs with de <= {max_distance:g} {pairs.units} "
                         f"(closest NLOS pair at {float(pairs.de[nlos].min()):.3g})")
    keep &= (pairs.de > 0) & (pairs.dr > 0)
    if not keep.any():
        raise ValueError("every NLOS pair within range has de == 0 or dr == 0: log(dr / de) undefined")
    de, dr = pairs.de[keep], pairs.dr[keep]
    if not (np.all(np.isfinite(de)) and np.all(np.isfinite(dr))):
        raise ValueError("NLOS pairs hold non-finite de or dr")
    return de.astype(np.float64), np.log(dr / de)


def fit_nlos_range(pairs: LabelledPairs, *, max_distance: float = DEFAULT_MAX_DISTANCE,
                   degree: int = DEFAULT_DEGREE, seed: int = 0, max_pairs: int | None = None,
                   ) -> NLOSRange:
    """Fit mu(de), sigma(de) on the NLOS pairs of ``pairs`` within ``max_distance`` (module docstring)."""
    de, y = nlos_samples(pairs, max_distance)
    if max_pairs is not None:
        if isinstance(max_pairs, bool) or not isinstance(max_pairs, int) or max_pairs < 1:
            raise ValueError(f"max_pairs == {max_pairs!r}, must be an integer >= 1")
        if de.size > max_pairs:
            idx = np.sort(np.random.default_rng(seed).choice(de.size, max_pairs, replace=False))
            de, y = de[idx], y[idx]
    model = fit_arrays(de, y, degree=degree, de_max=max_distance)
    fixed = fixed_nll_y(y)
    info = {"quantity": "log(dr/de) | NLOS, x = log(de / 1 m)", "degree": degree,
            "max_distance": float(max_distance), "n_pairs": int(de.size),
            "nll": round(nll_y(model, de, y), 6), "nll_fixed": round(fixed, 6),
            "training_data_sha256": pairs.fingerprint(), "seed": int(seed),
            "fitted_by": "deeplocnet.train.nlos_range", "version": __version__}
    return NLOSRange(model.mu, model.log_sigma, model.de_min, model.de_max, tuple(sorted(info.items())))


def fit_nlos_range_into(ckpt: dict[str, Any], pairs: LabelledPairs, *,
                        max_distance: float = DEFAULT_MAX_DISTANCE, seed: int = 0,
                        quiet: bool = False) -> dict[str, Any] | None:
    """Fit the NLOS range model on ``pairs`` and store it as ``ckpt["nlos_range"]``; its meta, or None.

    Data it cannot be fitted on (no or too few NLOS pairs) skip it with a note on
    stderr: the classifier is still worth having (``train`` and ``build-default-model``).
    """
    try:
        model = fit_nlos_range(pairs, max_distance=max_distance, seed=seed)
    except ValueError as exc:
        print(f"note: no NLOS range model fitted ({exc})", file=sys.stderr)
        return None
    ckpt[META_KEY] = model.to_meta()
    if not quiet:
        m = ckpt[META_KEY]
        print(f"NLOS range model: {m['n_pairs']} NLOS pairs within {m['max_distance']:g}, "
              f"NLL {m['nll']:.4f} (fixed q {m['nll_fixed']:.4f})", file=sys.stderr)
    return dict(ckpt[META_KEY])


def fit_arrays(de: ArrayLike, y: ArrayLike, *, degree: int = DEFAULT_DEGREE,
               de_max: float | None = None, max_iter: int = 100) -> NLOSRange:
    """The maximum-likelihood polynomials for samples ``y`` at distances ``de`` (metres, > 0).

    ``de_max`` (default: the largest ``de``) is the top of the clamp range; the bottom
    is the smallest ``de`` seen. The fit is in a standardised ``x`` (float64) and the
    coefficients are converted back to ``x = log de``.
    """
    import torch

    if isinstance(degree, bool) or not isinstance(degree, int) or not 0 <= degree <= MAX_DEGREE:
        raise ValueError(f"degree == {degree!r}, must be an integer in [0, {MAX_DEGREE}]")
    de_a = np.asarray(de, dtype=np.float64).ravel()
    y_a = np.asarray(y, dtype=np.float64).ravel()
    if de_a.shape != y_a.shape:
        raise ValueError(f"de has {de_a.size} values, y has {y_a.size}")
    need = MIN_PAIRS_PER_COEFFICIENT * 2 * (degree + 1)
    if de_a.size < need:
        raise ValueError(f"{de_a.size} NLOS pairs, need at least {need} for degree {degree}")
    if not (np.all(np.isfinite(de_a)) and np.all(np.isfinite(y_a)) and np.all(de_a > 0)):
        raise ValueError("de must be finite and > 0, y finite")
    lo = float(de_a.min())
    hi = float(de_a.max()) if de_max is None else float(de_max)
    if not hi > lo:
        raise ValueError(f"distances span [{lo:g}, {hi:g}]: need de_max > the smallest de")
    if degree > 0 and np.ptp(np.log(de_a)) < 1e-9:
        raise ValueError("every pair has the same de: use degree 0")
    x = np.log(de_a)
    c, s = float(x.mean()), float(x.std()) or 1.0
    xs = (x - c) / s
    # start: least squares for mu, the residual spread for a constant sigma
    vander = np.vander(xs, degree + 1, increasing=True)
    a0, *_ = np.linalg.lstsq(vander, y_a, rcond=None)
    res_std = float(np.std(y_a - vander @ a0)) or 1e-3
    b0 = np.zeros(degree + 1)
    b0[0] = math.log(res_std)
    prev_threads = torch.get_num_threads()
    torch.set_num_threads(1)     # the lead's training jobs share the cores; this fit is cheap
    try:
        v = torch.from_numpy(vander)
        yt = torch.from_numpy(y_a)
        a = torch.tensor(a0, dtype=torch.float64, requires_grad=True)
        b = torch.tensor(b0, dtype=torch.float64, requires_grad=True)
        opt = torch.optim.LBFGS([a, b], lr=1.0, max_iter=max_iter, tolerance_grad=1e-10,
                                tolerance_change=1e-14, history_size=20, line_search_fn="strong_wolfe")

        def closure() -> Any:
            opt.zero_grad()
            log_sigma = v @ b
            z = (yt - v @ a) * torch.exp(-log_sigma)
            loss = (0.5 * z * z + log_sigma).mean()
            loss.backward()  # type: ignore[no-untyped-call]
            return loss

        opt.step(closure)
        a_s, b_s = a.detach().numpy().copy(), b.detach().numpy().copy()
    finally:
        torch.set_num_threads(prev_threads)
    if not (np.all(np.isfinite(a_s)) and np.all(np.isfinite(b_s))):
        raise ValueError("the fit diverged (non-finite coefficients)")
    return NLOSRange(_unstandardise(a_s, c, s), _unstandardise(b_s, c, s), lo, hi)


def _unstandardise(coef: NDArray[np.float64], c: float, s: float) -> tuple[float, ...]:
    """Coefficients of p((x - c) / s) as a polynomial in x, lowest order first."""
    from numpy.polynomial import Polynomial

    p = Polynomial(coef)(Polynomial([-c / s, 1.0 / s]))
    out = np.zeros(coef.size)
    out[: p.coef.size] = p.coef
    return tuple(float(v) for v in out)


def nll_y(model: NLOSRange, de: ArrayLike, y: ArrayLike) -> float:
    """Mean negative log-likelihood (nats) of ``y = log(dr / de)`` under the learned q."""
    mu, sigma = model.mu_sigma(de)
    z = (np.asarray(y, dtype=np.float64) - mu) / sigma
    return float(np.mean(0.5 * z * z + np.log(sigma)) + _LOG_2PI_HALF)


def fixed_nll_y(y: ArrayLike, bias: float = FIXED_BIAS, std: float = FIXED_STD) -> float:
    """The same under the runtime's fixed q, ``y ~ N(bias, std^2)``."""
    z = (np.asarray(y, dtype=np.float64) - bias) / std
    return float(np.mean(0.5 * z * z) + math.log(std) + _LOG_2PI_HALF)


def mean_nll(model: NLOSRange, de: ArrayLike, dr: ArrayLike) -> float:
    """Mean NLL of ``log(dr / de)`` for raw distances (the density of dr differs by the same mean log dr)."""
    de_a = np.asarray(de, dtype=np.float64)
    return nll_y(model, de_a, np.log(np.asarray(dr, dtype=np.float64) / de_a))


def at_distances(model: NLOSRange, distances: tuple[float, ...] = REPORT_DISTANCES) -> list[dict[str, float]]:
    mu, sigma = model.mu_sigma(np.asarray(distances))
    return [{"de_m": d, "mu": round(float(m), 4), "sigma": round(float(s), 4),
             "median_ratio": round(math.exp(float(m)), 3)}
            for d, m, s in zip(distances, mu, sigma, strict=True)]


# -- commands -----------------------------------------------------------------------


def crossval(pairs: LabelledPairs, *, folds: int, degrees: tuple[int, ...], max_distance: float,
             seed: int) -> dict[str, Any]:
    """Leave-layouts-out (``train.crossval.layout_folds``): NLL of held-out NLOS pairs, learned vs fixed."""
    from deeplocnet.train.crossval import layout_folds
    from deeplocnet.train.split import split_pairs

    groups = layout_folds(pairs.layout.tolist(), folds)
    out_folds, per_layout = [], {}
    totals = {d: [0.0, 0] for d in degrees}
    fixed_total = [0.0, 0]
    for k, test_layouts in enumerate(groups):
        train, test = split_pairs(pairs, test_layouts=test_layouts)
        try:
            de_t, y_t = nlos_samples(test, max_distance)
        except ValueError:  # a fold of LOS-only layouts has nothing to score
            out_folds.append({"fold": k, "test_layouts": test_layouts, "n_test": 0})
            continue
        row: dict[str, Any] = {"fold": k, "test_layouts": test_layouts, "n_test": int(de_t.size),
                               "nll_fixed": fixed_nll_y(y_t)}
        fixed_total[0] += row["nll_fixed"] * de_t.size
        fixed_total[1] += de_t.size
        models = {}
        for d in degrees:
            m = fit_nlos_range(train, max_distance=max_distance, degree=d, seed=seed)
            models[d] = m
            row[f"nll_degree{d}"] = nll_y(m, de_t, y_t)
            totals[d][0] += row[f"nll_degree{d}"] * de_t.size
            totals[d][1] += de_t.size
        row["learned_at"] = {f"degree{d}": at_distances(models[d]) for d in degrees}
        out_folds.append(row)
        for name in test_layouts:
            sel = test.layout == name
            try:
                de_l, y_l = nlos_samples(test.subset(sel), max_distance)
            except ValueError:
                continue
            per_layout[name] = {"n": int(de_l.size), "nll_fixed": fixed_nll_y(y_l),
                                **{f"nll_degree{d}": nll_y(models[d], de_l, y_l) for d in degrees},
                                "y_mean": float(y_l.mean()), "y_std": float(y_l.std())}
    pooled = {f"nll_degree{d}": t / n for d, (t, n) in totals.items() if n}
    return {"folds": out_folds, "per_layout": per_layout, "pooled": {
        "n": int(fixed_total[1]), "nll_fixed": fixed_total[0] / max(fixed_total[1], 1), **pooled},
        "max_distance": max_distance, "degrees": list(degrees), "nll_units": "nats per pair, of log(dr/de)"}


def plot_band(pairs: LabelledPairs, model: NLOSRange, path: str, *, max_distance: float) -> str:
    """Binned quantiles of the NLOS data against the learned and fixed bands (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    de, y = nlos_samples(pairs, max_distance)
    edges = np.exp(np.linspace(math.log(max(de.min(), 0.3)), math.log(max_distance), 25))
    mid, q = [], []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        s = (de > a) & (de <= b)
        if s.sum() >= 50:
            mid.append(math.sqrt(a * b))
            q.append(np.percentile(y[s], [16, 50, 84]))
    qa = np.asarray(q)
    grid = np.exp(np.linspace(math.log(edges[0]), math.log(max_distance), 200))
    mu, sigma = model.mu_sigma(grid)
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=110)
    ax.fill_between(grid, mu - sigma, mu + sigma, color="C0", alpha=0.25, label="learned mu +- sigma")
    ax.plot(grid, mu, color="C0", label="learned mu")
    ax.axhspan(FIXED_BIAS - FIXED_STD, FIXED_BIAS + FIXED_STD, color="C3", alpha=0.12,
               label=f"fixed {FIXED_BIAS} +- {FIXED_STD}")
    ax.axhline(FIXED_BIAS, color="C3", lw=1)
    ax.plot(mid, qa[:, 1], "k.", label="data median")
    ax.plot(mid, qa[:, 0], "k_", mid, qa[:, 2], "k_")
    ax.plot([], [], "k_", label="data 16/84 %")
    ax.set_xscale("log")
    ax.set_xlabel("de (m)")
    ax.set_ylabel("log(dr / de), NLOS pairs")
    ax.set_title(f"NLOS range bias: {de.size:,} simulated pairs, de <= {max_distance:g} m", fontsize=10)
    ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def attach(ckpt_in: str, ckpt_out: str, model: NLOSRange) -> dict[str, Any]:
    """Copy a checkpoint with ``nlos_range`` set (weights untouched)."""
    from deeplocnet.train.checkpoint import load_checkpoint, save_checkpoint

    ckpt = load_checkpoint(ckpt_in)
    ckpt[META_KEY] = model.to_meta()
    save_checkpoint(ckpt, ckpt_out)
    return {"checkpoint": ckpt_out, "from": ckpt_in}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m deeplocnet.train.nlos_range",
                                 description=__doc__.splitlines()[0] if __doc__ else None)
    sub = ap.add_subparsers(dest="cmd", required=True)
    cmds = {n: sub.add_parser(n) for n in ("fit", "crossval", "attach")}
    for p in cmds.values():
        p.add_argument("--data", required=True, help="labelled pairs (data.npz from 'deeplocnet simulate')")
        p.add_argument("--max-distance", type=float, default=DEFAULT_MAX_DISTANCE,
                       help=f"fit on NLOS pairs with de <= this, m (default {DEFAULT_MAX_DISTANCE:g})")
        p.add_argument("--seed", type=int, default=0)
        p.add_argument("--json", action="store_true")
    for n in ("fit", "attach"):
        cmds[n].add_argument("--degree", type=int, default=DEFAULT_DEGREE)
    cmds["fit"].add_argument("--plot", default=None, help="PNG of the learned band against the data")
    cmds["crossval"].add_argument("--folds", type=int, default=4)
    cmds["crossval"].add_argument("--degrees", default="2", help="comma list of degrees to compare")
    cmds["attach"].add_argument("--checkpoint", required=True, help="model.pt to copy")
    cmds["attach"].add_argument("--out", required=True, help="the copy with nlos_range")
    args = ap.parse_args(argv)

    def run() -> int:
        out = _run(args)
        print(json.dumps(out, indent=1) if args.json else _summary(out))
        return 0

    return guarded(ap.prog, run)


def _run(args: argparse.Namespace) -> dict[str, Any]:
    from deeplocnet.sim.dataset import load_pairs

    pairs = load_pairs(args.data)
    if args.cmd == "crossval":
        try:
            degrees = tuple(int(v) for v in args.degrees.split(",") if v.strip())
        except ValueError:
            raise ValueError(f"--degrees == {args.degrees!r}, must be a comma list of integers") from None
        if not degrees:
            raise ValueError("--degrees names no degree")
        return {"command": "crossval", "data": args.data,
                **crossval(pairs, folds=args.folds, degrees=degrees, max_distance=args.max_distance,
                           seed=args.seed)}
    model = fit_nlos_range(pairs, max_distance=args.max_distance, degree=args.degree, seed=args.seed)
    out: dict[str, Any] = {"command": args.cmd, "data": args.data, META_KEY: model.to_meta(),
                           "at": at_distances(model)}
    if args.cmd == "fit" and args.plot:
        out["plot"] = plot_band(pairs, model, args.plot, max_distance=args.max_distance)
    if args.cmd == "attach":
        if os.path.abspath(args.out) == os.path.abspath(args.checkpoint):
            raise ValueError("--out must differ from --checkpoint (the original is kept)")
        out.update(attach(args.checkpoint, args.out, model))
    return out


def _summary(out: dict[str, Any]) -> str:
    if out["command"] == "crossval":
        p = out["pooled"]
        return "held-out NLL (nats/pair): " + ", ".join(f"{k} {v:.4f}" for k, v in p.items() if k != "n") \
            + f"; n {p['n']}"
    m = out[META_KEY]
    lines = [f"fitted on {m['n_pairs']} NLOS pairs: NLL {m['nll']:.4f} (fixed q {m['nll_fixed']:.4f}) nats"]
    lines += [f"  de {r['de_m']:5.1f} m: mu {r['mu']:.3f} sigma {r['sigma']:.3f}" for r in out["at"]]
    lines += [f"stamped {f['path']} ({f['kind']})" for f in out.get("files", [])]
    if "checkpoint" in out:
        lines.append(f"wrote {out['checkpoint']}")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
