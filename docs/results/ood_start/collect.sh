#!/usr/bin/env bash
# The figures of docs/results/ood_start/report.md: online learning from the paper's kind of start (pretrained on
# regular bins only: pretrained/offline-mv-n3-96x128) beside docs/results/sensor_repeats' runs from the mixed 14k start,
# on the 60 held-out hard scenes, every evaluation under the AVX2 cap.
#   EVAL  run_scenes.py's evaluations: ood_start / rep1_ood_start (the regular start, repeats 0 and 1, with the
#         centring its online runs carry), ood_epi_s<S> / rep1_ood_epi_s<S> and ood_sac_s<S> / rep1_ood_sac_s<S> (its
#         runs after 3000 steps; ood_epi_s<S>_000500 after 500, repeat 0 only), pin_d2_s<S>_003000 / rep1_d2_s<S>_003000 (epistemic adaptive with ucb_ratio 2 from
#         the mixed 14k start, seeds 8, 9, 10)
#   RUNS  the online runs' folders (ood_epi_s<S>/, ood_sac_s<S>/, d2_s<S>/, each with online_summary.json)
#   bash docs/results/ood_start/collect.sh EVAL RUNS
# Without EVAL (a folder that does not exist) it rebuilds the same tables from the metrics kept here.
set -e
EVAL=$1; RUNS=$2; D=docs/results/ood_start; PY=.venv/bin/python
source docs/results/lib.sh
BASES="$EVAL $D/metrics docs/results/sensor_repeats/metrics docs/results/centred_curve/metrics docs/results/held_out_60/metrics"
SEEDS=(8 9); MSEEDS=(8 9 10); TSEEDS=(8 9 10 11 12)
if [ -d "$EVAL" ]; then
  names=(ood_start rep1_ood_start)
  for s in "${SEEDS[@]}"; do names+=(ood_epi_s$s rep1_ood_epi_s$s ood_sac_s$s rep1_ood_sac_s$s ood_epi_s${s}_000500); done
  for s in "${MSEEDS[@]}"; do names+=(pin_d2_s${s}_003000 rep1_d2_s${s}_003000); done
  keep_metrics $D $EVAL "${names[@]}"
  if [ -d "$RUNS" ]; then keep_runs $D $RUNS $(for s in "${SEEDS[@]}"; do echo ood_epi_s$s ood_sac_s$s; done) d2_s8 d2_s9 d2_s10; fi
fi
OSTART=$(found ood_start rep1_ood_start)
OEPI=$(repeat_runs ood_epi_s "" rep1_ood_epi_s "${SEEDS[@]}"); OSAC=$(repeat_runs ood_sac_s "" rep1_ood_sac_s "${SEEDS[@]}")
MSTART=$(found pin_mv14000 rep1_mv14000 rep2_mv14000)
MEPI=$(repeat_runs pin_curve_s _003000 rep1_curve_s "${MSEEDS[@]}"); MSAC=$(repeat_runs pin_sac_s "" rep1_sac_s "${MSEEDS[@]}")
MTOT=$(repeat_runs pin_total_s "" rep1_total_s "${TSEEDS[@]}"); D2=$(repeat_runs pin_d2_s _003000 rep1_d2_s "${MSEEDS[@]}")
LABELS=$(found labels_v rep1_labels rep2_labels)
$PY docs/results/sensor_repeats/repeats_table.py --methods \
  "regular start: offline, regular bins (4k)=${OSTART//,/+}" "regular start: epistemic adaptive=$OEPI" "regular start: sac=$OSAC" \
  "mixed start: offline, mixed bins (14k)=${MSTART//,/+}" "mixed start: epistemic adaptive=$MEPI" "mixed start: sac=$MSAC" \
  "mixed start: total adaptive=$MTOT" "mixed start: epistemic adaptive, ucb_ratio 2=$D2" \
  "heuristic labels=${LABELS//,/+}" "oracle (session 21's machine)=$(found oracle)" "random (session 21's machine)=$(found random)" \
  > $D/table.md
{
  echo "# Paired differences on the 60 held-out hard scenes, each scene's mean over every run and repeat (docs/results/online96/paired.py), points"
  echo
  pair "regular start: epistemic adaptive - its start" "$(flat $OEPI)" "$OSTART"
  pair "regular start: sac - its start" "$(flat $OSAC)" "$OSTART"
  pair "regular start: epistemic adaptive - sac" "$(flat $OEPI)" "$(flat $OSAC)"
  E500=$(found $(for s in "${SEEDS[@]}"; do echo ood_epi_s${s}_000500; done)); E3000=$(found $(for s in "${SEEDS[@]}"; do echo ood_epi_s$s; done))
  pair "regular start: epistemic adaptive after 500 steps (repeat 0 only) - its start (repeat 0)" "$E500" "$(found ood_start)"
  pair "regular start: epistemic adaptive, 3000 steps - 500 steps (repeat 0 both)" "$E3000" "$E500"
  pair "regular start - mixed start (the two offline policies)" "$OSTART" "$MSTART"
  pair "regular start - the labels" "$OSTART" "$LABELS"
  pair "epistemic adaptive: from the regular start - from the mixed start" "$(flat $OEPI)" "$(flat $MEPI)"
  pair "sac: from the regular start - from the mixed start" "$(flat $OSAC)" "$(flat $MSAC)"
  pair "regular start: epistemic adaptive - mixed start: total adaptive" "$(flat $OEPI)" "$(flat $MTOT)"
  pair "mixed start: epistemic adaptive, ucb_ratio 2 - its start" "$(flat $D2)" "$MSTART"
  pair "mixed start: epistemic adaptive, ucb_ratio 2 - ucb_ratio 1 (the same seeds)" "$(flat $D2)" "$(flat $MEPI)"
  pair "mixed start: epistemic adaptive, ucb_ratio 2 - total adaptive" "$(flat $D2)" "$(flat $MTOT)"
  true
} > $D/paired.md
true
