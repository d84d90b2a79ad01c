"""One grasp's maps from the camera to a learner step: converted into the policy's layout once
(`TopDownMaps.policy_arrays` -> `to_policy_layout`), cleaned once per policy input (the
preprocessor's `sanitize_maps`; the model only checks shapes), colour scaled in one helper
(`color_to_unit`). Run in process with the real pieces the online run wires together over Ray.
"""

from __future__ import annotations

import ast
import pickle
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

import lerobot_uncgrasp.perception.topdown as topdown
import lerobot_uncgrasp.policy.processor_uncgrasp as processor
from lerobot_uncgrasp.cell.spec import load_cell
from lerobot_uncgrasp.constants import OBS_COLOR, OBS_HEIGHT, OBS_MASK
from lerobot_uncgrasp.datasets.episodes import GraspAttempt
from lerobot_uncgrasp.online.learner import replay_batch_to_tensors
from lerobot_uncgrasp.online.replay import Replay
from lerobot_uncgrasp.perception import project_to_grid
from lerobot_uncgrasp.policy import UncGraspConfig, UncGraspPolicy, make_uncgrasp_pre_post_processors

H, W = 24, 32
PACKAGE = Path(__file__).resolve().parents[1] / "lerobot_uncgrasp"
pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture
def counted(monkeypatch):
    """Counts layout conversions and sanitisations (both looked up by module name at call time)."""
    counts = {"layout": 0, "sanitize": 0}
    layout, sanitize = topdown.to_policy_layout, processor.sanitize_maps

    def counted_layout(maps):
        counts["layout"] += 1
        return layout(maps)

    def counted_sanitize(*args, **kwargs):
        counts["sanitize"] += 1
        return sanitize(*args, **kwargs)

    monkeypatch.setattr(topdown, "to_policy_layout", counted_layout)
    monkeypatch.setattr(processor, "sanitize_maps", counted_sanitize)
    return counts


def camera_maps():
    """Maps of a flat floor with a box, projected from a (downscaled) cell camera frame, some depth missing."""
    cell = load_cell()
    cam = cell.camera
    s = 0.25
    camera = replace(cam, width=int(cam.width * s), height=int(cam.height * s), fx=cam.fx * s, fy=cam.fy * s,
                     cx=cam.cx * s, cy=cam.cy * s)
    grid = cell.grid.resized(H, W)
    origin, axis = np.asarray(camera.T_base_camera)[:3, 3], np.asarray(camera.T_base_camera)[:3, 2]
    depth = np.full((camera.height, camera.width), (origin[2] - grid.floor_z) / max(-axis[2], 1e-3), np.float32)
    depth[: camera.height // 3, : camera.width // 3] *= 0.9  # something standing out of the floor
    depth[:, -camera.width // 3 :] = np.nan  # no depth there
    color = np.random.default_rng(0).integers(0, 256, (camera.height, camera.width, 3), dtype=np.uint8)
    return project_to_grid(color, depth, camera, grid)


def test_one_grasp_is_converted_once_and_cleaned_once_per_policy_input(tmp_path, counted):
    maps = camera_maps()
    assert maps.mask.any() and not maps.mask.all()
    config = UncGraspConfig(map_height=H, map_width=W, device="cpu", trunk_channels=[8, 16], trunk_blocks=1, head_hidden=8)
    policy = UncGraspPolicy(config).eval()
    pre, _ = make_uncgrasp_pre_post_processors(config)

    # The actor's decision (online/actor.py GraspActor._decide).
    decision = pre(maps.to_policy_batch())
    with torch.no_grad():
        policy.select_action(decision)
    assert counted == {"layout": 1, "sanitize": 1}

    # The attempt reaches the replay pickled (a Ray call) and is stored in the policy's layout.
    replay = Replay(tmp_path / "replay", (H, W), num_actors=1, num_agents=1, bootstrap="none")
    sent = pickle.loads(pickle.dumps(GraspAttempt(maps=maps, action=np.zeros(5, np.float32), success=True, pixel=(3, 4))))
    replay.add(0, 0, sent)
    sample, _ = replay.sample(0, 2, learner_step=0)
    assert sample[OBS_COLOR].dtype == np.uint8 and sample[OBS_COLOR].shape == (2, 3, H, W)

    # The learner's step (online/learner.py Learner.train_step).
    policy.train()
    learned = pre(replay_batch_to_tensors(sample))
    loss, _ = policy.forward(learned)
    assert torch.isfinite(loss)
    assert counted == {"layout": 1, "sanitize": 2}, "one layout conversion per grasp, one clean-up per policy input"
    for key in (OBS_COLOR, OBS_HEIGHT, OBS_MASK):  # the learner sees exactly what the actor decided on
        assert torch.equal(learned[key][0], decision[key][0]), key
    assert float(decision[OBS_COLOR].max()) <= 1.0


def test_a_restarted_replay_converts_each_stored_grasp_once_and_exactly(tmp_path, counted):
    first = Replay(tmp_path / "replay", (H, W), num_actors=1, num_agents=1, bootstrap="none")
    maps = camera_maps()
    for seq in range(2):
        first.add(0, seq, GraspAttempt(maps=maps, action=np.zeros(5, np.float32), success=bool(seq), pixel=(1, seq)))
    first.end_bin(0, bins_before=0)  # the bin becomes a LeRobot episode
    before = counted["layout"]
    restarted = Replay(tmp_path / "replay", (H, W), num_actors=1, num_agents=1, bootstrap="none")
    assert restarted.size == 2 and counted["layout"] - before == 2
    stored = restarted.sample(0, 1, learner_step=0)[0]
    expected = maps.policy_arrays()
    for key in (OBS_COLOR, OBS_HEIGHT, OBS_MASK):  # read back as stored: no lossy float round trip
        np.testing.assert_array_equal(stored[key][0], expected[key])


def test_model_only_checks_the_maps():
    config = UncGraspConfig(map_height=H, map_width=W, device="cpu", trunk_channels=[8], trunk_blocks=1, head_hidden=8)
    policy = UncGraspPolicy(config).eval()
    batch = topdown.TopDownMaps(np.zeros((H, W, 3), np.uint8), np.zeros((H, W), np.float32), np.ones((H, W), bool))
    raw = {k: torch.tensor(v)[None] for k, v in batch.policy_arrays().items()}  # uint8 color, not preprocessed
    with pytest.raises(ValueError, match="preprocessor"):
        policy.select_action(raw)


def _is_colour_scale(node: ast.AST) -> bool:
    if isinstance(node, ast.Constant):
        return node.value in (255, 255.0)
    return isinstance(node, (ast.Name, ast.Attribute)) and ast.unparse(node).split(".")[-1] == "COLOR_LEVELS"


def _scalings_and_layout_moves(tree: ast.AST) -> list[tuple[int, str]]:
    """Lines that scale by 255 (or COLOR_LEVELS) or move an image's channel axis ((H, W, C) <-> (C, H, W))."""
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Div, ast.Mult)):
            if _is_colour_scale(node.left) or _is_colour_scale(node.right):
                found.append((node.lineno, ast.unparse(node)))
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            args = [a.value for a in node.args if isinstance(a, ast.Constant)]
            if node.func.attr in ("div", "div_", "mul", "mul_", "true_divide") and any(map(_is_colour_scale, node.args)):
                found.append((node.lineno, ast.unparse(node)))
            if node.func.attr in ("permute", "transpose") and args in ([2, 0, 1], [1, 2, 0]):
                found.append((node.lineno, ast.unparse(node)))
    return found


def test_the_one_conversion_is_the_only_path():
    """No module but perception/topdown.py scales colour by 255 or moves the maps' channel axis, and
    only the preprocessor step calls `sanitize_maps`."""
    offenders, sanitize_callers = [], []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE.parent).as_posix()
        tree = ast.parse(path.read_text())
        if rel != "lerobot_uncgrasp/perception/topdown.py":
            offenders += [f"{rel}:{line}: {code}" for line, code in _scalings_and_layout_moves(tree)]
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and ast.unparse(node.func).split(".")[-1] == "sanitize_maps":
                sanitize_callers.append(rel)
    assert offenders == [], "maps converted outside perception/topdown.py:\n" + "\n".join(offenders)
    assert sanitize_callers == ["lerobot_uncgrasp/policy/processor_uncgrasp.py"]
    found = _scalings_and_layout_moves(ast.parse((PACKAGE / "perception" / "topdown.py").read_text()))
    assert len(found) == 2, found  # color_to_unit's division and to_policy_layout's transpose
