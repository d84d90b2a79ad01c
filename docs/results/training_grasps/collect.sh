#!/usr/bin/env bash
# The tables and plot of docs/results/training_grasps/report.md from the replays kept here (replays/<run>.json,
# each written by `replay.py RUNS/<run> replays/<run>.json` from the online run's folder).
#   bash docs/results/training_grasps/collect.sh
set -e
D=docs/results/training_grasps; R=$D/replays
args=()
for s in 8 9 10; do args+=("epistemic-s$s=$R/epi_curve_s$s.json"); done
for s in 8 9 10; do args+=("sac-s$s=$R/sac_curve_s$s.json"); done
for s in 8 9 10 11 12; do args+=("total-s$s=$R/total_curve_s$s.json"); done
args+=("aleatoric-s8=$R/aleatoric_curve_s8.json")
for s in 8 9 10; do args+=("epistemic-min-explore-s$s=$R/mes_s$s.json"); done
for s in 8 9 10; do args+=("epistemic-ratio-2-s$s=$R/d2_s$s.json"); done
for s in 8 9; do args+=("regular-start-epistemic-s$s=$R/ood_epi_s$s.json" "regular-start-sac-s$s=$R/ood_sac_s$s.json"); done
.venv/bin/python $D/tables.py $D "${args[@]}" > /dev/null
