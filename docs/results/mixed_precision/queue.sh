#!/usr/bin/env bash
# The 60 held-out hard scenes (910001-910060) for the online runs of this report, with both greedy rules, as
# docs/results/held_out_60 evaluated every policy there; two at a time, each skipped once it has its metrics.json.
#   bash docs/results/mixed_precision/queue.sh RUNS OUT   (RUNS holds run_online.py's epi_fp32_s0, epi_bf16_s0,
#                                                          epi_bf16_6000_s1 to epi_bf16_6000_s4)
# A job is NAME|CHECKPOINT or NAME|KIND=CHECKPOINT (a run_scenes.py method: color-blind= flattens the color maps).
cd "$(dirname "$0")/../../.."
export MUJOCO_GL=egl OMP_NUM_THREADS=1
R=${1:?usage: queue.sh RUNS OUT}; OUT=${2:?}
SEEDS=$(seq -s, 910001 910060)
BOTH='{"min_grasp_q": 0.1, "retry_area_radius": 0.045}'
jobs=(
"epi_fp32_s0|$R/epi_fp32_s0/checkpoints/003000"
"epi_bf16_s0|$R/epi_bf16_s0/checkpoints/003000"
"epi_bf16_6000_s1_003000|$R/epi_bf16_6000_s1/checkpoints/003000"
"epi_bf16_6000_s1_006000|$R/epi_bf16_6000_s1/checkpoints/006000"
"epi_bf16_6000_s1_004500|$R/epi_bf16_6000_s1/checkpoints/004500"
"epi_bf16_6000_s2_006000|$R/epi_bf16_6000_s2/checkpoints/006000"
"epi_bf16_6000_s2_003000|$R/epi_bf16_6000_s2/checkpoints/003000"
"epi_bf16_6000_s3_006000|$R/epi_bf16_6000_s3/checkpoints/006000"
"color_blind_6000_s3_006000|color-blind=$R/epi_bf16_6000_s3/checkpoints/006000"
"epi_bf16_6000_s3_003000|$R/epi_bf16_6000_s3/checkpoints/003000"
"epi_bf16_6000_s4_006000|$R/epi_bf16_6000_s4/checkpoints/006000"
"color_blind_6000_s4_006000|color-blind=$R/epi_bf16_6000_s4/checkpoints/006000"
"epi_bf16_6000_s4_003000|$R/epi_bf16_6000_s4/checkpoints/003000"
)
run_one() {
  IFS='|' read -r name method <<< "$1"
  local checkpoint=${method#*=} kind=${method%%=*}; [ "$kind" = "$method" ] && kind="" || kind="$kind="
  [ -f $OUT/$name/metrics.json ] || [ ! -d $checkpoint/pretrained_model ] && return 0
  .venv/bin/python docs/results/twin/run_scenes.py $kind$checkpoint/pretrained_model $OUT/$name $SEEDS \
      --policy_overrides "$BOTH" > $OUT/$name.log 2>&1
  echo "$(date +%T) done $name $(tail -n 1 $OUT/$name.log)"
}
export -f run_one; export OUT SEEDS BOTH
mkdir -p $OUT
printf '%s\n' "${jobs[@]}" | xargs -d '\n' -P ${PARALLEL:-2} -I{} bash -c 'run_one "$@"' _ {}
