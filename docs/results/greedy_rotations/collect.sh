#!/usr/bin/env bash
# The figures of docs/results/greedy_rotations/report.md from its evaluations (EVAL holds run_scenes.py's offline_rot1,
# offline_rot2, offline_rot4, offline_ero1 and online_rot2)
#   bash docs/results/greedy_rotations/collect.sh EVAL
set -e
EVAL=$1; D=docs/results/greedy_rotations; PY=.venv/bin/python; H60=docs/results/held_out_60/metrics
source docs/results/lib.sh
{
  echo "# Paired differences on the 60 held-out scenes (docs/results/online96/paired.py), success and clearing in points"
  echo
  pair "offline MV, this session's rerun - offline MV (held_out_60, session 16)" $EVAL/offline_rot1 $H60/offline
  pair "offline MV, 2 turns - offline MV" $EVAL/offline_rot2 $EVAL/offline_rot1
  pair "offline MV, 4 turns - offline MV" $EVAL/offline_rot4 $EVAL/offline_rot1
  pair "offline MV, 4 turns - 2 turns" $EVAL/offline_rot4 $EVAL/offline_rot2
  pair "offline MV, erosion 1 - offline MV" $EVAL/offline_ero1 $EVAL/offline_rot1
  pair "offline MV - labels" $EVAL/offline_rot1 $H60/labels_v
  pair "offline MV, 2 turns - labels" $EVAL/offline_rot2 $H60/labels_v
  pair "offline MV, 4 turns - labels" $EVAL/offline_rot4 $H60/labels_v
  pair "online (shipped, 3000 steps), 2 turns - online" $EVAL/online_rot2 $H60/epi_frames_s0
  pair "online (shipped, 3000 steps), 2 turns - labels" $EVAL/online_rot2 $H60/labels_v
  true
} > $D/paired.md
RUNS_ARGS=("offline MV (shipped)=$EVAL/offline_rot1"
           "offline MV, 2 turns=$EVAL/offline_rot2"
           "offline MV, 4 turns=$EVAL/offline_rot4"
           "offline MV, erosion 1=$EVAL/offline_ero1"
           "online, epistemic adaptive, 3000 steps (shipped)=$H60/epi_frames_s0"
           "online, 2 turns=$EVAL/online_rot2"
           labels=$H60/labels_v oracle=$H60/oracle random=$H60/random)
$PY docs/results/twin/make_report.py --runs "${RUNS_ARGS[@]}" --out $D
keep_metrics $D $EVAL offline_rot1 offline_rot2 offline_rot4 offline_ero1 online_rot2
