#!/usr/bin/env bash
# The figures of docs/results/offline_labels/report.md from the evaluation folders (EVAL: run_scenes.py outputs) and the
# attempt logs of pick_outcomes.py (ATTEMPTS: greedy.jsonl, retry.jsonl).
#   bash docs/results/offline_labels/collect.sh EVAL ATTEMPTS
set -e
EVAL=$1; ATTEMPTS=$2; D=docs/results/offline_labels; PY=.venv/bin/python
$PY docs/results/online96/pool.py $EVAL/pooled_epi_frames_retry $EVAL/epi_frames_s{0,1,2}_retry
$PY docs/results/online96/pool.py $EVAL/pooled_sac_frames_retry $EVAL/sac_frames_s{0,1}_retry
for r in epi_frames_s0 epi_frames_s1 epi_frames_s2 sac_frames_s0 sac_frames_s1; do
  echo "$r with the memory vs offline with the memory: $($PY docs/results/online96/paired.py $EVAL/${r}_retry $EVAL/offline_retry | tr '\n' ' ')"
done
echo "pooled: $($PY docs/results/online96/paired.py $EVAL/epi_frames_s0_retry,$EVAL/epi_frames_s1_retry,$EVAL/epi_frames_s2_retry $EVAL/offline_retry | tr '\n' ' ')"
$PY docs/results/twin/make_report.py --runs "offline greedy=$EVAL/offline_v" "offline, retry memory=$EVAL/offline_retry" \
    "offline, eval no-repeat=$EVAL/offline_norep" "offline, eval no-repeat x2=$EVAL/offline_norep_x2" \
    "offline, retry memory, lcb 1=$EVAL/offline_retry_lcb1" "offline, retry memory, min_grasp_q 0.2=$EVAL/offline_retry_minq02" \
    "quarter turns + cosine, retry memory=$EVAL/qc_retry" "quarter turns + cosine, greedy=$EVAL/qc_greedy" \
    "epistemic adaptive + frames, retry memory=$EVAL/pooled_epi_frames_retry" "sac + frames, retry memory=$EVAL/pooled_sac_frames_retry" \
    "epistemic adaptive + frames, beta 1, retry memory=$EVAL/epi_b1_s0_retry" "epistemic adaptive + frames, beta 1, greedy=$EVAL/epi_b1_s0" \
    labels=$EVAL/labels_v "labels no-repeat=$EVAL/labels_norep" "labels near 0.95=$EVAL/labels_near0.95" \
    "labels near 0.9=$EVAL/labels_near0.9" oracle=$EVAL/oracle random=$EVAL/random --out $D
$PY docs/results/online_frames/verdicts.py offline=$EVAL/offline_v "offline retry=$EVAL/offline_retry" \
    "online s0 retry=$EVAL/epi_frames_s0_retry" labels=$EVAL/labels_v "labels no-repeat=$EVAL/labels_norep" > $D/verdicts.md
mkdir -p $D/attempts
cp $ATTEMPTS/greedy.jsonl $ATTEMPTS/retry.jsonl $D/attempts/
for f in greedy retry; do $PY $D/pick_outcomes.py --summary $D/attempts/$f.jsonl; done > $D/attempts/summary.md
$PY $D/plot_picks.py $D/picks.png "greedy=$D/attempts/greedy.jsonl" "retry memory=$D/attempts/retry.jsonl"
source docs/results/lib.sh
keep_metrics $D $EVAL
