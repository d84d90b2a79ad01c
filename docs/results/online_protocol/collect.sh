#!/usr/bin/env bash
# The figures of docs/results/online_protocol/report.md.
#   RUNS   this report's online runs (sac_s2, sac_s3, epi_fixed_s*, ale_s*, tot_s*, qr_epi_s0)
#   EVAL   their evaluations (docs/results/twin/run_scenes.py outputs, retry memory on; sac_s2_retry and sac_s3_retry
#          turn it back on for the two sac runs that learned without it), and offline_qr10,
#          epi_ens_s{0,1}_lcb1, curve_*
#   PREV9  docs/results/offline_labels' evaluations (offline_retry, epi_frames_s{0,1,2}_retry, sac_frames_s{0,1}_retry,
#          labels_v, labels_norep, oracle, random)
#   PREV10 docs/results/online_learning's evaluations (epi_ens_s0, epi_ens_s1)
#   bash docs/results/online_protocol/collect.sh RUNS EVAL PREV9 PREV10
set -e
RUNS=$1; EVAL=$2; PREV9=$3; PREV10=$4; D=docs/results/online_protocol; PY=.venv/bin/python
source docs/results/lib.sh
join() { local IFS=,; echo "$*"; }
EPI_ADAPTIVE=($(epi_adaptive_runs $PREV9 $PREV10))
SAC=($(sac_runs $PREV9 $EVAL))
FIXED=($(have $EVAL epi_fixed_s0 epi_fixed_s1 epi_fixed_s2))
ALE=($(have $EVAL ale_s0 ale_s1)); TOT=($(have $EVAL tot_s0 tot_s1))
mkdir -p $EVAL/pooled
$PY docs/results/online96/pool.py $EVAL/pooled/epi_adaptive "${EPI_ADAPTIVE[@]}"
$PY docs/results/online96/pool.py $EVAL/pooled/sac "${SAC[@]}"
[ ${#FIXED[@]} -gt 0 ] && $PY docs/results/online96/pool.py $EVAL/pooled/epi_fixed "${FIXED[@]}"
[ ${#ALE[@]} -gt 1 ] && $PY docs/results/online96/pool.py $EVAL/pooled/aleatoric "${ALE[@]}"
[ ${#TOT[@]} -gt 1 ] && $PY docs/results/online96/pool.py $EVAL/pooled/total "${TOT[@]}"
{
  echo "# Paired differences (docs/results/online96/paired.py), success and clearing in points"
  echo
  pair "epistemic adaptive (5 runs) - offline" "$(join "${EPI_ADAPTIVE[@]}")" $PREV9/offline_retry
  pair "sac (${#SAC[@]} runs) - offline" "$(join "${SAC[@]}")" $PREV9/offline_retry
  [ ${#FIXED[@]} -gt 0 ] && pair "epistemic fixed (${#FIXED[@]} runs) - offline" "$(join "${FIXED[@]}")" $PREV9/offline_retry
  pair "epistemic adaptive (5 runs) - sac (${#SAC[@]} runs), scene means" "$(join "${EPI_ADAPTIVE[@]}")" "$(join "${SAC[@]}")"
  OTHER_UCB=("${FIXED[@]}" "${ALE[@]}" "${TOT[@]}")
  [ ${#OTHER_UCB[@]} -gt 1 ] && pair "the other UCB runs (${#OTHER_UCB[@]}: fixed, aleatoric, total) - sac, scene means" \
      "$(join "${OTHER_UCB[@]}")" "$(join "${SAC[@]}")"
  [ ${#OTHER_UCB[@]} -gt 1 ] && pair "epistemic adaptive (5 runs) - the other UCB runs, scene means" \
      "$(join "${EPI_ADAPTIVE[@]}")" "$(join "${OTHER_UCB[@]}")"
  echo "- on the runs' means (docs/results/online_protocol/run_level.py):"
  echo "  - epistemic adaptive - sac: $($PY $D/run_level.py "$(join "${EPI_ADAPTIVE[@]}")" "$(join "${SAC[@]}")" | tr '\n' ' ')"
  [ ${#OTHER_UCB[@]} -gt 1 ] && echo "  - the other UCB runs - sac: $($PY $D/run_level.py "$(join "${OTHER_UCB[@]}")" "$(join "${SAC[@]}")" | tr '\n' ' ')"
  for r in $(have $EVAL ale_s0 tot_s0); do pair "$(basename $r) - offline" $r $PREV9/offline_retry; done
  # the uncertainty types at the same cosine delta, each against epistemic adaptive
  for v in aleatoric:ale total:tot; do
    runs=($(have $EVAL ${v#*:}_s0 ${v#*:}_s1)); name=${v%:*}
    [ ${#runs[@]} -gt 1 ] || continue
    pair "$name adaptive (${#runs[@]} runs) - offline" "$(join "${runs[@]}")" $PREV9/offline_retry
    pair "$name adaptive (${#runs[@]} runs) - epistemic adaptive (5 runs), scene means" "$(join "${runs[@]}")" "$(join "${EPI_ADAPTIVE[@]}")"
    echo "  - on the runs' means, $name - epistemic adaptive: $($PY $D/run_level.py "$(join "${runs[@]}")" "$(join "${EPI_ADAPTIVE[@]}")" | tr '\n' ' ')"
  done
  for r in $(have $EVAL ale_s0 tot_s0 epi_fixed_s0); do pair "$(basename $r) - epistemic adaptive s0" $r $PREV10/epi_ens_s0; done
  pair "QR-10 epistemic adaptive s0 - offline QR-10" $EVAL/qr_epi_s0 $EVAL/offline_qr10
  pair "offline QR-10 - offline MV" $EVAL/offline_qr10 $PREV9/offline_retry
  for s in s0 s1; do
    pair "epistemic adaptive $s, greedy by Q - std - by Q" $EVAL/epi_ens_${s}_lcb1 $PREV10/epi_ens_$s
  done
  true
} > $D/paired.md
RUNS_ARGS=("offline MV=$PREV9/offline_retry")
[ -f $EVAL/offline_qr10/metrics.json ] && RUNS_ARGS+=("offline QR-10=$EVAL/offline_qr10")
RUNS_ARGS+=("epistemic adaptive (5 runs)=$EVAL/pooled/epi_adaptive")
[ ${#FIXED[@]} -gt 0 ] && RUNS_ARGS+=("epistemic fixed (${#FIXED[@]} runs)=$EVAL/pooled/epi_fixed")
[ ${#ALE[@]} -gt 1 ] && RUNS_ARGS+=("aleatoric adaptive (${#ALE[@]} runs)=$EVAL/pooled/aleatoric")
[ ${#ALE[@]} -eq 1 ] && RUNS_ARGS+=("aleatoric adaptive s0=${ALE[0]}")
[ ${#TOT[@]} -gt 1 ] && RUNS_ARGS+=("total adaptive (${#TOT[@]} runs)=$EVAL/pooled/total")
[ ${#TOT[@]} -eq 1 ] && RUNS_ARGS+=("total adaptive s0=${TOT[0]}")
[ -f $EVAL/qr_epi_s0/metrics.json ] && RUNS_ARGS+=("QR-10 epistemic adaptive s0=$EVAL/qr_epi_s0")
RUNS_ARGS+=("sac (${#SAC[@]} runs)=$EVAL/pooled/sac")
for s in s0 s1; do
  [ -f $EVAL/epi_ens_${s}_lcb1/metrics.json ] && RUNS_ARGS+=("epistemic adaptive $s, greedy by Q - std=$EVAL/epi_ens_${s}_lcb1")
done
RUNS_ARGS+=(labels=$PREV9/labels_v "labels no-repeat=$PREV9/labels_norep" oracle=$PREV9/oracle random=$PREV9/random)
$PY docs/results/twin/make_report.py --runs "${RUNS_ARGS[@]}" --out $D
ONLINE=$(for r in sac_s2 sac_s3 epi_fixed_s0 epi_fixed_s1 epi_fixed_s2 ale_s0 ale_s1 tot_s0 tot_s1 qr_epi_s0; do [ -f $RUNS/$r/online_summary.json ] && echo $RUNS/$r; done; true)
$PY docs/results/mixed96/runs_table.py $ONLINE > $D/runs.md
$PY docs/results/online_frames/verdicts.py offline=$PREV9/offline_retry "epistemic adaptive s0=$PREV10/epi_ens_s0" \
    $(for r in $(have $EVAL epi_fixed_s0 ale_s0 tot_s0 sac_s2_retry qr_epi_s0); do echo "$(basename $r)=$r"; done) labels=$PREV9/labels_v > $D/verdicts.md
keep_metrics $D $EVAL
keep_runs $D $RUNS $(for r in $ONLINE; do basename $r; done)
