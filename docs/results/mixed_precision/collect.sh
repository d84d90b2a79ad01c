#!/usr/bin/env bash
# The figures of docs/results/mixed_precision/report.md, from the runs and evaluations of its commands:
#   RUNS  run_online.py's folders (epi_fp32_s0, epi_bf16_s0, epi_bf16_6000_s1, epi_bf16_6000_s2, epi_bf16_6000_s3, epi_bf16_6000_s4)
#   EVAL  queue.sh's evaluations on 910001-910060 (an evaluation kept under metrics/ stands in for its folder)
#   bash docs/results/mixed_precision/collect.sh RUNS EVAL
set -e
RUNS=$1; EVAL=$2; D=docs/results/mixed_precision; PY=.venv/bin/python; H60=docs/results/held_out_60/metrics
source docs/results/lib.sh
NAMES=(epi_fp32_s0 epi_bf16_s0 epi_bf16_6000_s1_003000 epi_bf16_6000_s1_004500 epi_bf16_6000_s1_006000
       epi_bf16_6000_s2_003000 epi_bf16_6000_s2_006000 epi_bf16_6000_s3_003000 epi_bf16_6000_s3_004500
       epi_bf16_6000_s3_006000 color_blind_6000_s3_006000 epi_bf16_6000_s4_003000 epi_bf16_6000_s4_006000
       color_blind_6000_s4_006000)
mkdir -p $EVAL/pooled
for n in 003000 006000; do   # a pool made before (from the episodes, with per-class intervals) is kept
  [ -f $EVAL/pooled/epi_6000_$n/metrics.json ] || \
      $PY docs/results/online96/pool.py $EVAL/pooled/epi_6000_$n $EVAL/epi_bf16_6000_s1_$n $EVAL/epi_bf16_6000_s2_$n > /dev/null
  $PY docs/results/online96/pool.py $EVAL/pooled/epi_6000_3seeds_$n $EVAL/epi_bf16_6000_s1_$n $EVAL/epi_bf16_6000_s2_$n \
      $EVAL/epi_bf16_6000_s3_$n > /dev/null
  [ -f $EVAL/epi_bf16_6000_s4_$n/metrics.json ] && $PY docs/results/online96/pool.py $EVAL/pooled/epi_6000_4seeds_$n \
      $EVAL/epi_bf16_6000_s1_$n $EVAL/epi_bf16_6000_s2_$n $EVAL/epi_bf16_6000_s3_$n $EVAL/epi_bf16_6000_s4_$n > /dev/null
done
S1=$EVAL/epi_bf16_6000_s1; S2=$EVAL/epi_bf16_6000_s2; S3=$EVAL/epi_bf16_6000_s3; S4=$EVAL/epi_bf16_6000_s4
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
  for n in 003000 006000; do
    pair "6000-step bf16 s2 at $n - offline MV (shipped)" ${S2}_$n $H60/offline
  done
  pair "6000-step bf16 s2: 6000 - 3000 steps" ${S2}_006000 ${S2}_003000
  pair "6000-step bf16 s1 + s2 at 6000 - offline MV (shipped)" ${S1}_006000,${S2}_006000 $H60/offline
  pair "6000-step bf16 s1 + s2 at 6000 - labels" ${S1}_006000,${S2}_006000 $H60/labels_v
  pair "6000-step bf16 s1 + s2: 6000 - 3000 steps" ${S1}_006000,${S2}_006000 ${S1}_003000,${S2}_003000
  pair "6000-step bf16 s1 + s2 at 6000 - the 3000-step runs (float32 s0, bf16 s0), scene means" \
      ${S1}_006000,${S2}_006000 $EVAL/epi_fp32_s0,$EVAL/epi_bf16_s0
  for n in 003000 004500 006000; do
    pair "6000-step bf16 s3 at $n - offline MV (shipped)" ${S3}_$n $H60/offline
  done
  pair "6000-step bf16 s3: 6000 - 3000 steps" ${S3}_006000 ${S3}_003000
  pair "6000-step bf16 s3: 6000 - 4500 steps" ${S3}_006000 ${S3}_004500
  pair "6000-step bf16 s1 + s2 + s3 at 6000 - offline MV (shipped)" ${S1}_006000,${S2}_006000,${S3}_006000 $H60/offline
  pair "6000-step bf16 s1 + s2 + s3 at 6000 - labels" ${S1}_006000,${S2}_006000,${S3}_006000 $H60/labels_v
  pair "6000-step bf16 s1 + s2 + s3: 6000 - 3000 steps" ${S1}_006000,${S2}_006000,${S3}_006000 \
      ${S1}_003000,${S2}_003000,${S3}_003000
  pair "6000-step bf16 s1 + s2 + s3 at 6000 - the 3000-step runs (float32 s0, bf16 s0), scene means" \
      ${S1}_006000,${S2}_006000,${S3}_006000 $EVAL/epi_fp32_s0,$EVAL/epi_bf16_s0
  pair "6000-step bf16 s1 + s2 + s3 at 6000 - the five earlier 3000-step runs (docs/results/held_out_60), scene means" \
      ${S1}_006000,${S2}_006000,${S3}_006000 $H60/epi_frames_s0,$H60/epi_frames_s1,$H60/epi_frames_s2,$H60/epi_ens_s0,$H60/epi_ens_s1
  pair "s3 at 6000 on colour-flattened maps - s3 at 6000" $EVAL/color_blind_6000_s3_006000 ${S3}_006000
  pair "6000-step bf16 s4 at 006000 - offline MV (shipped)" ${S4}_006000 $H60/offline
  pair "6000-step bf16 s4: 6000 - 3000 steps" ${S4}_006000 ${S4}_003000
  pair "s4 at 6000 on colour-flattened maps - s4 at 6000" $EVAL/color_blind_6000_s4_006000 ${S4}_006000
  ALL4=${S1}_006000,${S2}_006000,${S3}_006000,${S4}_006000
  pair "6000-step bf16 s1 to s4 at 6000 - offline MV (shipped)" $ALL4 $H60/offline
  pair "6000-step bf16 s1 to s4 at 6000 - labels" $ALL4 $H60/labels_v
  pair "6000-step bf16 s1 to s4 at 6000 - the five earlier 3000-step runs (docs/results/held_out_60), scene means" \
      $ALL4 $H60/epi_frames_s0,$H60/epi_frames_s1,$H60/epi_frames_s2,$H60/epi_ens_s0,$H60/epi_ens_s1
  true
} > $D/paired.md
RUNS_ARGS=("offline MV (shipped)=$H60/offline" "epistemic adaptive, float32 s0=$EVAL/epi_fp32_s0"
           "epistemic adaptive, bf16 s0=$EVAL/epi_bf16_s0"
           "bf16 s1, cosine over 6000 steps: 3000=$EVAL/epi_bf16_6000_s1_003000"
           "bf16 s1: 4500=$EVAL/epi_bf16_6000_s1_004500" "bf16 s1: 6000=$EVAL/epi_bf16_6000_s1_006000"
           "bf16 s2, cosine over 6000 steps: 3000=${S2}_003000" "bf16 s2: 6000=${S2}_006000"
           "6000 steps, s1 + s2=$EVAL/pooled/epi_6000_006000"
           "bf16 s3, cosine over 6000 steps: 3000=${S3}_003000" "bf16 s3: 4500=${S3}_004500" "bf16 s3: 6000=${S3}_006000"
           "6000 steps, s1 + s2 + s3=$EVAL/pooled/epi_6000_3seeds_006000"
           "bf16 s3 at 6000, colour-flattened maps=$EVAL/color_blind_6000_s3_006000")
[ -f ${S4}_006000/metrics.json ] && RUNS_ARGS+=("bf16 s4: 6000=${S4}_006000"
           "6000 steps, s1 to s4=$EVAL/pooled/epi_6000_4seeds_006000"
           "bf16 s4 at 6000, colour-flattened maps=$EVAL/color_blind_6000_s4_006000")
RUNS_ARGS+=(
           "epistemic adaptive, the five earlier runs=$H60/pooled/epi"
           labels=$H60/labels_v oracle=$H60/oracle random=$H60/random)
$PY docs/results/twin/make_report.py --runs "${RUNS_ARGS[@]}" --out $D
$PY docs/results/held_out_60/plot_headline.py $D/headline.png "${RUNS_ARGS[@]}"
keep_metrics $D $EVAL "${NAMES[@]}" pooled/epi_6000_003000 pooled/epi_6000_006000 pooled/epi_6000_3seeds_003000 \
    pooled/epi_6000_3seeds_006000 pooled/epi_6000_4seeds_003000 pooled/epi_6000_4seeds_006000
keep_runs $D $RUNS epi_fp32_s0 epi_bf16_s0 epi_bf16_6000_s1 epi_bf16_6000_s2 epi_bf16_6000_s3 epi_bf16_6000_s4
