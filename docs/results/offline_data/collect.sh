#!/usr/bin/env bash
# The figures of docs/results/offline_data/report.md from its evaluations (EVAL holds run_scenes.py's mv900_bf16_c48,
# session 18, and mv8000_c48_002000 ... _012000, session 19; the
# anneals, hybrids and online runs of session 20; a run EVAL lacks is read from the committed metrics/)
#   bash docs/results/offline_data/collect.sh EVAL [RUNS]     (RUNS: the online runs' folders, for their online_summary.json)
set -e
EVAL=$1; D=docs/results/offline_data; PY=.venv/bin/python; H60=docs/results/held_out_60/metrics
source docs/results/lib.sh
run() { if [ -f "$EVAL/$1/metrics.json" ]; then echo "$EVAL/$1"; else echo "$D/metrics/$1"; fi; }
M900=$(run mv900_bf16_c48); S2=$(run mv8000_c48_002000); S4=$(run mv8000_c48_004000); S6=$(run mv8000_c48_006000)
S8=$(run mv8000_c48_008000); S12=$(run mv8000_c48_012000); E8=$(run epi_from8000_s0)
R12=$(run mv8000_c48_012000_rot2)
A14=$(run mv14000_anneal); A6=$(run shipped_anneal); LT=$(run s12000_labeltilt); PT=$(run s12000_policytilt)
E14=$(run epi_from14k_s0); F25=$(run epi_f025_s0)
E14_1=$(run epi_from14k_s1); E14_2=$(run epi_from14k_s2); SAC14=$(run sac_from14k_s0); FIX14=$(run fixed_from14k_s0)
E14_ALL=$E14,$E14_1,$E14_2  # session 21: three seeds of the shipped online recipe from 14k
E14_HALF=$(run epi_from14k_s0_001500),$(run epi_from14k_s1_001500),$(run epi_from14k_s2_001500)  # their 1500-step checkpoints
CL=$(run confirm_labels); C14=$(run confirm_14k); CO=$(run confirm_offline)  # scenes 910061-910120
FIVE=$H60/epi_frames_s0,$H60/epi_frames_s1,$H60/epi_frames_s2,$H60/epi_ens_s0,$H60/epi_ens_s1
online_pairs() {  # NAME RUN START: an online run against its start, the labels and the runs from the shipped start
  pair "$1 (3000 steps, epistemic adaptive, s0) - its start" $2 $3
  pair "$1 - labels" $2 $H60/labels_v
  pair "$1 - online from the shipped policy (s0, shipped)" $2 $H60/epi_frames_s0
  pair "$1 - online from the shipped policy, the five 3000-step runs" $2 $FIVE
}
{
  echo "# Paired differences on the 60 held-out scenes (docs/results/online96/paired.py), success and clearing in points"
  echo
  pair "900 bins, bf16, 48x48 crops - offline MV (shipped: 300 bins, float32, 64x64 crops)" $M900 $H60/offline
  pair "900 bins, bf16, 48x48 crops - labels" $M900 $H60/labels_v
  pair "offline MV (shipped) - labels" $H60/offline $H60/labels_v
  pair "8000 steps, 48x48 crops - 4000 steps, the same run" $S8 $S4
  pair "6000 steps - 4000 steps, the same run" $S6 $S4
  pair "4000 steps - 2000 steps, the same run" $S4 $S2
  pair "8000 steps - 6000 steps, the same run" $S8 $S6
  pair "4000 steps of this run - offline MV (shipped, 4000 steps, 64x64 crops)" $S4 $H60/offline
  pair "8000 steps - offline MV (shipped)" $S8 $H60/offline
  pair "8000 steps - labels" $S8 $H60/labels_v
  pair "12000 steps - 8000 steps, the same run" $S12 $S8
  pair "12000 steps - 4000 steps, the same run" $S12 $S4
  pair "12000 steps - offline MV (shipped)" $S12 $H60/offline
  pair "12000 steps - labels" $S12 $H60/labels_v
  pair "12000 steps, 2 turns (greedy_rotations 2) - 12000 steps" $R12 $S12
  pair "12000 steps, 2 turns - labels" $R12 $H60/labels_v
  online_pairs "online from 8000 steps" $E8 $S8
  pair "12000 steps, the policy's pixel + the labels' tilt there - 12000 steps" $LT $S12
  pair "12000 steps, the labels' pixel + the policy's tilt there - labels" $PT $H60/labels_v
  pair "12000 + 2000 annealed steps (14k) - 12000 steps" $A14 $S12
  pair "14k - labels" $A14 $H60/labels_v
  pair "14k - offline MV (shipped)" $A14 $H60/offline
  pair "shipped + 2000 annealed steps - offline MV (shipped)" $A6 $H60/offline
  pair "shipped + 2000 annealed steps - labels" $A6 $H60/labels_v
  pair "scenes 910061-910120: 14k - labels" $C14 $CL
  pair "scenes 910061-910120: offline MV (shipped) - labels" $CO $CL
  pair "scenes 910061-910120: 14k - offline MV (shipped)" $C14 $CO
  online_pairs "online from 14k" $E14 $A14
  pair "online from 14k - offline MV (shipped)" $E14 $H60/offline
  pair "online, a quarter of the learner steps on frames (s0) - the shipped policy, its start" $F25 $H60/offline
  pair "online, a quarter on frames (s0) - half on frames (s0, shipped)" $F25 $H60/epi_frames_s0
  pair "online, a quarter on frames (s0) - half on frames, the five runs" $F25 $FIVE
  pair "online from 14k, s1 - its start" $E14_1 $A14
  pair "online from 14k, s2 - its start" $E14_2 $A14
  pair "online from 14k, three seeds - its start" $E14_ALL $A14
  pair "online from 14k, three seeds - labels" $E14_ALL $H60/labels_v
  pair "online from 14k, three seeds - offline MV (shipped)" $E14_ALL $H60/offline
  pair "online from 14k, three seeds - online from the shipped policy, the five 3000-step runs" $E14_ALL $FIVE
  pair "online from 14k, three seeds, 1500 steps - its start" $E14_HALF $A14
  pair "online from 14k, s0: 3000 - 1500 steps" $E14 $(run epi_from14k_s0_001500)
  pair "online from 14k, s1: 3000 - 1500 steps" $E14_1 $(run epi_from14k_s1_001500)
  pair "online from 14k, s2: 3000 - 1500 steps" $E14_2 $(run epi_from14k_s2_001500)
  pair "sac from 14k (s0) - its start" $SAC14 $A14
  pair "epistemic fixed from 14k (s0) - its start" $FIX14 $A14
  pair "online from 14k, three seeds - sac from 14k (s0)" $E14_ALL $SAC14
  pair "online from 14k, three seeds - epistemic fixed from 14k (s0)" $E14_ALL $FIX14
  true
} > $D/paired.md
mapfile -t MORE_RUNS < <(opt "8000 steps" $S8; opt "12000 steps" $S12; opt "12000 steps, 2 turns" $R12; opt "online from 8000 steps (3000 steps, s0)" $E8;
    opt "12000 steps, policy pixel + labels tilt" $LT; opt "12000 steps, labels pixel + policy tilt" $PT;
    opt "14k: 12000 steps + 2000 annealed" $A14; opt "shipped + 2000 annealed" $A6;
    opt "online from 14k (3000 steps, s0)" $E14; opt "online from shipped, a quarter on frames (s0)" $F25;
    opt "online from 14k, s1" $E14_1; opt "online from 14k, s2" $E14_2; opt "sac from 14k (s0)" $SAC14;
    opt "epistemic fixed from 14k (s0)" $FIX14)
RUNS_ARGS=("offline MV (shipped: 300 bins, float32, 64x64 crops)=$H60/offline"
           "offline MV, 900 bins, bf16, 48x48 crops=$M900"
           "offline MV, 48x48 crops, 2000 steps=$S2" "4000 steps=$S4" "6000 steps=$S6" "${MORE_RUNS[@]}"
           labels=$H60/labels_v oracle=$H60/oracle random=$H60/random)
$PY docs/results/twin/make_report.py --runs "${RUNS_ARGS[@]}" --out $D
keep_metrics $D $EVAL mv900_bf16_c48 mv8000_c48_002000 mv8000_c48_004000 mv8000_c48_006000 mv8000_c48_008000 \
    mv8000_c48_012000 mv8000_c48_012000_rot2 epi_from8000_s0 mv14000_anneal shipped_anneal s12000_labeltilt \
    s12000_policytilt epi_from14k_s0 epi_f025_s0 confirm_labels confirm_14k confirm_offline \
    epi_from14k_s1 epi_from14k_s2 sac_from14k_s0 fixed_from14k_s0 epi_from14k_s0_001500 epi_from14k_s1_001500 \
    epi_from14k_s2_001500
[ -n "$2" ] && keep_runs $D $2 epi_from14k_s1 epi_from14k_s2 sac_from14k_s0 fixed_from14k_s0
true
