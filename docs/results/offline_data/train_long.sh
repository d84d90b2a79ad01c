#!/usr/bin/env bash
# The shipped offline policy pretrained/offline-mv-n3-96x128-mixed-14k (docs/results/offline_data/report.md, section 7):
# the shipped recipe (configs/offline_mv.json, 1-block trunk, 48x48 dense crops, float32) for 12000 steps at the
# constant lr 1e-3, then 2000 steps fine-tuned from it with the lr annealed from 3e-4 to 0 (cosine).
# About 90 min on one core of this 2-core machine.
#
#   bash docs/results/offline_data/train_long.sh DSM OUT
#
# DSM: the 300 mixed pretraining bins, made by
#   uncgrasp-make-dataset --config_path=configs/make_dataset.json --root=DSM --store_camera_frames=false \
#       --object_set=mixed --seed=1 --max_objects=17
# The policy is OUT/anneal/checkpoints/last/pretrained_model. A run cut short: rerun the step it stopped in
# (the second with --resume=true picks up from its last checkpoint).
set -euo pipefail
DSM=${1:?usage: train_long.sh DSM OUT}
OUT=${2:?usage: train_long.sh DSM OUT}
export OMP_NUM_THREADS=1
data=(--dataset.root="$DSM" --dataset.repo_id=local/uncgrasp_pretrain_mixed)
constant=$OUT/constant/checkpoints

# 1. 8000 steps at the constant lr, a checkpoint every 2000 (what section 5 evaluated)
lerobot-train --config_path=configs/offline_mv.json "${data[@]}" --policy.trunk_blocks=1 --policy.dense_crop='[48,48]' \
    --output_dir="$OUT/constant" --steps=8000 --save_freq=2000
# 2. resumed to 12000 steps (the optimizer's state kept)
lerobot-train --config_path="$constant/008000/pretrained_model/train_config.json" --resume=true --steps=12000
# 3. 2000 steps from the 12000-step weights, a fresh Adam, the lr annealed from 3e-4 to 0
lerobot-train --config_path=configs/offline_mv.json "${data[@]}" --policy.path="$constant/012000/pretrained_model" \
    --output_dir="$OUT/anneal" --steps=2000 --save_freq=1000 --policy.lr_schedule=cosine \
    --policy.critic_lr=3e-4 --policy.actor_lr=3e-4 --seed=1001
