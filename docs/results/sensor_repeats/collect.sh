#!/usr/bin/env bash
# The figures of docs/results/sensor_repeats/report.md: docs/results/centred_curve's checkpoints evaluated again on
# the same 60 held-out scenes under other draws of camera noise (run_scenes.py --repeat R), all under the AVX2 cap.
#   EVAL  run_scenes.py's evaluations: repeat 0 = centred_curve's pin_* (pin_mv14000, pin_curve_s<S>_003000,
#         pin_sac_s<S>, pin_total_s<S>) and labels_v; repeats 1 and 2 = rep<R>_<the same name without pin_>
#         (rep1_mv14000, rep2_mv14000, rep1_curve_s8_003000, ..., rep1_labels); the AVX-512 evaluations cc_* as a
#         third kind of repeat; mes_s<S> / rep1_mes_s<S>: the runs with min_explore_score (docs/results/training_grasps)
#   bash docs/results/sensor_repeats/collect.sh EVAL
# Without EVAL (a folder that does not exist) it rebuilds the same tables from the metrics kept here.
set -e
EVAL=$1; D=docs/results/sensor_repeats; P=$D/metrics/pooled; PY=.venv/bin/python
source docs/results/lib.sh
BASES="$EVAL $D/metrics docs/results/centred_curve/metrics"
SEEDS=(8 9 10); TSEEDS=(8 9 10 11 12)
if [ -d "$EVAL" ]; then
  names=(rep1_mv14000 rep2_mv14000 rep1_labels rep2_labels pin_total_s9 pin_total_s10 pin_total_s11 pin_total_s12 rep1_aleatoric_s8)
  for s in "${SEEDS[@]}"; do names+=(rep1_curve_s${s}_003000 rep1_curve_s${s}_000500 rep1_sac_s$s mes_s$s rep1_mes_s$s); done
  for s in "${TSEEDS[@]}"; do names+=(rep1_total_s$s); done
  keep_metrics $D $EVAL "${names[@]}"
fi
list() { local prefix=$1 suffix=$2 s; shift 2; found $(for s in "$@"; do echo ${prefix}$s$suffix; done); }
START=$(found pin_mv14000 rep1_mv14000 rep2_mv14000)
LABELS=$(found labels_v rep1_labels rep2_labels)
EPI=$(found $(for s in "${SEEDS[@]}"; do echo pin_curve_s${s}_003000 rep1_curve_s${s}_003000; done))
SAC=$(found $(for s in "${SEEDS[@]}"; do echo pin_sac_s$s rep1_sac_s$s; done))
TOT=$(found $(for s in "${TSEEDS[@]}"; do echo pin_total_s$s rep1_total_s$s; done))
MES=$(found $(for s in "${SEEDS[@]}"; do echo mes_s$s rep1_mes_s$s; done))
ALE=$(found pin_aleatoric_s8 rep1_aleatoric_s8)
E500=$(found $(for s in "${SEEDS[@]}"; do echo pin_curve_s${s}_000500 rep1_curve_s${s}_000500; done))
{
  row() { [ -n "$2" ] && [[ $2 == *,* ]] && echo "$1=$2"; true; }
  mapfile -t ROWS < <(row "the start (offline 14k)" "$START"; row "heuristic labels" "$LABELS"
    for s in "${SEEDS[@]}"; do row "epistemic adaptive s$s" "$(found pin_curve_s${s}_003000 rep1_curve_s${s}_003000)"; done
    for s in "${SEEDS[@]}"; do row "sac s$s" "$(found pin_sac_s$s rep1_sac_s$s)"; done
    for s in "${TSEEDS[@]}"; do row "total adaptive s$s" "$(found pin_total_s$s rep1_total_s$s)"; done
    for s in "${SEEDS[@]}"; do row "epistemic adaptive, min_explore_score 0.1, s$s" "$(found mes_s$s rep1_mes_s$s)"; done
    row "aleatoric adaptive s8" "$ALE"
    for s in "${SEEDS[@]}"; do row "epistemic adaptive s$s, 500 steps" "$(found pin_curve_s${s}_000500 rep1_curve_s${s}_000500)"; done
    row "the start, AVX-512 as a repeat (repeat 0 under AVX-512, then AVX2)" "$(found cc_mv14000 pin_mv14000)")
  $PY $D/repeats_table.py "${ROWS[@]}"
} > $D/repeats.md
mkdir -p $P
pool start "$START"; pool labels "$LABELS"; pool epistemic "$EPI"; pool sac "$SAC"; pool total "$TOT"; pool mes "$MES"
{
  echo "# Paired differences on the 60 held-out hard scenes, each scene's mean over every run and repeat (docs/results/online96/paired.py), points"
  echo
  pair "epistemic adaptive (3 seeds x 2 repeats) - the start (3 repeats)" "$EPI" "$START"
  pair "sac (3 x 2) - the start" "$SAC" "$START"
  pair "total adaptive (5 x 2) - the start" "$TOT" "$START"
  pair "epistemic adaptive - sac" "$EPI" "$SAC"
  pair "epistemic adaptive - total adaptive" "$EPI" "$TOT"
  pair "total adaptive - sac" "$TOT" "$SAC"
  pair "the start - the labels (3 repeats each)" "$START" "$LABELS"
  pair "epistemic adaptive - the labels" "$EPI" "$LABELS"
  pair "epistemic adaptive with min_explore_score 0.1 (3 x 2) - the start" "$MES" "$START"
  pair "epistemic adaptive with min_explore_score 0.1 - without it (the same seeds)" "$MES" "$EPI"
  pair "epistemic adaptive with min_explore_score 0.1 - total adaptive" "$MES" "$TOT"
  pair "aleatoric adaptive (1 x 2) - the start" "$ALE" "$START"
  pair "epistemic adaptive - aleatoric adaptive" "$EPI" "$ALE"
  pair "epistemic adaptive, 500 steps (3 x 2) - the start" "$E500" "$START"
  pair "epistemic adaptive, 3000 steps - 500 steps" "$EPI" "$E500"
  echo
  echo "With the AVX-512 evaluations of docs/results/centred_curve as one more repeat of each checkpoint:"
  echo
  AEPI=$EPI,$(list cc_curve_s _003000 "${SEEDS[@]}"); ASAC=$SAC,$(list cc_sac_s "" "${SEEDS[@]}")
  ATOT=$TOT,$(list cc_total_s "" "${TSEEDS[@]}"); ASTART=$START,$(found cc_mv14000)
  pair "epistemic adaptive - the start" "$AEPI" "$ASTART"
  pair "sac - the start" "$ASAC" "$ASTART"
  pair "total adaptive - the start" "$ATOT" "$ASTART"
  pair "epistemic adaptive - sac" "$AEPI" "$ASAC"
  pair "epistemic adaptive - total adaptive" "$AEPI" "$ATOT"
  true
} > $D/paired.md
$PY $D/repeats_table.py --methods "epistemic adaptive=$(repeat_runs pin_curve_s _003000 rep1_curve_s "${SEEDS[@]}")" \
  "sac=$(repeat_runs pin_sac_s "" rep1_sac_s "${SEEDS[@]}")" "total adaptive=$(repeat_runs pin_total_s "" rep1_total_s "${TSEEDS[@]}")" \
  "epistemic adaptive, min_explore_score 0.1=$(repeat_runs mes_s "" rep1_mes_s "${SEEDS[@]}")" "aleatoric adaptive=${ALE//,/+}" \
  "epistemic adaptive, 500 steps=$(repeat_runs pin_curve_s _000500 rep1_curve_s "${SEEDS[@]}")" "the start (offline 14k)=${START//,/+}" \
  "heuristic labels=${LABELS//,/+}" > $D/seeds.md
true
