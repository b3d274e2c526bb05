#!/usr/bin/env bash
# Real trial 1, mix with the fixed vs the learned NLOS range density: 10 seeds per cell, the
# defaults of docs/results/replay_trial1.md otherwise. Run from the repo root:
#   bash docs/results/mix_learned/replay_trial1.sh > docs/results/mix_learned/replay_trial1.txt
set -euo pipefail
D=../shared/data/name-building
for tx in 0 15 20; do for algo in pf fastslam; do for nm in fixed learned; do
  echo -n "$tx $algo $nm"
  for s in $(seq 0 9); do
    deeplocnet replay --aps $D/aps.csv --wifi $D/trial1/wifi.csv --odom $D/trial1/odom.csv \
      --ground-truth $D/trial1/ground_truth.csv --preset paper --algo $algo --mode mix --tx-power $tx --seed $s \
      --nlos-model $nm --json | python -c "import json, sys; print('', json.load(sys.stdin)['ate_m'], end='')"
  done
  echo
done; done; done | python -c "
import sys
import numpy as np
from deeplocnet.experiments.extra import paired_difference
rows = {}
for line in sys.stdin:
    tx, algo, nm, *v = line.split()
    rows[(tx, algo, nm)] = np.array(v, dtype=float)
print('ATE Sim(2) in m, mean +- std over seeds 0-9; learned - fixed paired by seed, 95 % bootstrap CI')
print('| P_tx | cell | fixed | learned | learned - fixed (95 % CI) | seeds where learned < fixed |')
print('|---|---|---|---|---|---|')
for (tx, algo, nm), a in rows.items():
    if nm != 'learned':
        continue
    b = rows[(tx, algo, 'fixed')]
    d = paired_difference(a, b, np.random.default_rng(0))
    lo, hi = d['ci95']
    name = 'FS' if algo == 'fastslam' else 'PF'
    print(f'| {tx} dBm | {name}-MIX | {b.mean():.2f} +- {b.std():.2f} | {a.mean():.2f} +- {a.std():.2f} '
          f'| {d[\"mean_diff\"]:+.2f} ({lo:+.2f}, {hi:+.2f}) | {round(10 * d[\"a_better_share\"])} of 10 |')
"
