#!/usr/bin/env bash
# Regenerates every number and figure in docs/RESULTS.md (over 20 minutes on 2 cores, the phone table ~17).
# Run from the repo root:  bash docs/results/make_results.sh      (MODEL=path.npz to override)
set -euo pipefail
L=../shared/data/layouts
D=../shared/data/name-building
M=${MODEL:-default}
OUT=docs/results
OFFICE=(--layout "$L/TA-Office.lay" --ini "$L/TA-Office.ini")

# Table II grid, paper preset (Table III parameters), 50 trials, 3000 particles, + the mix mode
deeplocnet experiments "${OFFICE[@]}" --trials 50 --seed 1 --model "$M" --out "$OUT"
# sc with one dn per AP and scan shared by the particles (the default draws per pair, as Algorithm 1)
deeplocnet experiments "${OFFICE[@]}" --modes sc --trials 50 --seed 1 --model "$M" --nlos-draw per_ap \
    --no-plots --out "$OUT/sc_per_ap"
# the realistic preset: unknown start, drifting odometry, a scan every 5 steps, AP prior within 0.8 m;
# its filter (issue 13): the layout's walls, the pose state, the dB likelihood, the sensing-range evidence
deeplocnet experiments "${OFFICE[@]}" --preset realistic --dim 2 --trials 50 --seed 1 --model "$M" \
    --out "$OUT/realistic"
# the same walks under the former realistic filter (no map, no pose, range likelihood)
deeplocnet experiments "${OFFICE[@]}" --preset realistic-nomap --dim 2 --trials 50 --seed 1 --model "$M" \
    --out "$OUT/realistic_nomap"
# the same walks with the multi-wall dB term (3 dB per wall; measured, not adopted)
deeplocnet experiments "${OFFICE[@]}" --preset realistic-walls --dim 2 --trials 50 --seed 1 --model "$M" \
    --no-plots --out "$OUT/realistic/wall_term"
# the realistic filter's parts removed one at a time (PF-HC / PF-SC, the same walks; shipped model)
python docs/results/realistic_ablation.py > "$OUT/realistic/ablation.md"
# why FastSLAM trails the PF there and Luebbers trails the Office (the prior map; the unknown start)
python docs/results/realistic_diagnosis.py > "$OUT/realistic/diagnosis.md"
# the same with odometry noise added to the step fed (the authors feed the true step)
deeplocnet experiments "${OFFICE[@]}" --trials 50 --seed 1 --model "$M" --odometry-noise \
    --out "$OUT/odometry_noise"
# and with a physical likelihood std (4 m, about the simulator's LOS ranging spread)
deeplocnet experiments "${OFFICE[@]}" --trials 50 --seed 1 --model "$M" --odometry-noise --measurement-std 4,4 \
    --no-plots --out "$OUT/physical"
# the three readings of the paper's measurement noise
python -m deeplocnet.experiments.extra sz-study "${OFFICE[@]}" --trials 30 --model "$M" --out "$OUT"
# real trial 1: every mode, 10 seeds, three ranging models; figure
python -m deeplocnet.experiments.extra replay --data "$D" --seeds 10 --model "$M" --out "$OUT"
deeplocnet replay --aps "$D/aps.csv" --wifi "$D/trial1/wifi.csv" --odom "$D/trial1/odom.csv" \
    --ground-truth "$D/trial1/ground_truth.csv" --preset paper --algo fastslam --mode sc --seed 0 --model "$M" \
    --json > "$OUT/replay_trial1_fs_sc.json"
# real trial 1 with the real-data defaults, without and with the floor map (issue 13), 10 seeds
python -m deeplocnet.experiments.real_trial --data "$D" --seeds 10 --model "$M" --out "$OUT/real_trial"
# ... with hc dropping its NLOS calls (the former default), and where the unfitted branch lost
python -m deeplocnet.experiments.real_trial --data "$D" --seeds 10 --model "$M" --hc-nlos drop \
    --out "$OUT/real_trial/hc_drop"
# trial 1 walked backwards or one fresh scan fewer, former and current defaults (~15 min)
python docs/results/real_trial/variants.py --data "$D" > "$OUT/real_trial/variants.md"
# phone traces of the two ILC 2020 floors, 5 folds, known and unknown start (issue 14; ~2 + 6-7 min per floor)
I=../shared/data/ilc2020/site1
python -m deeplocnet.experiments.trace_table --floor "$I/F1" --floor "$I/F2" --folds 5 --seed 0 --out "$OUT/phones"
# the same with the AP map and fingerprints from 5, 10, 20 or all survey walks (known start; ~7 min)
python -m deeplocnet.experiments.survey_sweep --floor "$I/F1" --floor "$I/F2" --sizes 5 10 20 all \
    --out "$OUT/phones_survey"
# the demo, as a user runs it
start=$(date +%s.%N)
deeplocnet demo --model "$M" --out "$OUT/demo.png" > "$OUT/demo.txt" 2>/dev/null || echo "demo exit status $?" >> "$OUT/demo.txt"
echo "wall time of 'deeplocnet demo' (process start to exit): $(echo "$(date +%s.%N) - $start" | bc) s" >> "$OUT/demo.txt"
# paired comparisons on the same 50 trials
python -m deeplocnet.experiments.extra paired --table "$OUT/table2.json" --a mix --b sc --out "$OUT"
python -m deeplocnet.experiments.extra paired --table "$OUT/table2.json" --a hc --b sc --out "$OUT"
python -m deeplocnet.experiments.extra paired --table "$OUT/odometry_noise/table2.json" --a mix --b sc \
    --out "$OUT/odometry_noise"
python -m deeplocnet.experiments.extra paired --table "$OUT/physical/table2.json" --a mix --b sc \
    --out "$OUT/physical"
# mix with the learned NLOS range density (the mix cells only), paired against the fixed q above
for pre in "paper:.:" "odometry_noise:odometry_noise:--odometry-noise" \
           "physical:physical:--odometry-noise --measurement-std 4,4" \
           "realistic:realistic_nomap:--preset realistic-nomap --dim 2"; do   # the former filter
    IFS=: read -r name ref opts <<< "$pre"
    # shellcheck disable=SC2086
    deeplocnet experiments "${OFFICE[@]}" --modes mix --trials 50 --seed 1 --model "$M" --nlos-model learned \
        $opts --no-plots --out "$OUT/mix_learned/$name"
    python -m deeplocnet.experiments.extra paired --table "$OUT/mix_learned/$name/table2.json" \
        --table-b "$OUT/$ref/table2.json" --a mix --b mix --names learned,fixed --out "$OUT/mix_learned/$name"
    python -m deeplocnet.experiments.extra paired --table "$OUT/mix_learned/$name/table2.json" \
        --table-b "$OUT/$ref/table2.json" --a mix --b sc --names learned-mix,sc --out "$OUT/mix_learned/$name"
done
bash docs/results/mix_learned/replay_trial1.sh > "$OUT/mix_learned/replay_trial1.txt"
# and paste the tables into docs/RESULTS.md (between its BEGIN/END markers)
python -m deeplocnet.experiments.extra splice --doc docs/RESULTS.md --out "$OUT"
