#!/usr/bin/env bash
# The figures of docs/results/centred_curve/report.md: the learning curve of epistemic adaptive from the 14k offline
# policy, every 500 steps, each checkpoint evaluated with the pick centring it carries, on one machine.
#   EVAL  run_scenes.py's evaluations: cc_mv14000 (the start), cc_curve_s<SEED>_<STEP> for each seed and step,
#         labels_v, labels_centred (the references made beside them)
#         cc_aleatoric_s8, cc_total_s8..s11, cc_curve_s8_003000_nostop (session 28, the same AVX-512 kernels), and pin_* (session 28: the same
#         checkpoints again under the AVX2 cap, docs/results/cpu_kernels)
#   RUNS  the online runs' folders (epi_curve_s<SEED>/, with online_summary.json)
#   bash docs/results/centred_curve/collect.sh EVAL RUNS
# Without EVAL (a folder that does not exist) it rebuilds the same tables from the metrics kept here.
set -e
EVAL=$1; RUNS=$2; D=docs/results/centred_curve; P=$D/metrics/pooled; PY=.venv/bin/python
source docs/results/lib.sh
BASES="$EVAL $D/metrics"
SEEDS=(8 9 10); STEPS=(000500 001000 001500 002000 002500 003000)
H60=docs/results/held_out_60/metrics
if [ -d "$EVAL" ]; then
  names=(cc_mv14000 labels_v labels_centred)
  for s in "${SEEDS[@]}"; do for st in "${STEPS[@]}"; do names+=(cc_curve_s${s}_$st); done; names+=(cc_sac_s$s); done
  names+=(cc_aleatoric_s8 cc_total_s8 cc_total_s9 cc_total_s10 cc_total_s11 cc_curve_s8_003000_nostop pin_mv14000 pin_epi14k pin_aleatoric_s8 pin_total_s8)
  for s in "${SEEDS[@]}"; do names+=(pin_curve_s${s}_000500 pin_curve_s${s}_003000 pin_sac_s$s); done
  keep_metrics $D $EVAL "${names[@]}"
  keep_runs $D $RUNS $(for s in "${SEEDS[@]}"; do echo epi_curve_s$s sac_curve_s$s; done) aleatoric_curve_s8 total_curve_s8 total_curve_s9 total_curve_s10 total_curve_s11
fi
START=$(found cc_mv14000)
mkdir -p $P
for st in "${STEPS[@]}"; do pool curve_$st "$(found $(for s in "${SEEDS[@]}"; do echo cc_curve_s${s}_$st; done))"; done
LAST=$(found $(for s in "${SEEDS[@]}"; do echo cc_curve_s${s}_003000; done))
SAC=$(found $(for s in "${SEEDS[@]}"; do echo cc_sac_s$s; done))
pool sac "$SAC"
mapfile -t REFS < <(opt "heuristic labels" "$(found labels_v)"; opt "labels, centred" "$(found labels_centred)"
    opt "oracle (session 21's machine)" $H60/oracle; opt "random (session 21's machine)" $H60/random)
$PY docs/results/online_curve/make_report.py --offline $START --curve "epistemic adaptive, $(seeds $LAST) pooled=$P/curve" \
    $(for s in "${SEEDS[@]}"; do [ -n "$(found cc_curve_s${s}_003000)" ] && echo --curve "s$s=$D/metrics/cc_curve_s$s"; done) \
    --refs "${REFS[@]}" --out $D > /dev/null
{
  echo "# Paired differences on the 60 held-out hard scenes (docs/results/online96/paired.py), success and clearing in points"
  echo
  prev=$START
  for st in "${STEPS[@]}"; do
    cur=$(found $(for s in "${SEEDS[@]}"; do echo cc_curve_s${s}_$st; done))
    pair "$((10#$st)) steps - the start ($(seeds $cur))" "$cur" "$START"
    pair "$((10#$st)) steps - the checkpoint before" "$cur" "$prev"
    [ -n "$cur" ] && prev=$cur
  done
  for s in "${SEEDS[@]}"; do
    prev=$START
    for st in "${STEPS[@]}"; do
      cur=$(found cc_curve_s${s}_$st); pair "s$s: $((10#$st)) steps - the checkpoint before" "$cur" "$prev"; [ -n "$cur" ] && prev=$cur
    done
  done
  pair "sac ($(seeds $SAC)), 3000 steps - the start" "$SAC" "$START"
  pair "epistemic adaptive - sac, 3000 steps (scene means)" "$LAST" "$SAC"
  pair "3000 steps - the labels" "$LAST" "$(found labels_v)"
  pair "3000 steps - the labels, centred" "$LAST" "$(found labels_centred)"
  pair "the start - the labels" "$START" "$(found labels_v)"
  ALE=$(found cc_aleatoric_s8); TOT=$(found cc_total_s8 cc_total_s9 cc_total_s10 cc_total_s11)
  pair "aleatoric adaptive (s8), 3000 steps - the start" "$ALE" "$START"
  pair "total adaptive ($(seeds $TOT)), 3000 steps - the start" "$TOT" "$START"
  pair "total adaptive - sac, 3000 steps (scene means)" "$TOT" "$SAC"
  pair "epistemic adaptive s8, no stop rule (min_grasp_q 0) - with it" "$(found cc_curve_s8_003000_nostop)" "$(found cc_curve_s8_003000)"
  pair "epistemic adaptive - aleatoric adaptive, 3000 steps (scene means)" "$LAST" "$ALE"
  pair "epistemic adaptive - total adaptive, 3000 steps (scene means)" "$LAST" "$TOT"
  echo
  echo "Under the AVX2 cap (session 28, the same checkpoints; docs/results/cpu_kernels):"
  echo
  PSTART=$(found pin_mv14000)
  P500=$(found $(for s in "${SEEDS[@]}"; do echo pin_curve_s${s}_000500; done))
  P3000=$(found $(for s in "${SEEDS[@]}"; do echo pin_curve_s${s}_003000; done))
  PSAC=$(found $(for s in "${SEEDS[@]}"; do echo pin_sac_s$s; done))
  pair "AVX2: 500 steps - the start ($(seeds $P500))" "$P500" "$PSTART"
  pair "AVX2: 3000 steps - the start ($(seeds $P3000))" "$P3000" "$PSTART"
  pair "AVX2: 3000 steps - 500 steps" "$P3000" "$P500"
  pair "AVX2: sac ($(seeds $PSAC)) - the start" "$PSAC" "$PSTART"
  pair "AVX2: epistemic adaptive - sac, 3000 steps (scene means)" "$P3000" "$PSAC"
  pair "AVX2: aleatoric adaptive (s8) - the start" "$(found pin_aleatoric_s8)" "$PSTART"
  pair "AVX2: total adaptive (s8) - the start" "$(found pin_total_s8)" "$PSTART"
  pair "AVX2: epistemic adaptive - aleatoric adaptive (scene means)" "$P3000" "$(found pin_aleatoric_s8)"
  pair "AVX2: epistemic adaptive - total adaptive (scene means)" "$P3000" "$(found pin_total_s8)"
  echo
  echo "Both evaluations of each checkpoint (AVX-512 and AVX2) as repeats, scene means:"
  echo
  B500=$(found $(for s in "${SEEDS[@]}"; do echo pin_curve_s${s}_000500 cc_curve_s${s}_000500; done))
  B3000=$(found $(for s in "${SEEDS[@]}"; do echo pin_curve_s${s}_003000 cc_curve_s${s}_003000; done))
  BSAC=$(found $(for s in "${SEEDS[@]}"; do echo pin_sac_s$s cc_sac_s$s; done))
  BSTART=$(found pin_mv14000 cc_mv14000); BALE=$(found pin_aleatoric_s8 cc_aleatoric_s8)
  pair "both: 500 steps - the start" "$B500" "$BSTART"
  pair "both: 3000 steps - the start" "$B3000" "$BSTART"
  pair "both: sac - the start" "$BSAC" "$BSTART"
  pair "both: epistemic adaptive - sac" "$B3000" "$BSAC"
  pair "both: epistemic adaptive - aleatoric adaptive" "$B3000" "$BALE"
  pair "both: aleatoric adaptive - the start" "$BALE" "$BSTART"
  echo
  pair "AVX2 - AVX-512, the start" "$PSTART" "$START"
  pair "AVX2 - AVX-512, the shipped online policy" "$(found pin_epi14k)" "docs/results/pick_centring/metrics/rerun_cc_epi_from14k_s0"
  pair "AVX2 here - session 25's machine, the start" "$PSTART" "docs/results/pick_centring/metrics/cc_mv14000_anneal"
  pair "AVX2 here - session 25's machine, the shipped online policy" "$(found pin_epi14k)" "docs/results/pick_centring/metrics/cc_epi_from14k_s0"
  true
} > $D/paired.md
pool total "$(found cc_total_s8 cc_total_s9 cc_total_s10 cc_total_s11)"
mapfile -t METHODS < <(opt "epistemic adaptive" $P/curve_003000; opt "sac" $P/sac; opt "total adaptive" $P/total)
seeds_table "${METHODS[@]}" > $D/seeds.md
[ -n "$SAC" ] && echo "- epistemic adaptive - sac, on the runs' means: $($PY docs/results/online_protocol/run_level.py "$LAST" "$SAC" | tr '\n' ' ')" >> $D/seeds.md
$PY docs/results/mixed96/runs_table.py $(for r in epi_curve_s{8,9,10} sac_curve_s{8,9,10} aleatoric_curve_s8 total_curve_s{8,9,10,11}; do
    [ -f $D/runs/$r/online_summary.json ] && echo $D/runs/$r; done) > $D/runs.md
true
