#!/usr/bin/env bash
# The figures of docs/results/from14k/report.md: the issue's headline comparison from the shipped 14k offline policy,
# every method with its seeds pooled over runs x scenes, the pairs, the learning curve and each run's diagnostics.
#   bash docs/results/from14k/collect.sh EVAL [RUNS]
# EVAL holds run_scenes.py's evaluations (NAME/ and, for the curve, NAME_<step>/); RUNS the online runs' folders (their
# online_summary.json). An evaluation EVAL lacks is read from the committed metrics/ here or in docs/results/offline_data.
set -e
EVAL=$1; RUNS=$2; D=docs/results/from14k; PY=.venv/bin/python; H60=docs/results/held_out_60/metrics
P=$D/metrics/pooled
source docs/results/lib.sh
BASES="$EVAL $D/metrics docs/results/offline_data/metrics"
START=$(found mv14000_anneal)
EPI=$(found epi_from14k_s0 epi_from14k_s1 epi_from14k_s2 epi_from14k_s3)
SAC=$(found sac_from14k_s0 sac_from14k_s1 sac_from14k_s2)
FIX=$(found fixed_from14k_s0 fixed_from14k_s1 fixed_from14k_s2)
ALE=$(found aleatoric_from14k_s0 aleatoric_from14k_s1); TOT=$(found total_from14k_s0 total_from14k_s1)
for m in epi:$EPI sac:$SAC fixed:$FIX aleatoric:$ALE total:$TOT; do pool "${m%%:*}" "${m#*:}"; done
# the curve: the first three seeds kept 1500 and 3000; s3 every 500 steps
pool epi3_001500 "$(found epi_from14k_s0_001500 epi_from14k_s1_001500 epi_from14k_s2_001500)"
pool epi3_003000 "$(found epi_from14k_s0 epi_from14k_s1 epi_from14k_s2)"
for s in 000500 001000 001500 002000 002500; do pool s3_$s "$(found epi_from14k_s3_$s)"; done
pool s3_003000 "$(found epi_from14k_s3)"
{
  echo "# Paired differences on the 60 held-out hard scenes (docs/results/online96/paired.py), success and clearing in points"
  echo
  strategy_pairs
  pair "epistemic fixed - sac" "$FIX" "$SAC"
  pair "epistemic adaptive - labels" "$EPI" "$H60/labels_v"
  pair "the start (14k) - labels" "$START" "$H60/labels_v"
  for r in ${EPI//,/ } ${SAC//,/ } ${FIX//,/ } ${ALE//,/ } ${TOT//,/ }; do pair "$(basename $r) - the start" "$r" "$START"; done
  pair "curve: epistemic adaptive, s0-s2, 1500 steps - the start" "$(found epi_from14k_s0_001500 epi_from14k_s1_001500 epi_from14k_s2_001500)" "$START"
  prev=$START
  for s in 000500 001000 001500 002000 002500; do
    cur=$(found epi_from14k_s3_$s); pair "curve: s3, $((10#$s)) steps - the checkpoint before" "$cur" "$prev"; [ -n "$cur" ] && prev=$cur
  done
  pair "curve: s3, 3000 steps - the checkpoint before" "$(found epi_from14k_s3)" "$prev"
  true
} > $D/paired.md
REFS=(labels=$H60/labels_v oracle=$H60/oracle random=$H60/random)
mapfile -t METHODS < <(opt "offline (14k, the start)" $START; opt "epistemic adaptive ($(seeds $EPI))" $P/epi
    opt "epistemic fixed ($(seeds $FIX))" $P/fixed; opt "sac ($(seeds $SAC))" $P/sac
    opt "aleatoric adaptive ($(seeds $ALE))" $P/aleatoric; opt "total adaptive ($(seeds $TOT))" $P/total)
$PY docs/results/twin/make_report.py --runs "${METHODS[@]}" "${REFS[@]}" --out $D
$PY - "$D/methods.png" "${METHODS[@]}" "${REFS[@]}" <<'PY'
import json, sys
from pathlib import Path
from lerobot_uncgrasp.eval.plots import plot_bars
runs = {s.split("=", 1)[0]: json.loads(Path(s.split("=", 1)[1], "metrics.json").read_text()) for s in sys.argv[2:]}
plot_bars(Path(sys.argv[1]), runs, "60 held-out hard bins, 3000 online steps from 14k: 95 % CI over runs x scenes", error="ci95")
PY
$PY - "${METHODS[@]}" "${REFS[@]}" > $D/verdicts.md <<'PY'
import json, sys
from pathlib import Path
runs = {s.split("=", 1)[0]: json.loads(Path(s.split("=", 1)[1], "metrics.json").read_text()) for s in sys.argv[1:]}
print("# Why the attempts on irregular blocks failed: attempts per verdict (all runs of a method together)\n")
have = {n: m["verdicts_by_class"]["irregular"] for n, m in runs.items() if "irregular" in m.get("verdicts_by_class", {})}
verdicts = sorted({v for by in have.values() for v in by}, key=lambda v: -sum(by.get(v, 0) for by in have.values()))
print("| verdict | " + " | ".join(have) + " |\n| --- |" + " --- |" * len(have))
for v in verdicts:
    print(f"| {v} | " + " | ".join(f"{by.get(v, 0)} ({100 * by.get(v, 0) / sum(by.values()):.0f} %)" for by in have.values()) + " |")
PY
$PY - "${METHODS[@]:1}" > $D/seeds.md <<'PY'
import json, sys
from pathlib import Path
print("| method | runs | success per run [%] | mean ± 95 % CI over runs [%] | clearing per run [%] | mean ± 95 % CI over runs [%] |")
print("| --- | --- | --- | --- | --- | --- |")
for spec in sys.argv[1:]:
    name, folder = spec.split("=", 1)
    r = json.loads(Path(folder, "metrics.json").read_text())["per_run"]
    cells = []
    for key in ("grasp_success_rate", "clearing_rate"):
        ci = r[f"{key}_ci95"]
        cells += [" / ".join(f"{100 * v:.1f}" for v in r[key]),
                  f"{100 * r[key + '_mean']:.1f}" + ("" if ci != ci else f" ± {100 * ci:.1f}")]
    print(f"| {name} | {len(r['grasp_success_rate'])} | " + " | ".join(cells) + " |")
PY
$PY docs/results/online_curve/make_report.py --offline $START --curve "epistemic adaptive, s0-s2=$P/epi3" \
    --curve "epistemic adaptive, s3=$P/s3" --refs "${REFS[@]}" --out $D/curve
keep_metrics $D $EVAL sac_from14k_s1 sac_from14k_s2 fixed_from14k_s1 fixed_from14k_s2 aleatoric_from14k_s0 \
    aleatoric_from14k_s1 total_from14k_s0 total_from14k_s1 epi_from14k_s3 epi_from14k_s3_000500 epi_from14k_s3_001000 epi_from14k_s3_001500 \
    epi_from14k_s3_002000 epi_from14k_s3_002500
ONLINE=(epi_from14k_s0 epi_from14k_s1 epi_from14k_s2 epi_from14k_s3 sac_from14k_s0 sac_from14k_s1 sac_from14k_s2
        fixed_from14k_s0 fixed_from14k_s1 fixed_from14k_s2 aleatoric_from14k_s0 aleatoric_from14k_s1 total_from14k_s0
        total_from14k_s1)
[ -n "$RUNS" ] && keep_runs $D $RUNS "${ONLINE[@]}"
$PY docs/results/mixed96/runs_table.py $(for r in "${ONLINE[@]}"; do [ -f $D/runs/$r/online_summary.json ] && echo $D/runs/$r; done) > $D/runs.md
true
