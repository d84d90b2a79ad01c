"""Feature keys and conventions shared by the policy, the twin, the real cell and the datasets.

Top-down maps live on the metric workspace grid of `lerobot_uncgrasp.cell.workspace.WorkspaceGrid`
(row 0 is the +y edge of the bin, column 0 its -x edge). Shapes below are per sample.
"""

# Top-down observation maps (the policy's inputs).
OBS_COLOR = "observation.images.color"  # (3, H, W) float32 in [0, 1]
OBS_HEIGHT = "observation.height"  # (1, H, W) float32, metres above the bin floor; 0 where invalid
OBS_MASK = "observation.valid_mask"  # (1, H, W) float32, 1 where the cell saw valid depth
# The grasp envs serve the maps under these keys; LeRobot's `preprocess_observation` prefixes them
# with "observation.", which gives OBS_HEIGHT and OBS_MASK.
ENV_HEIGHT = OBS_HEIGHT.removeprefix("observation.")
ENV_MASK = OBS_MASK.removeprefix("observation.")

# Raw camera frames, kept for datasets and for recomputing the maps.
RAW_COLOR = "observation.images.camera_color"  # (h, w, 3) uint8
RAW_DEPTH = "observation.camera_depth"  # (h, w) float32 metres, 0 = no depth

# The grasp action: a point in the base frame and the cup's tilt (see workspace.py).
ACTION = "action"  # (5,) float32: x, y, z [m], alpha, beta [rad]
ACTION_NAMES = ("x", "y", "z", "alpha", "beta")
ORIENTATION_DIM = 2  # channels of the action map: alpha, beta

# Dense offline supervision (the paper's approximated ground truth).
# The targets are defined wherever observation.valid_mask is 1 and they are finite: the labels cover
# every valid cell, so a separate target mask would only be one more float plane for LeRobot to decode
# per frame (datasets made before 2026-12-18 carry one as "target.mask"; it is ignored, and
# `lerobot-edit-dataset --operation.type remove_feature` drops it).
TARGET_Q = "target.q"  # (H, W) float32 in [0, 1]
TARGET_ACTION = "target.action"  # (2, H, W) float32: alpha, beta [rad]
DENSE_TARGET_KEYS = (TARGET_Q, TARGET_ACTION)
PRETRAINING_FRAME_KEYS = (OBS_COLOR, OBS_HEIGHT, OBS_MASK, *DENSE_TARGET_KEYS)  # what a dense step reads

# One grasp transition (a grasp is a one-step episode).
GRASP_PIXEL = "grasp.pixel"  # (2,) int64: row, col of the executed pixel
GRASP_Q = "grasp.q"  # (1,) float32: predicted Q at the executed pixel
GRASP_UNCERTAINTY = "grasp.uncertainty"  # (1,) float32: the uncertainty UCB used there
REWARD = "next.reward"  # (1,) float32: 1 success, 0 failure
DONE = "next.done"  # (1,) bool

# The scene a frame was taken in (pretraining datasets and grasp episodes alike).
SCENE_SEED = "scene.seed"  # (1,) int64: the seed the twin built the bin from (-1 unknown, e.g. a real bin)

# How every uncgrasp dataset is opened: naming LeRobot's video decoder keeps it from probing
# torchcodec, whose failed load here prints pages of FFmpeg errors in every process that opens a
# dataset (the grasp and pretraining datasets hold no videos, so the choice costs nothing).
VIDEO_BACKEND = "pyav"
