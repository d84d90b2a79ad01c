#!/usr/bin/env bash
# The figures of docs/results/retry_area/report.md.
#   AREA   this report's evaluations on the 20 held-out hard scenes with the stop rule and retry_area_radius 0.045:
#          offline, offline_qr10, qr_epi_s0, epi_frames_s{0,1,2}, epi_ens_s{0,1}, sac_frames_s{0,1}, sac_s{2,3},
#          epi_fixed_s{0,1,2}, ale_s{0,1}, tot_s{0,1}
#   VAL    the validation runs offline_area_{0.03,0.045}; STOP14 / STOP15 docs/results/stop_rule's evaluations with the
#          rule alone (session 14: offline_minq_0.1, epi_*_minq, sac_*_minq, and its VAL14/offline_minq_0.1; session 15:
#          the other variants and the shipped QR checkpoints); PREV9 docs/results/offline_labels' (labels_v, oracle, random)
#   bash docs/results/retry_area/collect.sh AREA VAL STOP14 VAL14 STOP15 PREV9
set -e
AREA=$1; VAL=$2; STOP14=$3; VAL14=$4; STOP15=$5; PREV9=$6; D=docs/results/retry_area; PY=.venv/bin/python
source docs/results/lib.sh
join() { local IFS=,; echo "$*"; }
EPI_NAMES=(epi_frames_s0 epi_frames_s1 epi_frames_s2 epi_ens_s0 epi_ens_s1)
SAC_NAMES=(sac_frames_s0 sac_frames_s1 sac_s2 sac_s3)
OTHER_NAMES=(epi_fixed_s0 epi_fixed_s1 epi_fixed_s2 ale_s0 ale_s1 tot_s0 tot_s1)
with_suffix() { local base=$1 suffix=$2 n; shift 2; for n in "$@"; do echo $base/$n$suffix; done; }
EPI=($(have $AREA "${EPI_NAMES[@]}")); EPI_STOP=($(with_suffix $STOP14 _minq "${EPI_NAMES[@]}"))
SAC=($(have $AREA "${SAC_NAMES[@]}")); SAC_STOP=($(with_suffix $STOP14 _minq "${SAC_NAMES[@]}"))
OTHER=($(have $AREA "${OTHER_NAMES[@]}")); OTHER_STOP=($(with_suffix $STOP15 _minq "${OTHER_NAMES[@]}"))
mkdir -p $AREA/pooled
$PY docs/results/online96/pool.py $AREA/pooled/epi_adaptive "${EPI[@]}"
$PY docs/results/online96/pool.py $AREA/pooled/sac "${SAC[@]}"
[ ${#OTHER[@]} -eq ${#OTHER_NAMES[@]} ] && $PY docs/results/online96/pool.py $AREA/pooled/other_ucb "${OTHER[@]}"
{
  echo "# Paired differences (docs/results/online96/paired.py), success and clearing in points"
  echo
  for r in 0.03 0.045; do pair "validation, offline: area $r m - none" $VAL/offline_area_$r $VAL14/offline_minq_0.1; done
  pair "offline: area - none" $AREA/offline $STOP14/offline_minq_0.1
  pair "offline with the area memory - labels" $AREA/offline $PREV9/labels_v
  pair "offline QR-10: area - none" $AREA/offline_qr10 $STOP15/offline-qr10-n3-96x128-mixed_minq
  pair "offline QR-10 with the area memory - labels" $AREA/offline_qr10 $PREV9/labels_v
  for n in "${EPI_NAMES[@]}" "${SAC_NAMES[@]}"; do pair "  $n: area - none" $AREA/$n $STOP14/${n}_minq; done
  pair "epistemic adaptive (${#EPI[@]} runs): area - none, scene means" "$(join "${EPI[@]}")" "$(join "${EPI_STOP[@]}")"
  pair "sac (${#SAC[@]} runs): area - none, scene means" "$(join "${SAC[@]}")" "$(join "${SAC_STOP[@]}")"
  [ ${#OTHER[@]} -eq ${#OTHER_NAMES[@]} ] && pair "the other UCB runs (7): area - none, scene means" \
      "$(join "${OTHER[@]}")" "$(join "${OTHER_STOP[@]}")"
  pair "QR-10 epistemic adaptive s0: area - none" $AREA/qr_epi_s0 $STOP15/epistemic-adaptive-qr10-n3-96x128_minq
  echo
  echo "With the area memory on both sides:"
  pair "epistemic adaptive (${#EPI[@]} runs) - offline" "$(join "${EPI[@]}")" $AREA/offline
  pair "epistemic adaptive - sac, scene means" "$(join "${EPI[@]}")" "$(join "${SAC[@]}")"
  echo "  - on the runs' means: $($PY docs/results/online_protocol/run_level.py "$(join "${EPI[@]}")" "$(join "${SAC[@]}")" | tr '\n' ' ')"
  pair "sac (${#SAC[@]} runs) - offline" "$(join "${SAC[@]}")" $AREA/offline
  [ ${#OTHER[@]} -eq ${#OTHER_NAMES[@]} ] && pair "epistemic adaptive - the other UCB runs, scene means" \
      "$(join "${EPI[@]}")" "$(join "${OTHER[@]}")"
  pair "epistemic adaptive (${#EPI[@]} runs) - labels" "$(join "${EPI[@]}")" $PREV9/labels_v
  pair "QR-10 epistemic adaptive s0 - offline QR-10" $AREA/qr_epi_s0 $AREA/offline_qr10
  true
} > $D/paired.md
RUNS_ARGS=("offline, stop rule=$STOP14/offline_minq_0.1" "offline, stop rule + area=$AREA/offline")
[ -f $AREA/offline_qr10/metrics.json ] && RUNS_ARGS+=("offline QR-10, stop rule + area=$AREA/offline_qr10")
RUNS_ARGS+=("epistemic adaptive, stop rule (5 runs)=$STOP14/pooled/epi_adaptive_minq"
            "epistemic adaptive, stop rule + area (${#EPI[@]} runs)=$AREA/pooled/epi_adaptive")
[ -f $AREA/pooled/other_ucb/metrics.json ] && RUNS_ARGS+=("epistemic fixed, aleatoric, total, stop rule + area (7 runs)=$AREA/pooled/other_ucb")
[ -f $AREA/qr_epi_s0/metrics.json ] && RUNS_ARGS+=("QR-10 epistemic adaptive s0, stop rule + area=$AREA/qr_epi_s0")
RUNS_ARGS+=("sac, stop rule (4 runs)=$STOP14/pooled/sac_minq" "sac, stop rule + area (${#SAC[@]} runs)=$AREA/pooled/sac")
RUNS_ARGS+=(labels=$PREV9/labels_v "labels no-repeat=$PREV9/labels_norep" oracle=$PREV9/oracle random=$PREV9/random)
$PY docs/results/twin/make_report.py --runs "${RUNS_ARGS[@]}" --out $D
keep_metrics $D $AREA
keep_metrics $D/validation $VAL offline_area_0.03 offline_area_0.045
