#!/usr/bin/env bash
# The figures of docs/results/stop_rule/report.md.
#   EVAL    this report's evaluations on the 20 held-out hard scenes (run_scenes.py outputs, retry memory on):
#           offline_minq_T, epi_frames_s{0,1,2}_minq, epi_ens_s{0,1}_minq, sac_frames_s{0,1}_minq, sac_s{2,3}_minq,
#           offline_memory_0.03, offline_memory_0.045
#   VAL     the offline policy on the 20 validation scenes 920001-920020: offline_minq_{0,0.05,0.1,0.15}
#   PREV9   docs/results/offline_labels' evaluations (offline_retry, epi_frames_s*_retry, sac_frames_s*_retry, labels_v,
#           labels_norep, oracle, random)
#   PREV10  docs/results/online_learning's (epi_ens_s0, epi_ens_s1); PREV11 docs/results/online_protocol's (sac_s2_retry, sac_s3_retry)
#   TAU     the stop threshold chosen on VAL
#   EVAL15  session 15's evaluations with TAU: epi_fixed_s{0,1,2}_minq, ale_s{0,1}_minq, tot_s{0,1}_minq,
#           curve/epi_ens_s0_00{0500,1000,1500,2000,2500}_minq, and the shipped checkpoints as they load (NAME_minq)
#   bash docs/results/stop_rule/collect.sh EVAL VAL PREV9 PREV10 PREV11 TAU EVAL15
set -e
EVAL=$1; VAL=$2; PREV9=$3; PREV10=$4; PREV11=$5; TAU=$6; EVAL15=$7; D=docs/results/stop_rule; PY=.venv/bin/python
source docs/results/lib.sh
join() { local IFS=,; echo "$*"; }
EPI=($(epi_adaptive_runs $PREV9 $PREV10))
EPI_STOP=($(have $EVAL epi_frames_s0_minq epi_frames_s1_minq epi_frames_s2_minq epi_ens_s0_minq epi_ens_s1_minq))
SAC=($(sac_runs $PREV9 $PREV11))
SAC_STOP=($(have $EVAL sac_frames_s0_minq sac_frames_s1_minq sac_s2_minq sac_s3_minq))
FIXED_STOP=($(have $EVAL15 epi_fixed_s0_minq epi_fixed_s1_minq epi_fixed_s2_minq))
ALE_STOP=($(have $EVAL15 ale_s0_minq ale_s1_minq)); TOT_STOP=($(have $EVAL15 tot_s0_minq tot_s1_minq))
OTHER_STOP=("${FIXED_STOP[@]}" "${ALE_STOP[@]}" "${TOT_STOP[@]}")
mkdir -p $EVAL/pooled $EVAL15/pooled
$PY docs/results/online96/pool.py $EVAL/pooled/epi_adaptive "${EPI[@]}"
$PY docs/results/online96/pool.py $EVAL/pooled/sac "${SAC[@]}"
[ ${#EPI_STOP[@]} -gt 0 ] && $PY docs/results/online96/pool.py $EVAL/pooled/epi_adaptive_minq "${EPI_STOP[@]}"
[ ${#SAC_STOP[@]} -gt 0 ] && $PY docs/results/online96/pool.py $EVAL/pooled/sac_minq "${SAC_STOP[@]}"
[ ${#FIXED_STOP[@]} -gt 1 ] && $PY docs/results/online96/pool.py $EVAL15/pooled/epi_fixed_minq "${FIXED_STOP[@]}"
[ ${#ALE_STOP[@]} -gt 1 ] && $PY docs/results/online96/pool.py $EVAL15/pooled/aleatoric_minq "${ALE_STOP[@]}"
[ ${#TOT_STOP[@]} -gt 1 ] && $PY docs/results/online96/pool.py $EVAL15/pooled/total_minq "${TOT_STOP[@]}"
{
  echo "# The validation scenes 920001-920020: the offline policy by stop threshold"
  echo
  echo "| min_grasp_q | success [%] | clearing [%] | attempts |"
  echo "| --- | --- | --- | --- |"
  for t in 0 0.05 0.1 0.15; do
    [ -f $VAL/offline_minq_$t/metrics.json ] && $PY -c "
import json; m = json.load(open('$VAL/offline_minq_$t/metrics.json'))
print(f\"| $t | {100 * m['grasp_success_rate']:.1f} ± {100 * m['grasp_success_rate_ci95']:.1f} | {100 * m['clearing_rate']:.1f} ± {100 * m['clearing_rate_ci95']:.1f} | {m['attempts']} |\")"
  done
  echo
  for t in 0.05 0.1 0.15; do pair "tau $t - tau 0 (validation)" $VAL/offline_minq_$t $VAL/offline_minq_0; done
} > $D/validation.md
{
  echo "# Paired differences on the held-out scenes (docs/results/online96/paired.py), success and clearing in points"
  echo
  pair "offline, stop at $TAU - offline" $EVAL/offline_minq_$TAU $PREV9/offline_retry
  pair "offline, stop at $TAU - labels" $EVAL/offline_minq_$TAU $PREV9/labels_v
  pair "offline - labels" $PREV9/offline_retry $PREV9/labels_v
  [ ${#EPI_STOP[@]} -gt 0 ] && pair "epistemic adaptive, stop at $TAU - without (${#EPI_STOP[@]} runs, scene means)" \
      "$(join "${EPI_STOP[@]}")" "$(join "${EPI[@]}")"
  for i in "${!EPI[@]}"; do
    pair "  $(basename ${EPI[$i]}): stop at $TAU - without" $EVAL/$(basename ${EPI[$i]} _retry)_minq ${EPI[$i]}
  done
  [ ${#EPI_STOP[@]} -gt 0 ] && pair "epistemic adaptive, stop at $TAU (${#EPI_STOP[@]} runs) - offline, stop at $TAU" \
      "$(join "${EPI_STOP[@]}")" $EVAL/offline_minq_$TAU
  [ ${#EPI_STOP[@]} -gt 0 ] && pair "epistemic adaptive, stop at $TAU (${#EPI_STOP[@]} runs) - labels" "$(join "${EPI_STOP[@]}")" $PREV9/labels_v
  pair "epistemic adaptive (5 runs) - labels" "$(join "${EPI[@]}")" $PREV9/labels_v
  [ ${#SAC_STOP[@]} -gt 0 ] && pair "sac, stop at $TAU - without (${#SAC_STOP[@]} runs, scene means)" \
      "$(join "${SAC_STOP[@]}")" "$(join "${SAC[@]}")"
  [ ${#EPI_STOP[@]} -gt 0 ] && [ ${#SAC_STOP[@]} -gt 0 ] && pair "epistemic adaptive - sac, both stopping at $TAU, scene means" \
      "$(join "${EPI_STOP[@]}")" "$(join "${SAC_STOP[@]}")"
  for r in 0.03 0.045; do pair "offline, retry memory $r m - 0.015 m" $EVAL/offline_memory_$r $PREV9/offline_retry; done
  # session 15: every other online variant with the rule, against epistemic adaptive and sac with it
  for name in "epistemic fixed" "aleatoric adaptive" "total adaptive"; do
    case $name in
      "epistemic fixed") runs=("${FIXED_STOP[@]}") ;; "aleatoric adaptive") runs=("${ALE_STOP[@]}") ;; *) runs=("${TOT_STOP[@]}") ;;
    esac
    [ ${#runs[@]} -gt 0 ] || continue
    pair "$name, stop at $TAU (${#runs[@]} runs) - offline, stop at $TAU" "$(join "${runs[@]}")" $EVAL/offline_minq_$TAU
    [ ${#EPI_STOP[@]} -gt 0 ] && pair "epistemic adaptive - $name, both stopping at $TAU, scene means" \
        "$(join "${EPI_STOP[@]}")" "$(join "${runs[@]}")"
    [ ${#SAC_STOP[@]} -gt 0 ] && pair "$name - sac, both stopping at $TAU, scene means" "$(join "${runs[@]}")" "$(join "${SAC_STOP[@]}")"
    [ ${#runs[@]} -gt 1 ] && echo "  - on the runs' means, epistemic adaptive - $name: $($PY docs/results/online_protocol/run_level.py "$(join "${EPI_STOP[@]}")" "$(join "${runs[@]}")" | tr '\n' ' ')"
  done
  [ ${#OTHER_STOP[@]} -gt 1 ] && pair "epistemic adaptive - the other UCB runs (${#OTHER_STOP[@]}: fixed, aleatoric, total), all stopping at $TAU, scene means" \
      "$(join "${EPI_STOP[@]}")" "$(join "${OTHER_STOP[@]}")"
  [ ${#OTHER_STOP[@]} -gt 1 ] && pair "the other UCB runs - sac, all stopping at $TAU, scene means" "$(join "${OTHER_STOP[@]}")" "$(join "${SAC_STOP[@]}")"
  for c in 000500 001000 001500 002000 002500; do
    pair "curve, epistemic adaptive s0 at $c steps, stop at $TAU - offline, stop at $TAU" $EVAL15/curve/epi_ens_s0_${c}_minq $EVAL/offline_minq_$TAU
  done
  true
} > $D/paired.md
RUNS_ARGS=("offline=$PREV9/offline_retry" "offline, stop at $TAU=$EVAL/offline_minq_$TAU"
           "epistemic adaptive (5 runs)=$EVAL/pooled/epi_adaptive")
[ ${#EPI_STOP[@]} -gt 0 ] && RUNS_ARGS+=("epistemic adaptive, stop at $TAU (${#EPI_STOP[@]} runs)=$EVAL/pooled/epi_adaptive_minq")
RUNS_ARGS+=("sac (4 runs)=$EVAL/pooled/sac")
[ ${#SAC_STOP[@]} -gt 0 ] && RUNS_ARGS+=("sac, stop at $TAU (${#SAC_STOP[@]} runs)=$EVAL/pooled/sac_minq")
[ ${#FIXED_STOP[@]} -gt 1 ] && RUNS_ARGS+=("epistemic fixed, stop at $TAU (${#FIXED_STOP[@]} runs)=$EVAL15/pooled/epi_fixed_minq")
[ ${#ALE_STOP[@]} -gt 1 ] && RUNS_ARGS+=("aleatoric adaptive, stop at $TAU (${#ALE_STOP[@]} runs)=$EVAL15/pooled/aleatoric_minq")
[ ${#TOT_STOP[@]} -gt 1 ] && RUNS_ARGS+=("total adaptive, stop at $TAU (${#TOT_STOP[@]} runs)=$EVAL15/pooled/total_minq")
RUNS_ARGS+=("offline, retry memory 0.03 m=$EVAL/offline_memory_0.03" "offline, retry memory 0.045 m=$EVAL/offline_memory_0.045")
RUNS_ARGS+=(labels=$PREV9/labels_v "labels no-repeat=$PREV9/labels_norep" oracle=$PREV9/oracle random=$PREV9/random)
$PY docs/results/twin/make_report.py --runs "${RUNS_ARGS[@]}" --out $D
keep_metrics $D $EVAL
[ -n "$EVAL15" ] && keep_metrics $D $EVAL15 $(cd $EVAL15 && ls -d *_minq curve/*_minq pooled/*_minq 2>/dev/null)
keep_metrics $D/validation $VAL offline_minq_0 offline_minq_0.05 offline_minq_0.1 offline_minq_0.15
