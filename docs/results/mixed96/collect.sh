#!/usr/bin/env bash
# The figures of docs/results/mixed96/report.md from the runs' folders: RUNS holds the online runs, EVAL their
# evaluations (docs/results/twin/run_scenes.py outputs), TWIN the twin report's reference runs.
#   bash docs/results/mixed96/collect.sh RUNS EVAL TWIN
set -e
RUNS=$1; EVAL=$2; TWIN=$3; D=docs/results/mixed96; PY=.venv/bin/python
for m in epi_adaptive sac; do
  for p in "" _norep; do
    dirs=$(ls -d $EVAL/${m}_s[0-9]$p $EVAL/${m}_s[0-9]_rerun$p 2>/dev/null || true)
    [ -n "$dirs" ] && echo "$m$p: $($PY docs/results/online96/pool.py $EVAL/pooled/$m$p $dirs)"
  done
done
for e in $(ls -d $EVAL/*_s[0-9] $EVAL/*_s[0-9]_rerun 2>/dev/null); do
  n=$(basename $e)
  echo "$n vs offline: $($PY docs/results/online96/paired.py $e $EVAL/offline | tr '\n' ' ')"
  [ -d ${e}_norep ] && echo "$n no-repeat vs offline no-repeat: $($PY docs/results/online96/paired.py ${e}_norep $EVAL/offline_norep | tr '\n' ' ')"
done
runs=(); for r in offline offline_norep offline_regular_norep pooled/epi_adaptive pooled/epi_adaptive_norep pooled/sac pooled/sac_norep \
         epi_adaptive_lr1e-4_s0 epi_adaptive_lr1e-4_s0_norep epi_fixed_s0 epi_fixed_s0_norep; do
  [ -f $EVAL/$r/metrics.json ] && runs+=("$(echo $r | sed 's#pooled/##; s#_norep# no-repeat#; s#_# #g')=$EVAL/$r")
done
$PY docs/results/twin/make_report.py --runs "${runs[@]}" labels=$TWIN/labels "labels no-repeat=$EVAL/labels_norep" \
    oracle=$TWIN/oracle2 random=$TWIN/random --out $D
done_runs=$(ls $RUNS/*/online_summary.json | xargs -n1 dirname)
$PY $D/runs_table.py $done_runs > $D/runs.md
source docs/results/lib.sh
keep_metrics $D $EVAL
keep_runs $D $RUNS $(for r in $done_runs; do basename $r; done)
