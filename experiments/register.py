"""Register a recording's AP plan to a floor map, and fit its NLOS branch, from the run's own data.

    reg, cfg, searches = register_and_fit(trial, floor_map, cfg, classifier=clf)
    result = replay(trial, cfg, classifier=clf, floor_map=floor_map, registration=reg)

(``register`` and ``fit_nlos`` are its two steps.)

Two stages, no ground truth anywhere:

1. geometry (``sites.registration.footprint_candidates``): the rotations and
   offsets that put the APs near the map's free space, best distinct ones first;
2. evidence: each candidate's replay is run with ``particles`` particles for
   ``seeds`` fixed seeds (the same seeds for every candidate, so their noise is
   shared), and the candidate whose filter has the highest mean
   ``log_evidence`` - the probability it gives the scans and to staying out of
   the walls - wins. ``refine_rounds`` then try small turns and shifts of the
   winner and keep a move while the evidence rises.

The seeds are fixed, so the registration is a function of the recording, the
map and the configuration: every replay seed and cell of a table can share it.

``fit_nlos`` then picks the dB likelihood's NLOS branch (extra loss, std) from
``NLOS_GRID`` by the same evidence, under the registration found: the runtime's
6 / 8 dB is a guess, not a property of any building. Only with the map: the walls
pin the trajectory, so the evidence weighs the readings' model; without them, on
trial 1, the highest-evidence branch gave a worse track (docs/RESULTS.md).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from deeplocnet.experiments.replay import ReplayConfig, replay
from deeplocnet.runtime import Classifier, FloorMap
from deeplocnet.sites.registration import Registration, footprint_candidates
from deeplocnet.sites.robot_trial import Trial

__all__ = ["MIN_FRESH_SCANS", "NLOS_GRID", "REGISTRATION_SEEDS", "fit_nlos", "needs_nlos_fit", "register",
           "register_and_fit", "registration_mode", "runner_up_gap"]

# The evidence of one replay is noisy: on trial 1 (3000 particles) one seed's log evidence has a
# std of 2-6 nats (HC) and 6-70 (SC) across seeds, as large as the gaps between registrations
# 10 m apart along a corridor. With 3 seeds a float32 rounding change moved HC's winner 10 m;
# 12 seeds put the standard error of the mean at 1-2 nats for the leading candidates.
REGISTRATION_SEEDS = tuple(range(1000, 1012))
# Two fixes fit any rotation and offset exactly: only a third scan can disagree with a wrong one
MIN_FRESH_SCANS = 3
# registrations whose APs sit this far apart on average are different places, not refinements
DISTINCT_M = 5.0
# fit_nlos's candidates, (extra loss, std) in dB: the runtime's default (6, 8) among them
NLOS_GRID = tuple((loss, std) for loss in (0.0, 3.0, 6.0, 10.0, 15.0) for std in (2.0, 3.0, 5.0, 8.0))


def registration_mode(mode: str) -> str:
    """The mode whose evidence registers a replay in ``mode`` (:func:`register`: sc for hc)."""
    return "sc" if mode == "hc" else mode


def _evidence(trial: Trial, floor_map: FloorMap, cfg: ReplayConfig, reg: Registration,
              classifier: Classifier | None, particles: int, seeds: tuple[int, ...]) -> float:
    one = replace(cfg, restarts=1)                  # the seeds are the search's own restarts
    ev = [replay(trial, one, classifier=classifier, seed=s, floor_map=floor_map, registration=reg,
                 n_particles=particles).log_evidence for s in seeds]
    return float(np.mean(ev)) if all(math.isfinite(e) for e in ev) else -math.inf


def register(trial: Trial, floor_map: FloorMap, cfg: ReplayConfig, *, classifier: Classifier | None,
             candidates: int = 8, particles: int = 3000, seeds: tuple[int, ...] = REGISTRATION_SEEDS,
             refine_rounds: int = 1, turn_deg: float = 3.0, shift_m: float = 2.0,
             progress: Any = None) -> tuple[Registration, list[dict[str, Any]]]:
    """The best registration of ``trial.ap_pos`` onto ``floor_map`` and every candidate's score.

    ``cfg`` is the replay's, with the PF for its algorithm (the evidence compares
    registrations, and the PF is the cheaper filter) and ``sc`` for ``hc``: hard
    classification drops a different set of readings at each particle, so its
    "evidence" is not the probability of the same data under each registration; sc's
    LOS/NLOS mixture weighs every reading. ``progress`` is called with a one-line
    message per evaluated candidate.
    """
    if candidates < 1 or particles < 1 or not seeds:
        raise ValueError(f"candidates == {candidates}, particles == {particles}, seeds == {seeds!r}: "
                         "need at least one of each")
    pf_cfg = replace(cfg, algo="pf", mode=registration_mode(cfg.mode))
    table: list[dict[str, Any]] = []

    def score(reg: Registration, stage: str) -> float:
        ev = _evidence(trial, floor_map, pf_cfg, reg, classifier, particles, seeds)
        table.append({"stage": stage, **reg.to_json(), "log_evidence": round(ev, 3)})
        if progress is not None:
            progress(f"registration {stage}: rotation {table[-1]['rotation_deg']:.1f} deg, offset "
                     f"{table[-1]['offset_m']}, evidence {ev:.1f}")
        return ev

    cands = footprint_candidates(floor_map, trial.ap_pos[:, :2], keep=candidates)
    scored = [(score(c, "candidate"), c) for c in cands]
    best_ev, best = max(scored, key=lambda t: t[0])
    pivot = trial.ap_pos[:, :2].mean(axis=0)
    for _ in range(refine_rounds):
        moves = [(math.radians(d), (0.0, 0.0)) for d in (-turn_deg, turn_deg)]
        moves += [(0.0, off) for off in ((shift_m, 0.0), (-shift_m, 0.0), (0.0, shift_m), (0.0, -shift_m))]
        improved = False
        for turn, off in moves:
            cand = best.moved(turn, off, pivot)
            ev = score(cand, "refine")
            if ev > best_ev:
                best_ev, best, improved = ev, cand, True
        if not improved:
            break
    return Registration(best.rotation_rad, best.offset, best_ev), table


def runner_up_gap(table: list[dict[str, Any]], ap_xy: Any, best: Registration) -> float | None:
    """Evidence of ``best`` less that of the best searched registration that puts the APs
    ``DISTINCT_M`` or more away on average (another place); None if every one is a refinement.
    A gap of a few nats is within the evidence's noise (see ``REGISTRATION_SEEDS``)."""
    xy = np.asarray(ap_xy, dtype=np.float64)[:, :2]
    at = best.apply(xy)
    others = [row["log_evidence"] for row in table
              if np.mean(np.linalg.norm(Registration(math.radians(row["rotation_deg"]), row["offset_m"])
                                        .apply(xy) - at, axis=1)) >= DISTINCT_M
              and math.isfinite(row["log_evidence"])]
    return round(best.score - max(others), 3) if others else None


def needs_nlos_fit(cfg: ReplayConfig) -> bool:
    """Whether a replay in ``cfg`` weighs readings by the NLOS branch and leaves it to be fitted:
    the dB likelihood, ``nlos_db`` unset, and sc / mix (or hc on the branch; hc's drop has none)."""
    uses_branch = cfg.mode in ("sc", "mix") or (cfg.mode == "hc" and cfg.hc_nlos != "drop")
    return cfg.likelihood == "db" and cfg.nlos_db is None and uses_branch


def fit_nlos(trial: Trial, floor_map: FloorMap, cfg: ReplayConfig, reg: Registration, *,
             classifier: Classifier | None, grid: tuple[tuple[float, float], ...] = NLOS_GRID,
             particles: int = 3000, seeds: tuple[int, ...] = REGISTRATION_SEEDS,
             progress: Any = None) -> tuple[tuple[float, float], list[dict[str, Any]]]:
    """The NLOS branch ``(loss_db, std_db)`` of ``grid`` whose replay on ``floor_map`` under ``reg``
    has the highest mean evidence, and every candidate's score. As :func:`register`: a PF in
    ``registration_mode(cfg.mode)``, ``particles`` particles, the fixed ``seeds``."""
    if not grid or particles < 1 or not seeds:
        raise ValueError(f"grid of {len(grid)}, particles == {particles}, seeds == {seeds!r}: "
                         "need at least one of each")
    pf_cfg = replace(cfg, algo="pf", mode=registration_mode(cfg.mode))
    table: list[dict[str, Any]] = []
    for loss, std in grid:
        ev = _evidence(trial, floor_map, replace(pf_cfg, nlos_db=(loss, std)), reg, classifier, particles,
                       seeds)
        table.append({"nlos_loss_db": loss, "nlos_db_std": std, "log_evidence": round(ev, 3)})
        if progress is not None:
            progress(f"NLOS branch {loss:g} dB loss, {std:g} dB std: evidence {ev:.1f}")
    best = max(table, key=lambda row: row["log_evidence"])
    if not math.isfinite(best["log_evidence"]):
        raise ValueError("no NLOS branch of the grid gives a finite evidence (every replay left the map?)")
    return (float(best["nlos_loss_db"]), float(best["nlos_db_std"])), table


def register_and_fit(trial: Trial, floor_map: FloorMap, cfg: ReplayConfig, *, classifier: Classifier | None,
                     progress: Any = None, registration: Registration | None = None,
                     ) -> tuple[Registration, ReplayConfig, dict[str, Any]]:
    """:func:`register` (unless ``registration`` is given), then :func:`fit_nlos` if
    :func:`needs_nlos_fit`: the registration, ``cfg`` with the fitted ``nlos_db`` (unchanged if
    not fitted), and the searches' tables (``registration_search`` and ``nlos_fit``, each None
    when not searched)."""
    reg, table = ((registration, None) if registration is not None else
                  register(trial, floor_map, cfg, classifier=classifier, progress=progress))
    fits = None
    if needs_nlos_fit(cfg):
        nlos, fits = fit_nlos(trial, floor_map, cfg, reg, classifier=classifier, progress=progress)
        cfg = replace(cfg, nlos_db=nlos)
    return reg, cfg, {"registration_search": table, "nlos_fit": fits}
