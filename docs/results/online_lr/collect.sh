#!/usr/bin/env bash
# The figures of docs/results/online_lr/report.md: epistemic adaptive from the mixed 14k start at the paper's online
# lr 1e-4 beside the shipped recipe's 1e-3 (docs/results/centred_curve's runs), seeds 8, 9, 10, every 500 steps, on
# the 60 held-out hard scenes, every evaluation under the AVX2 cap.
#   EVAL  run_scenes.py's evaluations: pin_lr4_s<S>_<STEP> (lr 1e-4, repeat 0, every 500 steps), rep1_lr4_s<S>_000500
#         and rep1_lr4_s<S>_003000 (repeat 1); pin_sac4_s<S> / rep1_sac4_s<S> (sac at lr 1e-4, 3000 steps), pin_tot4_s8 /
#         rep1_tot4_s8 (total adaptive at lr 1e-4, one seed); the lr 1e-3 runs', the start's and the labels'
#         evaluations are read from docs/results/sensor_repeats and docs/results/centred_curve
#   RUNS  the online runs' folders (lr4_s<S>/, sac4_s<S>/, tot4_s8/, each with online_summary.json)
#   bash docs/results/online_lr/collect.sh EVAL RUNS
# Without EVAL (a folder that does not exist) it rebuilds table.md, paired.md and curve.md the same from the metrics
# kept here; tables.md's per-class intervals need the evaluations' episodes, and without them show the pooled counts.
set -e
EVAL=$1; RUNS=$2; D=docs/results/online_lr; P=$D/metrics/pooled; PY=.venv/bin/python
source docs/results/lib.sh
BASES="$EVAL $D/metrics docs/results/sensor_repeats/metrics docs/results/centred_curve/metrics docs/results/held_out_60/metrics"
SEEDS=(8 9 10); STEPS=(000500 001000 001500 002000 002500 003000)
if [ -d "$EVAL" ]; then
  names=()
  for s in "${SEEDS[@]}"; do
    for st in "${STEPS[@]}"; do names+=(pin_lr4_s${s}_$st); done
    names+=(rep1_lr4_s${s}_000500 rep1_lr4_s${s}_003000 pin_sac4_s$s rep1_sac4_s$s)
  done
  keep_metrics $D $EVAL "${names[@]}" pin_tot4_s8 rep1_tot4_s8
  [ -d "$RUNS" ] && keep_runs $D $RUNS $(for s in "${SEEDS[@]}"; do echo lr4_s$s sac4_s$s; done) tot4_s8
fi
at() { found $(for s in "${SEEDS[@]}"; do echo $1$s$2; done); }
START=$(found pin_mv14000)
mkdir -p $P
for st in "${STEPS[@]}"; do pool lr4_$st "$(at pin_lr4_s _$st)"; pool lr3_$st "$(at pin_curve_s _$st)"; done
H60=docs/results/held_out_60/metrics
mapfile -t REFS < <(opt "heuristic labels" "$(found labels_v)"; opt "oracle (session 21's machine)" $H60/oracle
    opt "random (session 21's machine)" $H60/random)
$PY docs/results/online_curve/make_report.py --offline $START --curve "lr 1e-3 (shipped), 3 seeds pooled=$P/lr3" \
    --curve "lr 1e-4 (the paper's), $(seeds "$(at pin_lr4_s _003000)") pooled=$P/lr4" --refs "${REFS[@]}" --out $D > /dev/null
MSTART=$(found pin_mv14000 rep1_mv14000 rep2_mv14000); LABELS=$(found labels_v rep1_labels rep2_labels)
E3=$(repeat_runs pin_curve_s _003000 rep1_curve_s "${SEEDS[@]}"); E3_500=$(repeat_runs pin_curve_s _000500 rep1_curve_s "${SEEDS[@]}")
E4=$(repeat_runs pin_lr4_s _003000 rep1_lr4_s "${SEEDS[@]}"); E4_500=$(repeat_runs pin_lr4_s _000500 rep1_lr4_s "${SEEDS[@]}")
S3=$(repeat_runs pin_sac_s "" rep1_sac_s "${SEEDS[@]}"); S4=$(repeat_runs pin_sac4_s "" rep1_sac4_s "${SEEDS[@]}")
T3=$(repeat_runs pin_total_s "" rep1_total_s 8 9 10 11 12); T3_8=$(repeat_runs pin_total_s "" rep1_total_s 8)
T4=$(repeat_runs pin_tot4_s "" rep1_tot4_s 8)
$PY docs/results/sensor_repeats/repeats_table.py --methods \
  "epistemic adaptive, lr 1e-4, 3000 steps=$E4" "epistemic adaptive, lr 1e-4, 500 steps=$E4_500" \
  "epistemic adaptive, lr 1e-3, 3000 steps=$E3" "epistemic adaptive, lr 1e-3, 500 steps=$E3_500" \
  "sac, lr 1e-4, 3000 steps=$S4" "sac, lr 1e-3, 3000 steps=$S3" \
  "total adaptive, lr 1e-4, 3000 steps=$T4" "total adaptive, lr 1e-3, 3000 steps=$T3" \
  "the start (offline 14k)=${MSTART//,/+}" "heuristic labels=${LABELS//,/+}" \
  "oracle (session 21's machine)=$(found oracle)" "random (session 21's machine)=$(found random)" > $D/table.md
{
  echo "# Paired differences on the 60 held-out hard scenes, each scene's mean over every run and repeat (docs/results/online96/paired.py), points"
  echo
  pair "lr 1e-4, 3000 steps - the start" "$(flat $E4)" "$MSTART"
  pair "lr 1e-4, 500 steps - the start" "$(flat $E4_500)" "$MSTART"
  pair "lr 1e-4, 3000 - 500 steps" "$(flat $E4)" "$(flat $E4_500)"
  pair "lr 1e-4 - lr 1e-3, 3000 steps" "$(flat $E4)" "$(flat $E3)"
  pair "lr 1e-4 - lr 1e-3, 500 steps" "$(flat $E4_500)" "$(flat $E3_500)"
  pair "lr 1e-4, 3000 steps - lr 1e-3, 500 steps" "$(flat $E4)" "$(flat $E3_500)"
  pair "lr 1e-3, 3000 - 500 steps" "$(flat $E3)" "$(flat $E3_500)"
  pair "sac, lr 1e-4 - the start" "$(flat $S4)" "$MSTART"
  pair "sac, lr 1e-4 - lr 1e-3" "$(flat $S4)" "$(flat $S3)"
  pair "lr 1e-4: epistemic adaptive - sac" "$(flat $E4)" "$(flat $S4)"
  pair "lr 1e-3: epistemic adaptive - sac" "$(flat $E3)" "$(flat $S3)"
  pair "total adaptive (s8), lr 1e-4 - the start" "$(flat $T4)" "$MSTART"
  pair "total adaptive s8, lr 1e-4 - lr 1e-3 (the same seed)" "$(flat $T4)" "$(flat $T3_8)"
  pair "lr 1e-4: epistemic adaptive - total adaptive (one seed)" "$(flat $E4)" "$(flat $T4)"
  pair "lr 1e-3: epistemic adaptive - total adaptive (five seeds)" "$(flat $E3)" "$(flat $T3)"
  echo
  echo "The curves, repeat 0 only, each checkpoint against the one before (the start for 500 steps):"
  echo
  for curve in "lr4 pin_lr4_s" "lr3 pin_curve_s"; do
    set -- $curve; prev=$START
    for st in "${STEPS[@]}"; do
      cur=$(at $2 _$st); pair "$1 $((10#$st)) steps - the checkpoint before ($(seeds "$cur"))" "$cur" "$prev"; [ -n "$cur" ] && prev=$cur
    done
  done
  true
} > $D/paired.md
true
