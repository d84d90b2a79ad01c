#!/usr/bin/env bash
# 40 more held-out hard scenes (910021-910060) for every policy of docs/results/retry_area, with both rules.
cd "$(dirname "$0")/../../.."
export MUJOCO_GL=egl OMP_NUM_THREADS=1
OUT=${1:?usage: queue.sh MORE RUNS  (RUNS holds s8, s9, s10, s11: the online runs of the earlier reports)}
SEEDS=$(seq -s, 910021 910060)
R=${2:?}
BOTH='{"min_grasp_q": 0.1, "retry_area_radius": 0.045}'
RETRY='{"min_grasp_q": 0.1, "retry_area_radius": 0.045, "retry_exclusion_radius": 0.015}'
jobs=(
"offline|pretrained/offline-mv-n3-96x128-mixed|$BOTH"
"labels_v|labels|"
"epi_frames_s0|$R/s8/epi_frames_s0/checkpoints/003000/pretrained_model|$BOTH"
"sac_frames_s0|$R/s8/sac_frames_s0/checkpoints/003000/pretrained_model|$BOTH"
"epi_frames_s1|$R/s8/epi_frames_s1/checkpoints/003000/pretrained_model|$BOTH"
"sac_frames_s1|$R/s9/sac_frames_s1/checkpoints/003000/pretrained_model|$RETRY"
"epi_frames_s2|$R/s8/epi_frames_s2/checkpoints/003000/pretrained_model|$BOTH"
"sac_s2|$R/s11/sac_s2/checkpoints/003000/pretrained_model|$RETRY"
"epi_ens_s0|$R/s10/epi_ens_s0/checkpoints/003000/pretrained_model|$BOTH"
"sac_s3|$R/s11/sac_s3/checkpoints/003000/pretrained_model|$RETRY"
"epi_ens_s1|$R/s10/epi_ens_s1/checkpoints/003000/pretrained_model|$BOTH"
"ale_s0|$R/s11/ale_s0/checkpoints/003000/pretrained_model|$BOTH"
"ale_s1|$R/s11/ale_s1/checkpoints/003000/pretrained_model|$BOTH"
"tot_s0|$R/s11/tot_s0/checkpoints/003000/pretrained_model|$BOTH"
"tot_s1|$R/s11/tot_s1/checkpoints/003000/pretrained_model|$BOTH"
"oracle|oracle|"
"random|random|"
"epi_fixed_s0|$R/s11/epi_fixed_s0/checkpoints/003000/pretrained_model|$BOTH"
"epi_fixed_s1|$R/s11/epi_fixed_s1/checkpoints/003000/pretrained_model|$BOTH"
"epi_fixed_s2|$R/s11/epi_fixed_s2/checkpoints/003000/pretrained_model|$BOTH"
"offline_qr10|pretrained/offline-qr10-n3-96x128-mixed|$BOTH"
"qr_epi_s0|$R/s11/qr_epi_s0/checkpoints/003000/pretrained_model|$BOTH"
"oracle_mass_blind|oracle-mass-blind|"
)
run_one() {
  IFS='|' read -r name method overrides <<< "$1"
  [ -f $OUT/$name/metrics.json ] && return 0
  if [ -n "$overrides" ]; then
    .venv/bin/python docs/results/twin/run_scenes.py "$method" $OUT/$name $SEEDS --policy_overrides "$overrides" > $OUT/$name.log 2>&1
  else
    .venv/bin/python docs/results/twin/run_scenes.py "$method" $OUT/$name $SEEDS > $OUT/$name.log 2>&1
  fi
  echo "$(date +%T) done $name $(tail -n 1 $OUT/$name.log)" >> $OUT/queue.log
}
export -f run_one; export OUT SEEDS
printf '%s\n' "${jobs[@]}" | xargs -d '\n' -P ${PARALLEL:-2} -I{} bash -c 'run_one "$@"' _ {}
echo "$(date +%T) all done" >> $OUT/queue.log
