#!/usr/bin/env bash
# The figures of docs/results/online_learning/report.md. RUNS holds this report's online runs (epi_ens_s0, epi_ens_s1,
# epi_aug_s0, epi_disc_s0), EVAL their evaluations (docs/results/twin/run_scenes.py outputs, retry memory on), PREV
# docs/results/offline_labels' evaluation folder (offline_retry, epi_frames_s{0,1,2}_retry, sac_frames_s{0,1}_retry,
# labels_v, labels_norep, oracle, random), BENCH benchmarks/bench_online.py's --out JSON.
#   bash docs/results/online_learning/collect.sh RUNS EVAL PREV BENCH
set -e
RUNS=$1; EVAL=$2; PREV=$3; BENCH=$4; D=docs/results/online_learning; PY=.venv/bin/python
ens=$(cd $EVAL && ls -d epi_ens_s[0-9])
$PY docs/results/online96/pool.py $EVAL/pooled_epi_ens $(for r in $ens; do echo $EVAL/$r; done)
for r in $ens epi_aug_s0 epi_disc_s0; do
  [ -d $EVAL/$r ] || continue
  echo "$r vs offline: $($PY docs/results/online96/paired.py $EVAL/$r $PREV/offline_retry | tr '\n' ' ')"
  echo "$r vs per-agent s0: $($PY docs/results/online96/paired.py $EVAL/$r $PREV/epi_frames_s0_retry | tr '\n' ' ')"
done
echo "ensemble pooled vs offline: $($PY docs/results/online96/paired.py $(echo $ens | sed "s#\([^ ]*\)#$EVAL/\1#g; s# #,#g") $PREV/offline_retry | tr '\n' ' ')"
echo "per-agent pooled vs offline: $($PY docs/results/online96/paired.py $PREV/epi_frames_s0_retry,$PREV/epi_frames_s1_retry,$PREV/epi_frames_s2_retry $PREV/offline_retry | tr '\n' ' ')"
for r in epi_aug_s0 epi_disc_s0; do
  [ -d $EVAL/$r ] && echo "$r vs ensemble s0: $($PY docs/results/online96/paired.py $EVAL/$r $EVAL/epi_ens_s0 | tr '\n' ' ')"
done
$PY docs/results/twin/make_report.py --runs "offline (retry memory)=$PREV/offline_retry" \
    "epistemic adaptive, per-agent learners=$PREV/pooled_epi_frames_retry" \
    "epistemic adaptive, ensemble learner=$EVAL/pooled_epi_ens" \
    "epistemic adaptive, ensemble learner, transitions augmented=$EVAL/epi_aug_s0" \
    "epistemic adaptive, ensemble learner, outcome disc=$EVAL/epi_disc_s0" \
    "sac, per-agent learners=$PREV/pooled_sac_frames_retry" \
    labels=$PREV/labels_v "labels no-repeat=$PREV/labels_norep" oracle=$PREV/oracle random=$PREV/random --out $D
$PY docs/results/online_frames/verdicts.py offline=$PREV/offline_retry "per-agent s0=$PREV/epi_frames_s0_retry" \
    $(for r in $ens epi_aug_s0 epi_disc_s0; do [ -d $EVAL/$r ] && echo "$r=$EVAL/$r"; done) labels=$PREV/labels_v > $D/verdicts.md
$PY docs/results/mixed96/runs_table.py $(for r in $ens epi_aug_s0 epi_disc_s0; do [ -d $RUNS/$r ] && echo $RUNS/$r; done) > $D/runs.md
source docs/results/lib.sh
keep_metrics $D $EVAL
keep_runs $D $RUNS $ens epi_aug_s0 epi_disc_s0
cp $BENCH $D/bench_online.json
