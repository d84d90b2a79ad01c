#!/usr/bin/env bash
# The figures of docs/results/centred_curve/report.md: the learning curve of epistemic adaptive from the 14k offline
# policy, every 500 steps, each checkpoint evaluated with the pick centring it carries, on one machine.
#   EVAL  run_scenes.py's evaluations: cc_mv14000 (the start), cc_curve_s<SEED>_<STEP> for each seed and step,
#         labels_v, labels_centred (the references made beside them)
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
  keep_metrics $D $EVAL "${names[@]}"
  keep_runs $D $RUNS $(for s in "${SEEDS[@]}"; do echo epi_curve_s$s sac_curve_s$s; done)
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
  true
} > $D/paired.md
mapfile -t METHODS < <(opt "epistemic adaptive" $P/curve_003000; opt "sac" $P/sac)
seeds_table "${METHODS[@]}" > $D/seeds.md
[ -n "$SAC" ] && echo "- epistemic adaptive - sac, on the runs' means: $($PY docs/results/online_protocol/run_level.py "$LAST" "$SAC" | tr '\n' ' ')" >> $D/seeds.md
$PY docs/results/mixed96/runs_table.py $(for r in epi_curve_s{8,9,10} sac_curve_s{8,9,10}; do
    [ -f $D/runs/$r/online_summary.json ] && echo $D/runs/$r; done) > $D/runs.md
true
