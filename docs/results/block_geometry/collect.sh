#!/usr/bin/env bash
# The figures of docs/results/block_geometry/report.md section 4: the headline comparison of docs/results/from14k and
# docs/results/irregular with this session's seeds added.
#   bash docs/results/block_geometry/collect.sh EVAL [RUNS]
# EVAL holds run_scenes.py's evaluations; an evaluation EVAL lacks is read from the committed metrics/ here or in
# the earlier reports (their scene rows: enough to pool and pair).
set -e
EVAL=$1; RUNS=$2; D=docs/results/block_geometry; H60=docs/results/held_out_60/metrics
P=$D/metrics/pooled
source docs/results/lib.sh
BASES="$EVAL $D/metrics docs/results/irregular/metrics docs/results/from14k/metrics docs/results/offline_data/metrics"
NEW=(total_from14k_s2 aleatoric_from14k_s3 sac_from14k_s4 epi_from14k_s5 total_from14k_s3 sac_from14k_s5 epi_from14k_s6)
START=$(found mv14000_anneal)
EPI=$(found epi_from14k_s{0,1,2,3,4,5,6})
SAC=$(found sac_from14k_s{0,1,2,3,4,5})
FIX=$(found fixed_from14k_s{0,1,2})
ALE=$(found aleatoric_from14k_s{0,1,2,3})
TOT=$(found total_from14k_s{0,1,2,3})
for m in epi:$EPI sac:$SAC fixed:$FIX aleatoric:$ALE total:$TOT; do pool "${m%%:*}" "${m#*:}"; done
{
  echo "# Paired differences on the 60 held-out hard scenes (docs/results/online96/paired.py), success and clearing in points"
  echo
  strategy_pairs
  pair "epistemic adaptive - labels" "$EPI" "$H60/labels_v"
  for r in "${NEW[@]}"; do pair "$r - the start" "$(found $r)" "$START"; done
  true
} > $D/paired.md
mapfile -t METHODS < <(opt "epistemic adaptive" $P/epi; opt "epistemic fixed" $P/fixed; opt "sac" $P/sac
    opt "aleatoric adaptive" $P/aleatoric; opt "total adaptive" $P/total)
seeds_table "${METHODS[@]}" > $D/seeds.md
keep_metrics $D $EVAL "${NEW[@]}"
[ -n "$RUNS" ] && keep_runs $D $RUNS "${NEW[@]}"
.venv/bin/python docs/results/mixed96/runs_table.py $(for r in "${NEW[@]}"; do
    [ -f $D/runs/$r/online_summary.json ] && echo $D/runs/$r; done) > $D/runs.md
true
