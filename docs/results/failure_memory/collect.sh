#!/usr/bin/env bash
# The validation figures of docs/results/failure_memory/report.md (scenes 920001-920020).
#   VAL    this report's validation runs: offline_lcb_{0.25,0.5,1.0,2.0}, offline_drop_{0.01,0.02}, labels,
#          labels_lever_{0.03,0.06}
#   VAL15  docs/results/retry_area's validation runs (offline_area_0.045: the shipped offline policy as it loads)
#   REF    this report's held-out oracle_mass_blind; PREV9 docs/results/offline_labels' oracle and labels_v (910001-910020)
#   CLEAR  this report's camera ablation (--clear_depth): labels, offline-mv-n3-96x128-mixed,
#          epistemic-adaptive-mv-n3-96x128, sac_frames_s0; AREA / SHIPPED15 docs/results/retry_area's held-out evaluations
#          (sac_frames_s0) and of the shipped checkpoints as they load
#   ONLINE this report's online run epi_clear_s0 (its evaluations are CLEAR/epi_clear_s0 and CLEAR/epi_clear_s0_d415)
#   bash docs/results/failure_memory/collect.sh VAL VAL15 REF PREV9 CLEAR AREA SHIPPED15 ONLINE
set -e
VAL=$1; VAL15=$2; REF=$3; PREV9=$4; CLEAR=$5; AREA=$6; SHIPPED15=$7; ONLINE=$8; D=docs/results/failure_memory; PY=.venv/bin/python
source docs/results/lib.sh
{
  echo "# Paired differences (docs/results/online96/paired.py), success and clearing in points"
  echo
  echo "Validation scenes 920001-920020, against the shipped offline MV policy as it loads:"
  for k in 0.25 0.5 1.0 2.0; do pair "greedy_lcb_ratio $k" $VAL/offline_lcb_$k $VAL15/offline_area_0.045; done
  for t in 0.01 0.02; do pair "retry_min_drop $t m" $VAL/offline_drop_$t $VAL15/offline_area_0.045; done
  echo
  echo "The labels on the validation scenes, against the paper's labels:"
  for l in 0.03 0.06; do pair "lever_scale $l m" $VAL/labels_lever_$l $VAL/labels; done
  echo
  echo "Held-out scenes 910001-910020:"
  pair "oracle, mass-blind - oracle" $REF/oracle_mass_blind $PREV9/oracle
  echo
  echo "The camera ablation (--clear_depth) against the same policy with the D415 model, held-out 910001-910020:"
  pair "labels" $CLEAR/labels $PREV9/labels_v
  for n in offline-mv-n3-96x128-mixed epistemic-adaptive-mv-n3-96x128; do pair "$n" $CLEAR/$n $SHIPPED15/$n; done
  pair "sac_frames_s0" $CLEAR/sac_frames_s0 $AREA/sac_frames_s0
  echo
  echo "Under the ablation:"
  pair "epistemic adaptive MV - offline MV" $CLEAR/epistemic-adaptive-mv-n3-96x128 $CLEAR/offline-mv-n3-96x128-mixed
  for n in offline-mv-n3-96x128-mixed epistemic-adaptive-mv-n3-96x128 sac_frames_s0; do pair "$n - labels" $CLEAR/$n $CLEAR/labels; done
  echo
  echo "Online learning under the ablation (epi_clear_s0):"
  pair "epi_clear_s0 - offline MV, both under it" $CLEAR/epi_clear_s0 $CLEAR/offline-mv-n3-96x128-mixed
  pair "epi_clear_s0 - the D415-trained epistemic adaptive MV, both under it" $CLEAR/epi_clear_s0 $CLEAR/epistemic-adaptive-mv-n3-96x128
  pair "epi_clear_s0 - labels, both under it" $CLEAR/epi_clear_s0 $CLEAR/labels
  pair "epi_clear_s0 with the D415 model - offline MV with the D415 model" $CLEAR/epi_clear_s0_d415 $SHIPPED15/offline-mv-n3-96x128-mixed
  true
} > $D/paired.md
RUNS=("offline MV (shipped)=$VAL15/offline_area_0.045")
for k in 0.25 0.5 1.0 2.0; do RUNS+=("greedy_lcb_ratio $k=$VAL/offline_lcb_$k"); done
for t in 0.01 0.02; do RUNS+=("retry_min_drop $t=$VAL/offline_drop_$t"); done
RUNS+=("labels=$VAL/labels" "labels, lever_scale 0.03=$VAL/labels_lever_0.03" "labels, lever_scale 0.06=$VAL/labels_lever_0.06")
$PY docs/results/twin/make_report.py --runs "${RUNS[@]}" --out $D
keep_metrics $D $VAL
mkdir -p $D/metrics/oracle_mass_blind && cp $REF/oracle_mass_blind/metrics.json $D/metrics/oracle_mass_blind/
keep_runs $D $ONLINE epi_clear_s0
for n in labels offline-mv-n3-96x128-mixed epistemic-adaptive-mv-n3-96x128 sac_frames_s0 epi_clear_s0 epi_clear_s0_d415; do
  [ -f $CLEAR/$n/metrics.json ] && mkdir -p $D/metrics/clear_depth/$n && cp $CLEAR/$n/metrics.json $D/metrics/clear_depth/$n/
done
