#!/usr/bin/env bash
# The figures of docs/results/online_frames/report.md from the runs' folders: RUNS holds the online runs
# (epi_frames_s0..2), EVAL their evaluations (docs/results/twin/run_scenes.py outputs: offline, offline_norep,
# labels, labels_norep, shipped_online, <run>, <run>_norep, curve/<run>_<step>).
#   bash docs/results/online_frames/collect.sh RUNS EVAL
set -e
RUNS=$1; EVAL=$2; D=docs/results/online_frames; PY=.venv/bin/python
runs=$(cd $EVAL && ls -d epi_frames_s[0-9] 2>/dev/null)
for p in "" _norep; do
  echo "epi_frames$p pooled: $($PY docs/results/online96/pool.py $EVAL/pooled/epi_frames$p $(for r in $runs; do echo $EVAL/$r$p; done))"
done
for r in $runs; do
  echo "$r vs offline: $($PY docs/results/online96/paired.py $EVAL/$r $EVAL/offline | tr '\n' ' ')"
  echo "$r no-repeat vs offline no-repeat: $($PY docs/results/online96/paired.py $EVAL/${r}_norep $EVAL/offline_norep | tr '\n' ' ')"
done
$PY docs/results/twin/make_report.py --runs offline=$EVAL/offline_v "offline no-repeat=$EVAL/offline_norep" \
    "epistemic adaptive + frames=$EVAL/pooled/epi_frames" "epistemic adaptive + frames no-repeat=$EVAL/pooled/epi_frames_norep" \
    "shipped online (mixed96 s0)=$EVAL/shipped_online_v" labels=$EVAL/labels_v "labels no-repeat=$EVAL/labels_norep" \
    oracle=$EVAL/oracle random=$EVAL/random --out $D
$PY $D/curve.py $EVAL $EVAL/labels_v $runs
$PY $D/verdicts.py offline=$EVAL/offline_v labels=$EVAL/labels_v "shipped online=$EVAL/shipped_online_v" \
    $(for r in $runs; do echo "$r=$EVAL/$r"; done) > $D/verdicts.md
$PY docs/results/mixed96/runs_table.py $(for r in $runs; do echo $RUNS/$r; done) > $D/runs.md
source docs/results/lib.sh
keep_metrics $D $EVAL
keep_runs $D $RUNS $runs
