#!/usr/bin/env bash
# The figures of docs/results/mixed_precision/report.md, from the runs and evaluations of its commands:
#   RUNS  run_online.py's folders (epi_fp32_s0, epi_bf16_s0, epi_bf16_6000_s1)
#   EVAL  queue.sh's evaluations on 910001-910060 (and epi_bf16_6000_s1_003000 / _006000)
#   bash docs/results/mixed_precision/collect.sh RUNS EVAL
set -e
RUNS=$1; EVAL=$2; D=docs/results/mixed_precision; PY=.venv/bin/python; H60=docs/results/held_out_60/metrics
source docs/results/lib.sh
NAMES=(epi_fp32_s0 epi_bf16_s0 epi_bf16_6000_s1_003000 epi_bf16_6000_s1_004500 epi_bf16_6000_s1_006000)
{
  echo "# Paired differences on the 60 held-out scenes (docs/results/online96/paired.py), success and clearing in points"
  echo
  pair "bf16 s0 - float32 s0 (same seed, same code)" $EVAL/epi_bf16_s0 $EVAL/epi_fp32_s0
  pair "float32 s0 - offline MV (shipped)" $EVAL/epi_fp32_s0 $H60/offline
  pair "bf16 s0 - offline MV (shipped)" $EVAL/epi_bf16_s0 $H60/offline
  pair "both s0 runs - offline MV (shipped)" $EVAL/epi_fp32_s0,$EVAL/epi_bf16_s0 $H60/offline
  pair "both s0 runs - labels" $EVAL/epi_fp32_s0,$EVAL/epi_bf16_s0 $H60/labels_v
  pair "both s0 runs - the five earlier runs (docs/results/held_out_60), scene means" \
      $EVAL/epi_fp32_s0,$EVAL/epi_bf16_s0 $H60/epi_frames_s0,$H60/epi_frames_s1,$H60/epi_frames_s2,$H60/epi_ens_s0,$H60/epi_ens_s1
  for n in 003000 004500 006000; do
    pair "6000-step bf16 s1 at $n - offline MV (shipped)" $EVAL/epi_bf16_6000_s1_$n $H60/offline
  done
  pair "6000-step bf16 s1: 6000 - 3000 steps" $EVAL/epi_bf16_6000_s1_006000 $EVAL/epi_bf16_6000_s1_003000
  true
} > $D/paired.md
RUNS_ARGS=("offline MV (shipped)=$H60/offline" "epistemic adaptive, float32 s0=$EVAL/epi_fp32_s0"
           "epistemic adaptive, bf16 s0=$EVAL/epi_bf16_s0"
           "bf16 s1, cosine over 6000 steps: 3000=$EVAL/epi_bf16_6000_s1_003000"
           "bf16 s1: 4500=$EVAL/epi_bf16_6000_s1_004500" "bf16 s1: 6000=$EVAL/epi_bf16_6000_s1_006000"
           "epistemic adaptive, the five earlier runs=$H60/pooled/epi"
           labels=$H60/labels_v oracle=$H60/oracle random=$H60/random)
$PY docs/results/twin/make_report.py --runs "${RUNS_ARGS[@]}" --out $D
$PY docs/results/held_out_60/plot_headline.py $D/headline.png "${RUNS_ARGS[@]}"
keep_metrics $D $EVAL "${NAMES[@]}"
keep_runs $D $RUNS epi_fp32_s0 epi_bf16_s0 epi_bf16_6000_s1
