#!/usr/bin/env bash
# The figures of docs/results/held_out_60/report.md: every policy of docs/results/retry_area on 60 held-out hard scenes
# (910001-910060), both decision rules, the references beside them.
#   AREA   docs/results/retry_area's evaluations on 910001-910020 (the same policies and overrides)
#   PREV9  docs/results/offline_labels' labels_v, oracle, random on 910001-910020
#   REF    this report's oracle_mass_blind on 910001-910020
#   MORE   this report's evaluations on 910021-910060 (queue.sh's names)
#   ALL    where the 60-scene evaluations are assembled (episodes of both, metrics.json over the 60)
#   bash docs/results/held_out_60/collect.sh AREA PREV9 REF MORE ALL
set -e
AREA=$1; PREV9=$2; REF=$3; MORE=$4; ALL=$5; D=docs/results/held_out_60; PY=.venv/bin/python
source docs/results/lib.sh
join() { local IFS=,; echo "$*"; }
SEEDS=$(seq -s, 910001 910060)
assemble() {  # NAME FIRST20: ALL/NAME from FIRST20's and MORE/NAME's episodes, when both have all their scenes
  local name=$1 first=$2
  [ -f $first/metrics.json ] && [ -f $MORE/$name/metrics.json ] || return 0
  mkdir -p $ALL/$name/episodes
  cp $first/episodes/*.pkl $MORE/$name/episodes/*.pkl $ALL/$name/episodes/
  $PY docs/results/twin/run_scenes.py $name $ALL/$name $SEEDS --finalize > /dev/null
}
EPI_NAMES=(epi_frames_s0 epi_frames_s1 epi_frames_s2 epi_ens_s0 epi_ens_s1)
SAC_NAMES=(sac_frames_s0 sac_frames_s1 sac_s2 sac_s3)
FIXED_NAMES=(epi_fixed_s0 epi_fixed_s1 epi_fixed_s2)
for n in offline offline_qr10 qr_epi_s0 "${EPI_NAMES[@]}" "${SAC_NAMES[@]}" "${FIXED_NAMES[@]}" ale_s0 ale_s1 tot_s0 tot_s1; do
  assemble $n $AREA/$n
done
for n in labels_v oracle random; do assemble $n $PREV9/$n; done
assemble oracle_mass_blind $REF/oracle_mass_blind
EPI=($(have $ALL "${EPI_NAMES[@]}")); SAC=($(have $ALL "${SAC_NAMES[@]}")); FIXED=($(have $ALL "${FIXED_NAMES[@]}"))
ALE=($(have $ALL ale_s0 ale_s1)); TOT=($(have $ALL tot_s0 tot_s1))
mkdir -p $ALL/pooled
for group in EPI SAC FIXED ALE TOT; do
  declare -n members=$group
  [ ${#members[@]} -gt 0 ] && $PY docs/results/online96/pool.py $ALL/pooled/${group,,} "${members[@]}" > /dev/null
done
{
  echo "# Paired differences on the 60 held-out scenes (docs/results/online96/paired.py), success and clearing in points"
  echo
  pair "offline MV - labels" $ALL/offline $ALL/labels_v
  pair "offline QR-10 - labels" $ALL/offline_qr10 $ALL/labels_v
  pair "epistemic adaptive (${#EPI[@]} runs) - offline" "$(join "${EPI[@]}")" $ALL/offline
  pair "epistemic adaptive - labels" "$(join "${EPI[@]}")" $ALL/labels_v
  pair "epistemic adaptive - sac, scene means" "$(join "${EPI[@]}")" "$(join "${SAC[@]}")"
  pair "epistemic adaptive - epistemic fixed, scene means" "$(join "${EPI[@]}")" "$(join "${FIXED[@]}")"
  pair "epistemic adaptive - aleatoric, scene means" "$(join "${EPI[@]}")" "$(join "${ALE[@]}")"
  pair "epistemic adaptive - total, scene means" "$(join "${EPI[@]}")" "$(join "${TOT[@]}")"
  pair "sac (${#SAC[@]} runs) - offline" "$(join "${SAC[@]}")" $ALL/offline
  pair "QR-10 epistemic adaptive s0 - offline QR-10" $ALL/qr_epi_s0 $ALL/offline_qr10
  pair "epistemic adaptive MV s0 (shipped) - offline MV (shipped)" $ALL/epi_frames_s0 $ALL/offline
  pair "oracle, mass-blind - oracle" $ALL/oracle_mass_blind $ALL/oracle
  echo
  echo "On the runs' means (docs/results/online_protocol/run_level.py, Welch):"
  for other in SAC FIXED ALE TOT; do
    declare -n members=$other
    [ ${#members[@]} -gt 1 ] && echo "- epistemic adaptive - ${other,,}: $($PY docs/results/online_protocol/run_level.py \
        "$(join "${EPI[@]}")" "$(join "${members[@]}")" | tr '\n' ' ')"
  done
  true
} > $D/paired.md
RUNS_ARGS=("offline MV=$ALL/offline" "offline QR-10=$ALL/offline_qr10"
           "epistemic adaptive (${#EPI[@]} runs)=$ALL/pooled/epi" "epistemic fixed (${#FIXED[@]} runs)=$ALL/pooled/fixed"
           "aleatoric adaptive (${#ALE[@]} runs)=$ALL/pooled/ale" "total adaptive (${#TOT[@]} runs)=$ALL/pooled/tot"
           "sac (${#SAC[@]} runs)=$ALL/pooled/sac" "QR-10 epistemic adaptive s0=$ALL/qr_epi_s0"
           labels=$ALL/labels_v oracle=$ALL/oracle "oracle, mass-blind=$ALL/oracle_mass_blind" random=$ALL/random)
$PY docs/results/twin/make_report.py --runs "${RUNS_ARGS[@]}" --out $D
$PY $D/plot_headline.py $D/headline.png "${RUNS_ARGS[@]}"
keep_metrics $D $ALL
