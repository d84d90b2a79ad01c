#!/usr/bin/env bash
# The figures of docs/results/paper_scale/report.md: every exploration strategy after 3000 online steps at the paper's
# lr 1e-4 from the mixed 14k start (MV), and QR-10 and MV epistemic adaptive from their 4000-step starts, on the 60 held-out hard
# scenes, two repeats of camera noise per checkpoint, every evaluation under the AVX2 cap.
#   EVAL  run_scenes.py's evaluations: pin_<RUN> (repeat 0) and rep1_<RUN> (repeat 1) for RUN in fix4_s<S>, ale4_s<S>,
#         tot4_s<S>, qr4_s8, mv4k4_s8 and the two 4000-step starts (qrstart, mv4kstart); epistemic adaptive (lr4), sac (sac4) and total s8 are read from
#         docs/results/online_lr, the start and the labels from docs/results/sensor_repeats
#   RUNS  the online runs' folders (each with online_summary.json)
#   bash docs/results/paper_scale/collect.sh EVAL RUNS
# Without EVAL (a folder that does not exist) it rebuilds table.md, paired.md and runs.md the same from the metrics
# kept here; tables.md's per-class intervals need the evaluations' episodes, and without them show the pooled counts.
set -e
EVAL=$1; RUNS=$2; D=docs/results/paper_scale; P=$D/metrics/pooled; PY=.venv/bin/python
source docs/results/lib.sh
BASES="$EVAL $D/metrics docs/results/online_lr/metrics docs/results/sensor_repeats/metrics docs/results/centred_curve/metrics docs/results/held_out_60/metrics"
NEW=(fix4_s8 fix4_s9 fix4_s10 ale4_s8 ale4_s9 tot4_s9 tot4_s10 qr4_s8 mv4k4_s8 qrstart mv4kstart)
if [ -d "$EVAL" ]; then
  keep_metrics $D $EVAL $(for r in "${NEW[@]}"; do echo pin_$r rep1_$r; done)
  [ -d "$RUNS" ] && keep_runs $D $RUNS "${NEW[@]::9}"
fi
EPI=$(repeat_runs pin_lr4_s _003000 rep1_lr4_s _003000 8 9 10)
FIX=$(repeat_runs pin_fix4_s "" rep1_fix4_s 8 9 10)
SAC=$(repeat_runs pin_sac4_s "" rep1_sac4_s 8 9 10)
ALE=$(repeat_runs pin_ale4_s "" rep1_ale4_s 8 9)
TOT=$(repeat_runs pin_tot4_s "" rep1_tot4_s 8 9 10)
QR=$(repeat_runs pin_qr4_s "" rep1_qr4_s 8); MV4K=$(repeat_runs pin_mv4k4_s "" rep1_mv4k4_s 8)
START=$(found pin_mv14000 rep1_mv14000 rep2_mv14000); LABELS=$(found labels_v rep1_labels rep2_labels)
QSTART=$(found pin_qrstart rep1_qrstart); MSTART4K=$(found pin_mv4kstart rep1_mv4kstart)
ORACLE=$(found oracle); RANDOM_=$(found random)
$PY docs/results/sensor_repeats/repeats_table.py --methods \
  "epistemic adaptive=$EPI" "epistemic fixed=$FIX" "sac=$SAC" "aleatoric adaptive=$ALE" "total adaptive=$TOT" \
  "the start (offline MV 14k)=${START//,/+}" "heuristic labels=${LABELS//,/+}" \
  "QR-10 epistemic adaptive, from its 4000-step start=$QR" "the QR-10 start (offline, 4000 steps)=${QSTART//,/+}" \
  "MV epistemic adaptive, from its 4000-step start=$MV4K" "the MV 4000-step start (offline, centred)=${MSTART4K//,/+}" \
  "oracle (session 21's machine)=$ORACLE" "random (session 21's machine)=$RANDOM_" > $D/table.md
runs() { local r; r=$(seeds "$1"); echo "${r/seed/run} x 2 repeats"; }
L_EPI=$(runs $EPI); L_FIX=$(runs $FIX); L_SAC=$(runs $SAC); L_ALE=$(runs $ALE); L_TOT=$(runs $TOT)
# every run x repeat of a method as one list (paired.py's and pool.py's input)
EPI=$(flat $EPI); FIX=$(flat $FIX); SAC=$(flat $SAC); ALE=$(flat $ALE); TOT=$(flat $TOT); QR=$(flat $QR); MV4K=$(flat $MV4K)
{
  echo "# Paired differences on the 60 held-out hard scenes, each scene's mean over every run and repeat of a method (docs/results/online96/paired.py), success / clearing in points"
  echo
  pair "epistemic adaptive ($L_EPI) - the start (14k)" "$EPI" "$START"
  pair "epistemic fixed ($L_FIX) - the start" "$FIX" "$START"
  pair "sac ($L_SAC) - the start" "$SAC" "$START"
  pair "aleatoric adaptive ($L_ALE) - the start" "$ALE" "$START"
  pair "total adaptive ($L_TOT) - the start" "$TOT" "$START"
  pair "epistemic adaptive - epistemic fixed" "$EPI" "$FIX"
  pair "epistemic adaptive - sac" "$EPI" "$SAC"
  pair "epistemic adaptive - aleatoric adaptive" "$EPI" "$ALE"
  pair "epistemic adaptive - total adaptive" "$EPI" "$TOT"
  pair "epistemic fixed - sac" "$FIX" "$SAC"
  pair "total adaptive - sac" "$TOT" "$SAC"
  pair "the start (14k) - labels" "$START" "$LABELS"
  pair "epistemic adaptive - labels" "$EPI" "$LABELS"
  pair "QR-10 epistemic adaptive - its start" "$QR" "$QSTART"
  pair "MV epistemic adaptive from 4000 steps - its start" "$MV4K" "$MSTART4K"
  pair "the QR-10 start - the MV 4000-step start" "$QSTART" "$MSTART4K"
  pair "QR-10 - MV epistemic adaptive, each from its 4000-step start" "$QR" "$MV4K"
  pair "MV epistemic adaptive, from 4000 steps - from 14k" "$MV4K" "$EPI"
  pair "the MV 4000-step start - the MV 14k start" "$MSTART4K" "$START"
  pair "the QR-10 start - the MV 14k start" "$QSTART" "$START"
  pair "QR-10 epistemic adaptive - MV epistemic adaptive from 14k" "$QR" "$EPI"
  true
} > $D/paired.md
mkdir -p $P
for m in epi:$EPI fixed:$FIX sac:$SAC aleatoric:$ALE total:$TOT start:$START labels:$LABELS; do
  pool "${m%%:*}" "${m#*:}"
done
mapfile -t METHODS < <(opt "offline MV 14k (the start, 3 repeats)" $P/start; opt "epistemic adaptive ($L_EPI)" $P/epi
    opt "epistemic fixed ($L_FIX)" $P/fixed; opt "sac ($L_SAC)" $P/sac
    opt "aleatoric adaptive ($L_ALE)" $P/aleatoric; opt "total adaptive ($L_TOT)" $P/total
    opt "heuristic labels" $P/labels; opt oracle $ORACLE; opt random $RANDOM_)
$PY docs/results/twin/make_report.py --runs "${METHODS[@]}" --out $D > /dev/null
$PY - "$D/methods.png" "${METHODS[@]}" <<'PY'
import json, sys
from pathlib import Path
from lerobot_uncgrasp.eval.plots import plot_bars
runs = {s.split("=", 1)[0].split(" (")[0]: json.loads(Path(s.split("=", 1)[1], "metrics.json").read_text()) for s in sys.argv[2:]}
plot_bars(Path(sys.argv[1]), runs, "60 held-out hard bins, 3000 online steps at lr 1e-4: 95 % CI over runs x repeats x scenes",
          error="ci95")
PY
$PY - "${METHODS[@]}" > $D/left.md <<'PY'
import json, sys
from pathlib import Path
print("# What stays in the bin after 25 attempts: objects left per scene by class, and the clearing without each class's losses\n")
print("| method | attempts per scene | left per scene | transparent | curved | irregular | clearing [%] | clearing if every transparent object left the bin [%] |")
print("| --- | --- | --- | --- | --- | --- | --- | --- |")
for spec in sys.argv[1:]:
    name, folder = spec.split("=", 1)
    m = json.loads(Path(folder, "metrics.json").read_text())
    pc, scenes = m["per_class"], m["episodes"]
    total = sum(c["objects_total"] for c in pc.values() if "objects_total" in c)
    left = {k: (c["objects_total"] - c["objects_removed"]) / scenes for k, c in pc.items() if "objects_total" in c}
    removed = total - sum(left.values()) * scenes
    cells = [f"{left.get(k, 0):.2f}" for k in ("transparent", "curved", "irregular")]
    print(f"| {name} | {m['attempts'] / scenes:.1f} | {sum(left.values()):.2f} | " + " | ".join(cells)
          + f" | {100 * removed / total:.1f} | {100 * (removed + left.get('transparent', 0) * scenes) / total:.1f} |")
PY
ALL=(lr4_s8 lr4_s9 lr4_s10 fix4_s8 fix4_s9 fix4_s10 sac4_s8 sac4_s9 sac4_s10 ale4_s8 ale4_s9 tot4_s8 tot4_s9 tot4_s10 qr4_s8 mv4k4_s8)
$PY docs/results/mixed96/runs_table.py $(for r in "${ALL[@]}"; do for b in $D/runs docs/results/online_lr/runs; do
    [ -f $b/$r/online_summary.json ] && { echo $b/$r; break; }; done; done) > $D/runs.md
true
