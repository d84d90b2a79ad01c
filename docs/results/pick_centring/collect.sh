#!/usr/bin/env bash
# The tables and plot of docs/results/pick_centring/report.md from the evaluations (or, for one that EVAL lacks,
# from the metrics committed here and in the earlier reports: their scene rows are enough to pair).
#   bash docs/results/pick_centring/collect.sh EVAL [RUNS]
set -e
EVAL=$1; RUNS=$2; D=docs/results/pick_centring; P=$D/metrics/pooled
source docs/results/lib.sh
BASES="$EVAL $D/metrics docs/results/block_geometry/metrics docs/results/irregular/metrics docs/results/from14k/metrics docs/results/offline_data/metrics"
H60=docs/results/held_out_60/metrics
ONLINE=(cc_epi_from14k_s0 cc_epi_from14k_s4 cc_epi_from14k_s5 cc_epi_from14k_s6 cc_sac_from14k_s3 cc_sac_from14k_s4
        cc_sac_from14k_s5 cc_aleatoric_from14k_s1 cc_aleatoric_from14k_s2 cc_aleatoric_from14k_s3 cc_total_from14k_s1
        cc_total_from14k_s2 cc_total_from14k_s3)
NEW=(cc_mv14000_anneal "${ONLINE[@]}" labels_centred epic_from14k_s5 epic_from14k_s6 epic_from14k_s7
     qr_offline cc_qr_offline qr_epi_s0 cc_qr_epi_s0)
spec() {  # GROUP LABEL NAME: "GROUP:LABEL=centred,plain" when both evaluations exist
  local c p
  c=$(found cc_$3); p=$(found $3)
  [ -n "$c" ] && [ -n "$p" ] && echo "$1:$2=$c,$p"
  true
}
mapfile -t SPECS < <(
  spec "offline" "14k (the start)" mv14000_anneal
  for s in 0 4 5 6; do spec "epistemic adaptive" s$s epi_from14k_s$s; done
  for s in 3 4 5; do spec "sac" s$s sac_from14k_s$s; done
  for s in 1 2 3; do spec "aleatoric adaptive" s$s aleatoric_from14k_s$s; done
  for s in 1 2 3; do spec "total adaptive" s$s total_from14k_s$s; done)
.venv/bin/python $D/compare.py $D/gains.png "${SPECS[@]}" > $D/table.md
CC_EPI=$(found cc_epi_from14k_s{0,4,5,6}); CC_SAC=$(found cc_sac_from14k_s{3,4,5})
CC_ALE=$(found cc_aleatoric_from14k_s{1,2,3}); CC_TOT=$(found cc_total_from14k_s{1,2,3})
EPIC=$(found epic_from14k_s{5,6,7}); CC_START=$(found cc_mv14000_anneal)
for m in cc_epi:$CC_EPI cc_sac:$CC_SAC cc_aleatoric:$CC_ALE cc_total:$CC_TOT epic:$EPIC; do pool "${m%%:*}" "${m#*:}"; done
LABELS_C=$(found labels_centred)
{
  echo "# Paired differences on the 60 held-out hard scenes, all evaluated with the pick centring (docs/results/online96/paired.py), success and clearing in points"
  echo
  pair "epistemic adaptive (4 runs) - the start" "$CC_EPI" "$CC_START"
  pair "sac (3 runs) - the start" "$CC_SAC" "$CC_START"
  pair "aleatoric adaptive (3 runs) - the start" "$CC_ALE" "$CC_START"
  pair "total adaptive (3 runs) - the start" "$CC_TOT" "$CC_START"
  pair "epistemic adaptive - sac" "$CC_EPI" "$CC_SAC"
  pair "epistemic adaptive - aleatoric adaptive" "$CC_EPI" "$CC_ALE"
  pair "epistemic adaptive - total adaptive" "$CC_EPI" "$CC_TOT"
  pair "epistemic adaptive - the labels, centred" "$CC_EPI" "$LABELS_C"
  pair "the start - the labels, centred" "$CC_START" "$LABELS_C"
  pair "the start - the labels" "$CC_START" "$H60/labels_v"
  pair "the labels, centred - the labels" "$LABELS_C" "$H60/labels_v"
  pair "epistemic adaptive learning with centred exploration ($(seeds $EPIC)) - the start" "$EPIC" "$CC_START"
  pair "epistemic adaptive learning with centred exploration - learning without it" "$EPIC" "$CC_EPI"
  pair "offline QR-10: centred - plain" "$(found cc_qr_offline)" "$(found qr_offline)"
  pair "epistemic adaptive QR-10: centred - plain" "$(found cc_qr_epi_s0)" "$(found qr_epi_s0)"
  pair "epistemic adaptive QR-10 - offline QR-10, both centred" "$(found cc_qr_epi_s0)" "$(found cc_qr_offline)"
  pair "epistemic adaptive QR-10 - offline QR-10, both plain" "$(found qr_epi_s0)" "$(found qr_offline)"
  true
} > $D/paired.md
mapfile -t METHODS < <(opt "epistemic adaptive" $P/cc_epi; opt "sac" $P/cc_sac; opt "aleatoric adaptive" $P/cc_aleatoric
    opt "total adaptive" $P/cc_total; opt "epistemic adaptive, centred exploration" $P/epic)
seeds_table "${METHODS[@]}" > $D/seeds.md
keep_metrics $D $EVAL "${NEW[@]}"
[ -n "$RUNS" ] && keep_runs $D $RUNS epic_from14k_s5 epic_from14k_s6 epic_from14k_s7
if compgen -G "$D/runs/*/online_summary.json" > /dev/null; then
  .venv/bin/python docs/results/mixed96/runs_table.py $D/runs/* > $D/runs.md
fi
true
