#!/usr/bin/env bash
# The figures of docs/results/quantiles/report.md.
#   RUNS   this report's runs: qr20, qr100 (lerobot-train), qr20_epi_s0, qr100_epi_s0 (online), mv_crop48
#   EVAL   their evaluations (docs/results/twin/run_scenes.py, retry memory on): offline_mv_crop48, offline_qr20,
#          offline_qr100, qr20_epi_s0, qr100_epi_s0
#   PREV11 docs/results/online_protocol's runs folder, its evaluations in PREV11/eval (offline_qr10, qr_epi_s0)
#   PREV9  docs/results/offline_labels' evaluations (offline_retry, labels_v, labels_norep, oracle, random)
#   bash docs/results/quantiles/collect.sh RUNS EVAL PREV11 PREV9
set -e
RUNS=$1; EVAL=$2; PREV11=$3; PREV9=$4; D=docs/results/quantiles; PY=.venv/bin/python
source docs/results/lib.sh
{
  echo "# Paired differences (docs/results/online96/paired.py), success and clearing in points"
  echo
  pair "offline MV, 48x48 crops - 64x64 crops (shipped)" $EVAL/offline_mv_crop48 $PREV9/offline_retry
  pair "offline QR-10 - offline MV" $PREV11/eval/offline_qr10 $PREV9/offline_retry
  for k in 20 100; do pair "offline QR-$k - offline QR-10" $EVAL/offline_qr$k $PREV11/eval/offline_qr10; done
  pair "QR-10 epistemic adaptive s0 - offline QR-10" $PREV11/eval/qr_epi_s0 $PREV11/eval/offline_qr10
  for k in 20 100; do
    pair "QR-$k epistemic adaptive s0 - offline QR-$k" $EVAL/qr${k}_epi_s0 $EVAL/offline_qr$k
    pair "QR-$k epistemic adaptive s0 - QR-10 epistemic adaptive s0" $EVAL/qr${k}_epi_s0 $PREV11/eval/qr_epi_s0
  done
} > $D/paired.md
ROWS=("offline MV (64x64 crops)=$PREV9/offline_retry")
[ -f $EVAL/offline_mv_crop48/metrics.json ] && ROWS+=("offline MV, 48x48 crops=$EVAL/offline_mv_crop48")
ROWS+=("offline QR-10=$PREV11/eval/offline_qr10")
for k in 20 100; do [ -f $EVAL/offline_qr$k/metrics.json ] && ROWS+=("offline QR-$k=$EVAL/offline_qr$k"); done
ROWS+=("QR-10 epistemic adaptive s0=$PREV11/eval/qr_epi_s0")
for k in 20 100; do [ -f $EVAL/qr${k}_epi_s0/metrics.json ] && ROWS+=("QR-$k epistemic adaptive s0=$EVAL/qr${k}_epi_s0"); done
ROWS+=(labels=$PREV9/labels_v "labels no-repeat=$PREV9/labels_norep" oracle=$PREV9/oracle random=$PREV9/random)
$PY docs/results/twin/make_report.py --runs "${ROWS[@]}" --out $D
ONLINE=("$PREV11/qr_epi_s0" $(for k in 20 100; do [ -f $RUNS/qr${k}_epi_s0/online_summary.json ] && echo $RUNS/qr${k}_epi_s0; done; true))
$PY docs/results/mixed96/runs_table.py "${ONLINE[@]}" > $D/runs.md
$PY docs/results/online_frames/verdicts.py "offline QR-10=$PREV11/eval/offline_qr10" "QR-10 online=$PREV11/eval/qr_epi_s0" \
    $(for r in $(have $EVAL offline_qr20 qr20_epi_s0 offline_qr100 qr100_epi_s0); do echo "$(basename $r)=$r"; done) labels=$PREV9/labels_v > $D/verdicts.md
keep_metrics $D $EVAL offline_mv_crop48 offline_qr20 offline_qr100 qr20_epi_s0 qr100_epi_s0
keep_metrics $D $PREV11/eval offline_qr10 qr_epi_s0
keep_runs $D $RUNS qr20_epi_s0 qr100_epi_s0
keep_runs $D $PREV11 qr_epi_s0
for r in mv_crop48 qr20 qr100; do  # lerobot-train's logged steps: the cost of one step
  [ -f $RUNS/$r.log ] && grep -a -o "step:[0-9K]* .*step_s:[0-9.]*" $RUNS/$r.log > $D/train_$r.txt || true
done
true
