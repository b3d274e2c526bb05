"""The runtime filters on a phone trace: PDR steps + fresh scans in time order, floor map, AP map.

    tr, _ = filter_track(trace, steps, survey, algo="pf", start="known", start_xy=xy0,
                         n_particles=1000, rng=np.random.default_rng(0))   # (online Track, None)

Per trace, with the fold's calibrated map restricted to its usable APs:

* ``ParticleFilter`` (``algo="pf"``) or ``FastSLAM`` (``"fastslam"``, the
  calibrated positions as the prior map, ``ap_std`` m) with
  ``likelihood="db"``: each AP's ``ref_dbm``, ``exponent`` and residual std
  (floored at ``MIN_DB_STD``, then times ``DB_STD_SCALE``: the readings of one
  scan are not independent, a wall shadows several at once, so the per-AP fit
  std alone makes the filter too sure), Student-t with ``DB_DOF`` degrees of
  freedom, the per-scan device offset marginalised (phones differ by several
  dB); ``pose=True`` (the compass's offset to the map frame, its slow drift,
  and the walker's step scale are per-particle states); the floor map's walls.
* Events in time order: each step ``predict_step(length, heading)``, each scan
  with at least one mapped fresh reading ``update(vector)`` with its
  ``MAX_APS_PER_SCAN`` strongest mapped readings, one per radio
  (:func:`radio_groups`: a box's virtual BSSIDs repeat one measurement); the
  estimate is recorded after every event: :func:`mode_mean`, the weighted mean
  of the densest part of the cloud (online: from the events up to then).
* Known start: the particles start at the first waypoint (``START_STD_M``
  spread) and events before its time are skipped.
* Unknown start, a multi-hypothesis one: ``UNKNOWN_PARTICLE_FACTOR`` x the
  particles, stratified over the walkable cells (the runtime's start without a
  position, its first scans tempered), then, when the first placeable scan
  arrives and before its dB update, weighed (``FilterBase.weigh``) by its
  ``StartDensity`` (runtime/fingerprints.py: its ``FP_NEIGHBOURS`` nearest
  survey fingerprints, a ``FP_STD_M`` kernel on each, ``FP_OUTLIER`` of the
  mass over the free area): importance sampling of the floor, several
  modes kept, instead of a Gaussian around one fix. The next ``FP_SCANS`` - 1
  placeable scans weigh by their density too, after their dB update, at power
  ``FP_LATER_POWER`` (consecutive scans' neighbours err alike). Every event is
  used. Before that first scan the filter has no estimate (NaN rows: the scoring holds
  its first estimate back to the walk's start, as it does WKNN's first fix). Until
  session 9 the first scan's density weighed the cloud at the walk's start, before the
  steps leading to the scan, so the estimates in between saw a scan up to 2.3 s ahead:
  not online (measured in docs/RESULTS.md "Phones"). Without fingerprints (or a floor
  map) the cloud starts uniform alone. Its dB std is
  inflated ``UNKNOWN_DB_STD_SCALE`` (4x) rather than ``DB_STD_SCALE`` (6x): a cloud spread over
  far-apart places needs the scans to count more than one that sits near its start. If the
  survey carries a magnetic map (``survey.magmap``, runtime/magmap.py, built by sites/magmap.py
  from the survey walks; ``build_survey(..., magnetic=True)``: measured, not adopted, so
  evaluate-traces builds none), every ``MAG_WINDOW_S`` of the trace's calibrated magnetometer
  is one more event: the window's mean magnitude weighs the particles (``MagEvidence``:
  ``MAG_STD_UT`` misfit, the phone's offset marginalised per particle with
  ``MAG_OFFSET_STD_UT``), for the whole walk. A known start never uses it.
* ``smooth=True``: also the smoothed track (the particles the final cloud
  descends from, traced back through ``ancestry``): it sees the whole trace.

The constants were chosen on site1/F1 only (folds 0 and 1 of 5, seed 0,
PF, 1000 particles; mean waypoint error; scratch runs of this module over
those folds' traces and surveys, not a repo command) and are used unchanged
on every floor; site1/F2 is the clean test. Known start (PDR alone 3.93 m, PDR + floor
map + pose without WiFi 3.11 m): ``DB_STD_SCALE`` with all heard APs: 1.5 ->
4.64 m, 3 -> 3.96, 6 -> 2.86, 10 -> 2.72, 15 -> 2.70; the strongest 30 with
6: 2.76 (and a third of the time). Student-t (4) vs Gaussian at 6: 2.86 vs
2.81. ``HEADING_STD`` 0.015 / 0.03 / 0.05: 2.93 / 2.86 / 2.87. Then with
gyro headings (2.59 m): one reading per radio 2.49 m. Why one per radio: on
site1/F1 the 1248 pairs of usable BSSIDs that differ only in their first two
hex digits, same band, were fitted 0.6-0.8 m apart (median; random pairs 72
m): one radio under several SSIDs, its readings the same measurement.
Cross-band pairs differing in the last digit (432, the 2.4/5 GHz radios of one
box, probably) are 4.0 m apart (median) and stay separate: their levels and
exponents differ, and the calibration keeps them as separate APs.

The estimate: :func:`mode_mean` against the weighted mean, known start 2.44 ->
2.36 m (seed 1: 2.52 -> 2.47; medians 2.09 -> 1.92), unknown 4.75 -> 4.87
(seed 1: 4.70 -> 4.71; medians 3.58 -> 3.18): one estimator for both starts.

The unknown start (weighted-mean estimates): around the first WKNN fix
(8 m std) 6.11 m, still 5.4 m 40 s in (known start: 3.2): the dB model on the
calibrated map pulls a cloud slowly (10000 particles 5.61; ``DB_STD_SCALE`` 3
5.31). Stratified over the walkable cells alone (10000 particles, tempered):
11.4 m, the cloud's mean mid-floor for the first scans. With the fingerprint
start and later scans as above: 4.75 m (seed 1: 4.70). Variants, one at a
time: later power 0.2 / 0.7: 5.25 / 4.97; 5 / 30 fingerprint scans: 4.74 /
4.85; kernel 2 / 4 m: 4.82 / 4.92; the first weighing at the scan's time
rather than at the start (the uniform cloud walks, walls thin it, first):
5.10; outlier share 0.3 / 0.5 (power 1 on all ten scans): 5.69 / 5.91 (0.1:
5.39). The fingerprint weighing on every scan of a known start costs: 2.44 ->
2.87 m (power 1), 2.54 (0.3), so it is kept to the unknown start, where the
cloud has no other anchor. Smoothed (``smooth=True``): known 2.10 m, unknown
3.95 m (online with the mode estimate: 2.36 / 4.88).

All folds, both floors (``python -m deeplocnet.experiments.trace_table``, docs/results/phones):
known start PF 2.50 / 2.02 m, FastSLAM 2.39 / 1.91 (F1 / F2); unknown PF 4.59 / 4.46,
FastSLAM 4.53 / 6.57 (around the WKNN fix before: 5.02 / 5.33, 5.13 / 5.43).

FastSLAM's F2 unknown-start mean is one walk (5dda5a8b, fold 4) tracked about 77 m off
for its whole length. Tested and not adopted (issue 14): holding FastSLAM's maps after an
unknown start (``FastSLAM.refine_map`` off: weighed on the prior map as a PF) until the cloud's
weighted RMS spread is below a threshold. F1 folds 0-1 (scratch runs as above, PF +
FastSLAM): FastSLAM 4.65 m without it, 4.83 / 4.67 / 4.65 with 3 / 5 / 10 m, while the PF,
which the guard does not touch, moved 4.61-4.68 from the shared generator alone: no gain.
That walk alone (``filter_track`` with its fold's survey, generator seeds 200-219): the PF
is 66-78 m off (mean over its waypoints) in 3 runs, FastSLAM 67-71 m in 3 (means 19.7 /
18.7 m, medians 10.4 / 10.0), with the 5 m guard over 40 m in 2 (17.8, median 12.8): both
filters make the far lock-on, so it is the walk's, not FastSLAM's map fitting, and which
filter makes it in the table is the draw. (All five F2 folds
with the 5 m guard: FastSLAM 4.53 m, and PF 4.64 instead of 4.46, the draw again.)

Issue 14, the unknown start again (F1 folds 0-1, PF, 1000 x 10 particles, now three generator
seeds per walk, ``default_rng(1000 s + 50 fold + k)``, mean waypoint error; scratch runs of
:func:`filter_track`; 4.83 m before, medians 3.63). Adopted: ``UNKNOWN_DB_STD_SCALE`` 4: 4.73 m
(median 3.40; lower on each seed; 3x 4.74, 4.5x 4.72; FastSLAM 4.89 -> 4.74); the known start
keeps 6x (PF known there 2.41). All folds (trace_table): unknown PF 4.59 -> 4.50 (F1), 4.46 ->
4.36 (F2), FastSLAM 4.53 -> 4.47, 6.57 -> 4.79 (mostly 5dda5a8b's draw); known rows unchanged.
Not adopted: a mixture proposal (sensor resetting: at each placeable scan, after a resampling,
2 % of the particles re-drawn from that scan's density on free cells with prior pose states)
4.86 from the second placeable scan, 4.81 from the eleventh, 4.71 with the 4x std (vs 4.73);
a lock test re-drawing 10 % when the density at the cloud (log sum w p(x)) stays over 3 nats
below the density at its best neighbour for 3 scans: 5.04 (5 nats: never fires); the density
made neutral (1 / free area) over 5 m from every survey fingerprint: 4.80; later power 0.25 /
0.6 with 4x: 4.81 / 4.73; ``MODE_RADIUS_M`` 3: 4.85; tempering 0 or 10 scans: identical (it
never binds); 20x particles (one seed): 4.70 vs 4.86 at twice the cost. With 4x, flat (against
4.73): 20 neighbours 4.84, outlier share 0.03 4.75, 20 fingerprint scans 4.70, 4 m kernel 4.71.
Two fold-0 walks (5dda021f, 5dda0220) stay about 19 m off in every variant: they walk a room 10-12 m from any
survey fingerprint, WKNN is 18-28 m off on every scan, a known start tracks them within 0.3-2.3
m; they cost about 0.6 m of the mean. By waypoint: the first after the start (2-10 s) 7.0 m
(WKNN 6.4), the next five about 5 (WKNN 7-10), later 3.4.

Issue 14, the dB model's multi-wall term (runtime/wallcount.py, the filters' ``wall_loss_db``;
here a wall is a shop's closed polygon crossed), measured and not adopted (F1 folds 0-1, PF,
seeds 0-2 as above, today's calibration unchanged; a scratch driver passing the options to the
ParticleFilter, the counts built once per fold). Unknown start 4.73 m without; 1.5 dB per wall
(2 m cells, ``wall_count_range_m`` 45) 4.73, 3 dB 5.09, 3 dB without the range 4.81. Known
start 2.41 without; 1.5 / 3 dB (45 m) 2.48 / 2.54. Cost: 1289-1307 usable APs, 89 x 120 cells
at 2 m: 14 MB of counts, built in 13-14 s per fold with the 45 m range (mean count 4.5: most
pairs are past it and capped at 5), 290-300 s without (mean 3.1); the process peaks at about
1.2 GB during the build (150 MB without the term). Not tried: a calibration fitting ref and
exponent with the count term (today's fit absorbs the average loss).

Issue 14, the evidence of the early scans, measured; nothing adopted (F1 folds 0-1; scratch
scripts, not repo commands). Per scan, each source's log-likelihood on 20,000 points uniform
over the free cells plus the true position (the waypoints interpolated at the scan), at the first
10 placeable scans of each walk inside the waypoints' span (377 scans): the log density at the
truth (nats per m^2; uniform over the free area -9.1) and the error of the ``mode_mean`` of that
evidence alone. Fingerprint density -5.94 (8.5 m, median 6.2); dB model, std x 4 -6.62 (7.9),
x 2 -5.97 (7.2), x 6 -7.26; their product as the start uses it (density + dB x 4) -5.69 (6.9 m,
median 4.9), the best of eleven weightings -5.65 (the density at power 0.5). First 5 scans (211):
all mapped readings or the strongest 15 instead of 30, std x 3-8, the product -5.46 to -5.55
(-5.46 as used); a fingerprint density over -100 / -90 / -85 dBm fills, linear-power vectors,
softmax weights over 10-60 neighbours, 5 / 20 neighbours, 2 / 4 m kernels: -5.87 to -6.10
against -5.94 (linear power -6.25 or worse). So one scan places the phone about 6.5-7 m off
(mean; median 5) whatever the weighting, as the filter's first waypoint after the start (6.6 m).
In the filter (PF, seeds 0-2 as above, 4.73 m, known start 2.41): a detection term (per usable AP
heard or not in the scan, P(heard | the map's level) binned on the survey's scans: 7 % at -90 to
-80 dBm, 26 % at -80 to -70, 64 % at -70 to -60, 85-90 % above; summed over the map's APs, at a
power) adds at most 0.06 nats on the first 5 scans (power 0.03) and makes seed 0 worse, 4.69 ->
4.96; the dB std 4x, then 6x after 10 / 20 updates: 4.77 / 4.76; the cloud's weighted geometric
median as the estimate 4.69 (known 2.42); softmax neighbour weights ``exp(-(d - d_min) / T)``
(signal distance d, dB) in the density, 10 neighbours, T 3 / 5 / 8 dB: 4.79 / 4.66 / 4.71 (30
neighbours, T 10: 4.73): lower on each seed at 5 (by 0.04-0.09) but not at 3 or 8, a narrow dip,
not adopted. By waypoint after the start (n 43, 43, 38, 32, 31, 24,
then 71 later): unknown 6.60, 5.09, 4.64, 4.62, 5.17, 5.04, 3.17 m; known 1.57, 2.06, 2.40, 2.51,
2.76, 2.88, 2.80. The first is a median 3.7 s in with one placeable scan before it, the second
12 s with five. Were every waypoint from the second on at the known start's error, the mean
would be 3.18 m; from the third on, 3.64: the 3.5 m target needs the walk's first ~12 s of
scans to place it about as well as a tapped start, which these scans' evidence does not. Fused
with the true motion between them (an oracle PDR: each scan's evidence at the candidate moved
by the walk's true displacement; no walls), the first k placeable scans weighed as the start
does (the density at power 1, then 0.4; dB x 4) place the k-th scan 5.66 / 5.66 / 5.00 / 4.29 m
off for k = 1 / 3 / 5 / 8 (medians 4.4 / 4.4 / 3.6 / 3.1); other weightings (later density power
0.2 / 1, dB power 0.5 / 2) 4.86-5.43 at k = 5 and 4.29-5.53 at k = 8: the filter's 5.09 m at the
second waypoint (five scans in) is what the scans allow even with perfect steps.

Issue 14, BLE beacons (``TYPE_BEACON``) as more early evidence, measured; not adopted, and the
reader still skips them (F1 folds 0-1; scratch scripts /tmp/s8/B/{bound,bound2,run_ble,prox}.py,
not repo commands). The lines: 105 of F1's 106 traces (F2 98 of 102), a median 129 readings per
trace (F2 64), about 5 a second (F2 3), the line's time and the beacon's time column equal (one
clock). One physical beacon is one MAC, not one UUID:major:minor: F1 has 285 MACs but 19 such
ids (9195B3AD-...:0:0 alone covers 235 MACs and 20,617 readings), each MAC under one id. From 2
s before a walk's first waypoint to 12 s after it: a median 52 readings of 16.5 beacons. Per
scan (the first 10 placeable scans of each walk, 377), beacon readings over the W s before the
scan: WKNN (fingerprints at the survey's scan times, the strongest reading per beacon, -100 dBm
fill) 12.5 m off at W = 2 (1 / 4 / 8 s: 18.7 / 11.3 / 9.8; fingerprints every 0.5 s: 10.2 at 2
s) against WiFi WKNN's 7.06; WiFi and beacon distances summed (beacons' at weight 0.5-8): 6.96-7.22.
Calibrated like APs (``fit_apmap`` on the survey's beacon readings at interpolated positions:
132-136 of 278 beacons usable, residual std 5.2 dB, exponent 1.9-2.0) and scored as above (log
density at the truth, nats per m^2; the window's mean per beacon, std x 2): the beacons alone
-7.21 (17.2 m; W 1 / 4 s -7.55 / -6.92, std x 1 / 4 -7.00 / -8.00) against the fingerprint
density's -5.95 and WiFi's dB model's -6.27; added to the start's product (density + WiFi dB,
-5.64, 7.35 m) -5.60 to -5.91 (6.42-7.00 m) over W 1-4 s and std x 1-4. A held-out walk's
readings of -60 dBm or more are a median 5.7 m (p90 11.9) from their beacon's fitted position,
-70 to -65 dBm 7.5 m (p90 14.8): not local enough to pin a start. In the filter (PF, seeds 0-2
as above; 4.73 m unknown, 2.41 known, reproduced), the beacons' window means as their own dB
update per window of W s (their std scaled apart from WiFi's): unknown W 2 s, std x 2 / 4 / 6 /
8: 4.73 / 4.65 / 4.72 / 4.73; W 1 / 4 s at x 4: 4.64 / 4.71; the window before each WiFi scan
joined to that scan's update, W 2 / 4 s: 4.65 / 4.72; seeds 3-5, 4.68 without, 4.58 (W 1) and
4.61 (W 2). The first waypoint after the start stays 6.5-6.7 m off. Known start, W 2 s, x 4 / 6
/ 10: 2.39 / 2.37 / 2.40. So the beacons add about 0.1 m to an unknown start, short of the 0.3 m
that would pay for a reader, a calibration and a second radio in the filter.

Issue 14, the magnetic field (``TYPE_MAGNETIC_FIELD``, calibrated, 50 Hz) as evidence for the
unknown start: it paid on F1 folds 0-1 and failed the full table, so it is **not adopted**
(the code stays, off: ``build_survey(..., magnetic=True)`` turns it on). F1 folds 0-1 (PF,
1000 x 10 particles, seeds 0-2 as above: 4.73 m,
known 2.41; scratch scripts /tmp/s8/M/{mapq,mapq2,mapq3,rep,rep2,self,bound,bound_local,
run_mag,run_repo}.py, not repo commands). Every F1 trace is one phone model (OPPO PBCM10), yet
the walks' median magnitudes span 33-62 uT (mean 44, std 5.4) and the hard-iron estimates
(the uncalibrated lines' bias columns) differ between walks by 5-25 uT per axis: the
calibration differs walk to walk. The map (kernel regression of the survey folds' samples at
positions interpolated between waypoints) predicts a held-out walk's magnitude hardly better
than a constant: residual std 6.2-6.6 uT against the field's 7.2 (1-2 m kernels); with each
walk's median removed 5.8-6.3 against 5.6; also a per-walk cos / sin heading term removed
4.1-5.0 against 4.2-4.4; the 33 walks whose heading term is under 3 uT alone 3.4-4.1 against
3.2-4.2. Samples of two walks under 0.3 m apart differ by 6.8-7.1 uT (std; random pairs 8.0-
10.3), a walk's own revisits (over 10 s apart, same direction) by a MAD of 3.5 (random 4.8).
The evidence of a walk's first 12 s (oracle motion, 0.5-2 s windows) scores at best -8.6 nats
per m^2 at the truth over the floor (uniform -9.06, the WiFi start's -5.64; overconfident
settings far worse) and -4.87 within 10 m of it (uniform there -5.02). Yet in the filter it
pays: each 1 s window's mean magnitude weighed (``FilterBase.weigh``) by the map at the
particle, Gaussian (5 uT), the offset marginalised per particle (10 uT prior; the state
follows resampling through ``ancestry``), the survey's field variance added where no survey
passed (a scratch copy of the loop): unknown start 4.73 -> 4.33 m (median 3.40 -> 2.88); std 4
/ 7 uT (7 with a 5 uT prior) 4.39 / 4.36; prior 30 / 100 uT 4.32 / 4.31; kernel 1 / 3 m 4.46 /
4.32; power 0.3 / 1.5 4.39 / 4.39; 2 s windows (std 4) 4.38; 0.5 s (1 m kernel, power 0.5)
4.43; only the walk's first 20 / 40 / 80 s 4.42 / 4.28 / 4.33 (the whole walk kept: simpler).
The magnitudes do it, not the coverage term: the same windows shuffled within the walk,
reversed, or all set to the survey's mean give 5.14 / 5.97 / 5.26 m. A known start gets worse
with it, 2.41 -> 2.54-2.87 (std 5-7, power 0.5-1), so it weighs none. In this module (the
windows of runtime/magmap.py, the map from 10 Hz samples): unknown 4.73 -> 4.38 m (median
3.00; seeds 3-5 4.68 -> 4.30), FastSLAM 4.74 -> 4.36, known unchanged (2.41). By waypoint
after the start: 6.58, 4.63, 4.30, 4.12, 4.54, 3.86, later 3.17 m (without: 6.60, 5.09, 4.64,
4.62, 5.17, 5.04, 3.17): the first, one scan in, stays where the scans put it; from the second
on the walk is placed better; 24 of the 43 walks gain (up to 3.5 m), 19 lose (up to 1.4 m).
All folds (trace_table with the map on, one seed; docs/results/phones is the table without):
F1 PF 4.50 -> 4.51 m (median 3.45 -> 3.17), FastSLAM 4.47 -> 4.51; F2, the clean test, PF 4.36
-> 4.72, FastSLAM 4.79 -> 7.14 (medians 2.56 -> 2.55, 2.58 -> 2.80); known rows unchanged. F2
again, all folds, PF, seeds 0 / 1 as above (scratch /tmp/s8/M/allfolds.py): 4.33 -> 7.41 and
4.22 -> 4.75 m (medians 2.61 -> 2.84, 2.33 -> 2.46): three walks that the scans alone keep
within 7-40 m lock 70-86 m off (5dda4035, 5dda4036, 5dda5a8b), while the far walks it rescues
gain less (5dda5265 20.1 -> 6.4). The magnitude's evidence is weak and overconfident where a
walk's calibration is off: it helps the typical walk (the F1 medians) and makes more far
locks, which the means (and the targets) count. A second variant, chosen on F1 folds 0-1 by
asking also that the same evidence not hurt a known start there (scratch copy of the loop,
seeds 0-2; known / unknown): std 5 uT 2.73 / 4.33, Student-t (4 or 2 dof) 2.79 / 4.34, power
0.3 (t, 4) 2.43 / 4.41, std 10 2.44 / 4.39, std 10 with a 5 uT prior 2.43 / 4.38, std 15 2.34 /
4.48 (short of 0.3 m), 2 s windows at std 10 2.39 / 4.50. Std 10 with the 5 uT prior, the full
table's unknown rows (map on, scratch output; F2 run a second time for this direction, so no
longer untouched by it): F1 PF 4.50 -> 4.42, FastSLAM 4.47 -> 4.35; F2 PF 4.36 -> 6.48,
FastSLAM 4.79 -> 5.14. Not adopted either.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from deeplocnet.experiments.smoothing import trace_back
from deeplocnet.runtime.apmap import APMap
from deeplocnet.runtime.fingerprints import (  # noqa: F401 - the unknown start's density, declared there
    FP_LATER_POWER,
    FP_NEIGHBOURS,
    FP_OUTLIER,
    FP_SCANS,
    FP_STD_M,
    Fingerprints,
    StartDensity,
    start_area_m2,
)
from deeplocnet.runtime.phone import (  # noqa: F401 - the phone filter's settings, declared once there
    AP_STD_M,
    DB_DOF,
    DB_STD_SCALE,
    HEADING_STD,
    INITIAL_HEADING_STD,
    INITIAL_SCALE_STD,
    MAX_APS_PER_SCAN,
    MIN_DB_STD,
    MODE_CELL_M,
    MODE_RADIUS_M,
    MOTION_STD_M,
    START_STD_M,
    UNKNOWN_DB_STD_SCALE,
    WALL_PENALTY,
    filter_kwargs,
    filter_options,
    mode_mean,
    one_per_radio,
    radio_groups,
    strongest,
)

ALGOS = ("pf", "fastslam")
# the unknown start (see the docstring): particles, and the fingerprint density of its first scans
UNKNOWN_PARTICLE_FACTOR = 10   # x n_particles: the cloud starts over the whole walkable floor
# the unknown start's magnetic evidence (runtime/magmap.py; chosen on F1 folds 0-1, see the docstring)
MAG_WINDOW_S = 1.0      # s: one magnitude reading (the window's mean) a second
MAG_STD_UT = 5.0        # uT: a window's misfit to the map where the survey passed
MAG_OFFSET_STD_UT = 10.0  # uT: the phone's calibration offset to the survey's, marginalised


def start_density(fps: Fingerprints, trace: Any, area_m2: float) -> StartDensity:
    """The unknown start's :class:`StartDensity` for each scan of ``trace`` (its fresh readings)."""
    q = trace.wifi.matrix(fps.vocab, fresh_only=True) if trace.wifi.n_scans else np.zeros((0, 0))
    return StartDensity(fps, q, area_m2)


def make_filter(amap: APMap, *, algo: str, floor_map: Any | None, bounds: NDArray[np.float64],
                start_xy: NDArray[np.float64] | None, n_particles: int,
                rng: np.random.Generator) -> Any:
    """A ParticleFilter or FastSLAM over ``amap`` (usable APs only), set up as the module says
    (``start_xy`` None: the unknown start, with ``UNKNOWN_DB_STD_SCALE``)."""
    from deeplocnet.runtime.fastslam import FastSLAM
    from deeplocnet.runtime.particle_filter import ParticleFilter

    if algo not in ALGOS:
        raise ValueError(f"algo == {algo!r}, must be one of {', '.join(ALGOS)}")
    kw = filter_kwargs(amap, floor_map=floor_map, bounds=bounds, start_xy=start_xy,
                       n_particles=n_particles, seed=rng)
    if algo == "fastslam":
        return FastSLAM(amap.positions, ap_std=AP_STD_M, **kw)
    return ParticleFilter(amap.positions, **kw)


def filter_track(trace: Any, steps: NDArray[np.float64], survey: Any, *, algo: str, start: str,
                 start_xy: NDArray[np.float64] | None, n_particles: int, rng: np.random.Generator,
                 smooth: bool = False) -> tuple[Any, Any | None]:
    """Track one trace (module docstring): the online ``experiments.traces.Track`` and, with
    ``smooth``, the smoothed one (None without): at every event the particles that the final
    cloud descends from (``mark_ancestry`` / ``ancestry``), their ``mode_mean`` under the final
    weights. The smoothed track uses the whole trace, so it is no online estimate.

    ``start_xy``: the first waypoint (known start), ignored with an unknown start.
    """
    from deeplocnet.experiments.traces import Track

    amap = survey.amap.select(survey.amap.usable)
    known = start == "known"
    t0 = float(trace.waypoints[0, 0])
    area = start_area_m2(survey.floor_map, survey.bounds)
    fpd = None if known or survey.wknn is None else start_density(survey.wknn, trace, area)
    flt = make_filter(amap, algo=algo, floor_map=survey.floor_map, bounds=survey.bounds,
                      start_xy=start_xy if known else None, rng=rng,
                      n_particles=n_particles if known else n_particles * UNKNOWN_PARTICLE_FACTOR)
    t_scan = np.asarray(trace.wifi.t, dtype=np.float64)
    z = trace.wifi.matrix(amap.bssids, fresh_only=True) if t_scan.size else np.zeros((0, amap.n_aps))
    z = strongest(one_per_radio(z, radio_groups(amap.bssids, amap.freq_mhz)), MAX_APS_PER_SCAN)
    has = np.isfinite(z).any(axis=1)
    if fpd is not None:
        has |= fpd.placeable
    scans = np.flatnonzero(has & ((t_scan >= t0) if known else True))
    st = steps[steps[:, 0] > t0] if known else steps
    # the unknown start's magnetometer windows (kind 2; none without the survey's magnetic map)
    mag = None if known else _mag_events(trace, survey, flt.n_particles)
    mt = mag[0] if mag is not None else np.zeros(0)
    # merge: (time, kind, index); a scan at the same time as a step comes after it, a window last
    ev_t = np.concatenate([st[:, 0], t_scan[scans], mt])
    ev_kind = np.concatenate([np.zeros(st.shape[0], np.intp), np.ones(scans.size, np.intp),
                              np.full(mt.size, 2, np.intp)])
    ev_idx = np.concatenate([np.arange(st.shape[0]), scans, np.arange(mt.size)])
    order = np.lexsort((ev_kind, ev_t))
    out_t = np.empty(order.size + 1)
    out_xy = np.empty((order.size + 1, 2))
    hist = np.empty((order.size + 1 if smooth else 0, flt.n_particles, 2))
    parent = np.empty((hist.shape[0], flt.n_particles), dtype=np.intp)
    fp_scans = [] if fpd is None else np.flatnonzero(fpd.placeable)[:FP_SCANS].tolist()
    first_fp = fp_scans[0] if fp_scans else -1
    later_fp = set(fp_scans[1:])
    out_t[0] = t0 if known else (float(ev_t[order[0]]) if order.size else t0)
    fixed = known           # an unknown start has no estimate before its first scan (NaN rows)
    for i in range(order.size + 1):
        if i > 0:
            flt.mark_ancestry()
            e, j = order[i - 1], ev_idx[order[i - 1]]
            if ev_kind[e] == 0:
                flt.predict_step(float(st[j, 1]), float(st[j, 2]))
            elif ev_kind[e] == 1:
                if fpd is not None and j == first_fp:   # the cloud over the floor, weighed on arrival
                    flt.weigh(fpd.log_density(j, flt.particles[:, :2]))
                    fixed = True
                if np.isfinite(z[j]).any():
                    flt.update(z[j])
                    fixed = True
                if fpd is not None and j in later_fp:
                    flt.weigh(FP_LATER_POWER * fpd.log_density(j, flt.particles[:, :2]))
            elif mag is not None:
                flt.weigh(mag[2].log_likelihood(flt.particles[:, :2], float(mag[1][j])))
            if mag is not None:
                mag[2].follow(flt.ancestry)   # the offset state follows any resampling
            out_t[i] = ev_t[e]
        out_xy[i] = mode_mean(flt.particles[:, :2], flt.w) if fixed else np.nan
        if smooth:
            hist[i] = flt.particles[:, :2]
            parent[i] = flt.ancestry
    if not smooth:
        return Track(out_t, out_xy), None
    return Track(out_t, out_xy), Track(out_t.copy(), trace_back(hist, parent, flt.w, mode_mean))


def _mag_events(trace: Any, survey: Any, n_particles: int) -> tuple[Any, Any, Any] | None:
    """The trace's magnetometer windows (end times, mean magnitudes) and a ``MagEvidence`` on the
    survey's magnetic map, or None without a map or samples."""
    from deeplocnet.runtime.magmap import MagEvidence, window_magnitude

    mm = getattr(survey, "magmap", None)
    m = np.asarray(getattr(trace, "magnet", np.zeros((0, 5))), dtype=np.float64)
    if mm is None or m.ndim != 2 or m.shape[0] == 0 or m.shape[1] < 4:
        return None
    t_end, y = window_magnitude(m[:, 0], m[:, 1:4], window_s=MAG_WINDOW_S)
    if t_end.size == 0:
        return None
    return t_end, y, MagEvidence(mm, n_particles=n_particles, std_ut=MAG_STD_UT,
                                 offset_std_ut=MAG_OFFSET_STD_UT)


