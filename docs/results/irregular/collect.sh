#!/usr/bin/env bash
# The figures of docs/results/irregular/report.md sections 3-4: the 9000-step run's curve, and the headline of
# docs/results/from14k with this session's seeds added (epistemic adaptive s4, aleatoric and total s1, sac s3).
#   bash docs/results/irregular/collect.sh EVAL [RUNS]
# EVAL holds run_scenes.py's evaluations; an evaluation EVAL lacks is read from the committed metrics/ here, in
# docs/results/from14k or in docs/results/offline_data (their scene rows: enough to pool and pair).
set -e
EVAL=$1; RUNS=$2; D=docs/results/irregular; PY=.venv/bin/python; H60=docs/results/held_out_60/metrics
P=$D/metrics/pooled
source docs/results/lib.sh
BASES="$EVAL $D/metrics docs/results/from14k/metrics docs/results/offline_data/metrics"
START=$(found mv14000_anneal)
EPI=$(found epi_from14k_s0 epi_from14k_s1 epi_from14k_s2 epi_from14k_s3 epi_from14k_s4)
SAC=$(found sac_from14k_s0 sac_from14k_s1 sac_from14k_s2 sac_from14k_s3)
FIX=$(found fixed_from14k_s0 fixed_from14k_s1 fixed_from14k_s2)
ALE=$(found aleatoric_from14k_s0 aleatoric_from14k_s1 aleatoric_from14k_s2); TOT=$(found total_from14k_s0 total_from14k_s1)
for m in epi:$EPI sac:$SAC fixed:$FIX aleatoric:$ALE total:$TOT; do pool "${m%%:*}" "${m#*:}"; done
LONG=(epi_from14k_s4 epi_long_s4_004500 epi_long_s4_006000 epi_long_s4_007500 epi_long_s4_009000)
{
  echo "# Paired differences on the 60 held-out hard scenes (docs/results/online96/paired.py), success and clearing in points"
  echo
  strategy_pairs
  pair "epistemic adaptive - labels" "$EPI" "$H60/labels_v"
  for r in epi_from14k_s4 aleatoric_from14k_s1 aleatoric_from14k_s2 total_from14k_s1 sac_from14k_s3; do
    pair "$r - the start" "$(found $r)" "$START"
  done
  prev=$START
  for r in "${LONG[@]}"; do
    cur=$(found $r); pair "9000-step run: $r - the checkpoint before" "$cur" "$prev"; [ -n "$cur" ] && prev=$cur
  done
  pair "9000-step run: 9000 - 3000 steps" "$(found epi_long_s4_009000)" "$(found epi_from14k_s4)"
  pair "9000-step run: 9000 steps - the start" "$(found epi_long_s4_009000)" "$START"
  true
} > $D/paired.md
REFS=(labels=$H60/labels_v oracle=$H60/oracle random=$H60/random)
mapfile -t CURVE < <(opt "start (14k)" $START; for r in "${LONG[@]}"; do f=$(found $r); [ -n "$f" ] && opt "$r" $f; done)
$PY docs/results/twin/make_report.py --runs "${CURVE[@]}" "${REFS[@]}" --out $D/long
$PY - "${CURVE[@]}" > $D/long/curve.md <<'PY'
import json, sys
from pathlib import Path
print("| checkpoint | success [%] | clearing [%] | curved / irregular / transparent: held of attempts |")
print("| --- | --- | --- | --- |")
for spec in sys.argv[1:]:
    name, folder = spec.split("=", 1)
    m = json.loads(Path(folder, "metrics.json").read_text())
    pc = m.get("per_class", {})
    cls = " / ".join(f"{pc[c]['successes']} of {pc[c]['attempts']}" for c in ("curved", "irregular", "transparent") if c in pc)
    print(f"| {name} | {100 * m['grasp_success_rate']:.1f} ± {100 * m['grasp_success_rate_ci95']:.1f} "
          f"| {100 * m['clearing_rate']:.1f} ± {100 * m['clearing_rate_ci95']:.1f} | {cls} |")
PY
mapfile -t METHODS < <(opt "offline (14k, the start)" $START; opt "epistemic adaptive" $P/epi; opt "epistemic fixed" $P/fixed
    opt "sac" $P/sac; opt "aleatoric adaptive" $P/aleatoric; opt "total adaptive" $P/total)
seeds_table "${METHODS[@]:1}" > $D/seeds.md
keep_metrics $D $EVAL "${LONG[@]}" aleatoric_from14k_s1 aleatoric_from14k_s2 total_from14k_s1 sac_from14k_s3
[ -n "$RUNS" ] && keep_runs $D $RUNS epi_long_s4 aleatoric_from14k_s1 aleatoric_from14k_s2 total_from14k_s1 sac_from14k_s3
$PY docs/results/mixed96/runs_table.py $(for r in epi_long_s4 aleatoric_from14k_s1 aleatoric_from14k_s2 total_from14k_s1 sac_from14k_s3; do
    [ -f $D/runs/$r/online_summary.json ] && echo $D/runs/$r; done) > $D/runs.md
true
