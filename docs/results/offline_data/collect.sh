#!/usr/bin/env bash
# The figures of docs/results/offline_data/report.md from its evaluations (EVAL holds run_scenes.py's mv900_bf16_c48)
#   bash docs/results/offline_data/collect.sh EVAL
set -e
EVAL=$1; D=docs/results/offline_data; PY=.venv/bin/python; H60=docs/results/held_out_60/metrics
source docs/results/lib.sh
{
  echo "# Paired differences on the 60 held-out scenes (docs/results/online96/paired.py), success and clearing in points"
  echo
  pair "900 bins, bf16, 48x48 crops - offline MV (shipped: 300 bins, float32, 64x64 crops)" $EVAL/mv900_bf16_c48 $H60/offline
  pair "900 bins, bf16, 48x48 crops - labels" $EVAL/mv900_bf16_c48 $H60/labels_v
  pair "offline MV (shipped) - labels" $H60/offline $H60/labels_v
  true
} > $D/paired.md
RUNS_ARGS=("offline MV (shipped: 300 bins, float32, 64x64 crops)=$H60/offline"
           "offline MV, 900 bins, bf16, 48x48 crops=$EVAL/mv900_bf16_c48"
           labels=$H60/labels_v oracle=$H60/oracle random=$H60/random)
$PY docs/results/twin/make_report.py --runs "${RUNS_ARGS[@]}" --out $D
keep_metrics $D $EVAL mv900_bf16_c48
