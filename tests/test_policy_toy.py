"""Learning on a toy problem with a known answer: one bright square is the only graspable region."""

import pytest
import torch

from lerobot_uncgrasp.constants import (
    ACTION,
    GRASP_PIXEL,
    OBS_COLOR,
    OBS_HEIGHT,
    OBS_MASK,
    REWARD,
    TARGET_ACTION,
    TARGET_Q,
)
from lerobot_uncgrasp.policy import UncGraspConfig, UncGraspPolicy

H, W, SIDE, B = 24, 32, 6, 8
pytestmark = pytest.mark.usefixtures("one_torch_thread")
TARGET_TILT = (0.3, -0.2)


def bright_square_scenes(batch_size: int, g: torch.Generator):
    """Dark bins with one bright SIDE x SIDE square at a random place; Q is 1 on the square only."""
    color = torch.full((batch_size, 3, H, W), 0.2) + 0.05 * torch.rand(batch_size, 3, H, W, generator=g)
    q = torch.zeros(batch_size, H, W)
    rows = torch.randint(0, H - SIDE, (batch_size,), generator=g)
    cols = torch.randint(0, W - SIDE, (batch_size,), generator=g)
    for b in range(batch_size):
        color[b, :, rows[b] : rows[b] + SIDE, cols[b] : cols[b] + SIDE] = 1.0
        q[b, rows[b] : rows[b] + SIDE, cols[b] : cols[b] + SIDE] = 1.0
    obs = {OBS_COLOR: color.clamp(0, 1), OBS_HEIGHT: torch.zeros(batch_size, 1, H, W), OBS_MASK: torch.ones(batch_size, 1, H, W)}
    return obs, q, torch.stack([rows, cols], dim=1)


def train(policy, make_batch, steps, loss_key):
    """Adam on fresh batches of B. Returns, on one held-out batch of 32 before and after training,
    the loss `loss_key` and the Q contrast: mean Q on the square minus mean Q elsewhere."""
    held_out, square = make_batch(32)
    optimizer = policy.config.get_optimizer_preset().build(policy.get_optim_params())

    def evaluate():
        policy.eval()
        with torch.no_grad():
            loss = policy.forward(held_out)[1][loss_key]
            q = policy.predict_maps(held_out)["q"]
        return loss, (q[square > 0].mean() - q[square == 0].mean()).item()

    before = evaluate()
    policy.train()
    for _ in range(steps):
        loss, _ = policy.forward(make_batch(B)[0])
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    return before, evaluate()


def toy_policy(critic):
    cfg = UncGraspConfig(
        map_height=H, map_width=W, device="cpu", critic=critic, num_quantiles=5, augmentation=False,
        trunk_channels=[8, 16, 16], trunk_blocks=1, head_hidden=16, actor_lr=1e-3, critic_lr=1e-3,
    )
    return UncGraspPolicy(cfg)


def hits(policy, g):
    obs, q, _ = bright_square_scenes(16, g)
    action = policy.select_action(obs)
    pixel = policy.last_selection["pixel"]
    return q[torch.arange(16), pixel[:, 0], pixel[:, 1]], action


@pytest.mark.parametrize("critic", ["mv", "qr"])
def test_dense_targets_teach_the_square_and_the_tilt(critic):
    g = torch.Generator().manual_seed(0)
    policy = toy_policy(critic)

    def batch(n):
        obs, q, _ = bright_square_scenes(n, g)
        target_action = torch.tensor(TARGET_TILT).reshape(1, 2, 1, 1).expand(n, 2, H, W)
        return {**obs, TARGET_Q: q, TARGET_ACTION: target_action.clone()}, q

    (loss_before, contrast_before), (loss_after, contrast_after) = train(policy, batch, 60, "critic_dense_loss")
    assert loss_after < loss_before
    assert contrast_after > 0.3 > abs(contrast_before), (contrast_before, contrast_after)
    inside, action = hits(policy, g)
    assert inside.all(), inside
    assert torch.allclose(action[:, 3:], torch.tensor(TARGET_TILT).expand(16, 2), atol=0.12), action[:, 3:]


def test_grasp_outcomes_alone_teach_the_square():
    g = torch.Generator().manual_seed(1)
    policy = toy_policy("qr")

    def batch(n):
        # Half the grasps land on the square (reward 1), the others anywhere (mostly reward 0).
        obs, q, corner = bright_square_scenes(n, g)
        anywhere = torch.stack([torch.randint(0, H, (n,), generator=g), torch.randint(0, W, (n,), generator=g)], dim=1)
        on_square = corner + torch.randint(0, SIDE, (n, 2), generator=g)
        pixel = torch.where((torch.arange(n) % 2 == 0)[:, None], on_square, anywhere)
        reward = q[torch.arange(n), pixel[:, 0], pixel[:, 1]]
        return {**obs, GRASP_PIXEL: pixel, ACTION: torch.zeros(n, 5), REWARD: reward[:, None]}, q

    (loss_before, contrast_before), (loss_after, contrast_after) = train(policy, batch, 60, "critic_grasp_loss")
    assert loss_after < 0.5 * loss_before, (loss_before, loss_after)
    assert contrast_after > 0.5 > abs(contrast_before), (contrast_before, contrast_after)
    inside, _ = hits(policy, g)
    assert inside.all(), inside
