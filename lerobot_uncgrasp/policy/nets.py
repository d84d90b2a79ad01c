"""The vectorised ensemble of fully convolutional actors and critics (ensemble ConvSAC).

Every layer holds the weights of all E ensemble members stacked on a leading axis and runs them
as one grouped convolution (1x1 layers as one batched matrix product), so the N agents cost one
pass through the actor trunk and one through the critic trunk, not a Python loop over agents.
Members share no weights and are initialised independently. Layouts: a member-stacked feature
map is (B, E*C, H, W) with member e in channels [e*C, (e+1)*C); heads return (B, N, C, H, W).

Agent j owns member j of the actor trunk and heads and member j of the critic trunk and heads.
The actor and the critic have separate trunks (not one trunk of 2N members) so that each can have
its own learning rate: an optimizer parameter group holds whole tensors.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from lerobot_uncgrasp.cell.workspace import approach_from_angles

INPUT_CHANNELS = 8  # color 3, normals 3, height 1, mask 1
ACTION_FEATURES = 5  # alpha, beta (scaled by max_tilt), approach direction (3)


class EnsembleConv2d(nn.Module):
    """E independent k x k convolutions as one grouped convolution.

    Input (B, E*cin, H, W), or (B, cin, H, W) with `shared_input` (the same input for every member,
    run as one dense convolution). Output (B, E*cout, H', W'). Weight (E, cout, cin, k, k)."""

    def __init__(self, members: int, cin: int, cout: int, kernel: int = 3, stride: int = 1, shared_input: bool = False):
        super().__init__()
        self.members, self.cin, self.cout, self.kernel, self.stride = members, cin, cout, kernel, stride
        self.shared_input = shared_input
        self.weight = nn.Parameter(torch.empty(members, cout, cin, kernel, kernel))
        self.bias = nn.Parameter(torch.empty(members, cout))
        self.reset_parameters()

    def reset_parameters(self):
        # nn.Conv2d's default init, drawn independently for every member.
        fan_in = self.cin * self.kernel * self.kernel
        bound = 1.0 / math.sqrt(fan_in)
        for e in range(self.members):
            nn.init.kaiming_uniform_(self.weight[e], a=math.sqrt(5))
            nn.init.uniform_(self.bias[e], -bound, bound)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return ensemble_conv(x, self.weight, self.bias, self.stride, self.shared_input)

    def pointwise(self, x: torch.Tensor, detach_weights: bool = False) -> torch.Tensor:
        """A 1x1 layer on member-stacked vectors (B, E, cin) -> (B, E, cout)."""
        if self.kernel != 1:
            raise ValueError("pointwise() is only defined for 1x1 layers")
        weight, bias = (self.weight.detach(), self.bias.detach()) if detach_weights else (self.weight, self.bias)
        return torch.einsum("bei,eoi->beo", x, weight[..., 0, 0]) + bias


def ensemble_conv(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor, stride: int = 1, shared_input: bool = False) -> torch.Tensor:
    """Member-stacked convolution (see EnsembleConv2d) with explicit weight (E, cout, cin, k, k) and bias (E, cout).

    1x1 layers run as one batched matrix product over (batch, member): on CPU that is 2-3x faster
    than oneDNN's grouped 1x1 convolution at full resolution."""
    E, cout, cin, k, _ = weight.shape
    if k == 1 and stride == 1 and not shared_input:
        B, _, H, W = x.shape
        xs = x.reshape(B * E, cin, H * W)
        w = weight.reshape(1, E, cout, cin).expand(B, E, cout, cin).reshape(B * E, cout, cin)
        b = bias.reshape(1, E, cout, 1).expand(B, E, cout, 1).reshape(B * E, cout, 1)
        return torch.baddbmm(b, w, xs).reshape(B, E * cout, H, W)
    groups = 1 if shared_input else E
    return F.conv2d(x, weight.reshape(E * cout, cin, k, k), bias.reshape(-1), stride, k // 2, 1, groups)


def _upsample(x: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    return F.interpolate(x, size=size, mode="bilinear", align_corners=False)


class EnsembleTrunk(nn.Module):
    """A small U-shaped FCN per member: stride-2 3x3 encoder, residual 3x3 blocks at the coarsest
    level, and a decoder of 1x1 skip fusions back to full resolution.

    The decoder projects the coarse features with a 1x1 layer *before* upsampling (bilinear
    upsampling and 1x1 layers commute), so full-resolution work is two cheap 1x1 layers.
    (B, cin, H, W) shared input -> (B, E*channels[0], H, W) embeddings."""

    def __init__(self, members: int, cin: int, channels: list[int], blocks: int):
        super().__init__()
        if len(channels) < 1 or min(channels) < 1:
            raise ValueError(f"trunk channels must be a non-empty list of positive ints, got {channels}")
        E = members
        self.members = members
        self.out_channels = channels[0]
        self.stem = EnsembleConv2d(E, cin, channels[0], 3, shared_input=True)
        self.down = nn.ModuleList(EnsembleConv2d(E, a, b, 3, stride=2) for a, b in zip(channels[:-1], channels[1:], strict=True))
        c = channels[-1]
        self.blocks = nn.ModuleList(
            nn.ModuleList([EnsembleConv2d(E, c, c, 3), EnsembleConv2d(E, c, c, 3)]) for _ in range(blocks)
        )
        # up[i] brings level i+1 to level i: project coarse (1x1), upsample, add projected skip (1x1).
        self.up_coarse = nn.ModuleList(EnsembleConv2d(E, b, a, 1) for a, b in zip(channels[:-1], channels[1:], strict=True))
        self.up_skip = nn.ModuleList(EnsembleConv2d(E, a, a, 1) for a in channels[:-1])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # In-place ReLUs on fresh sums and conv outputs: the network is memory-bound on CPU.
        skips = [F.relu(self.stem(x), inplace=True)]
        for down in self.down:
            skips.append(F.relu(down(skips[-1]), inplace=True))
        h = skips[-1]
        for conv_a, conv_b in self.blocks:
            h = F.relu(h + conv_b(F.relu(conv_a(h), inplace=True)), inplace=True)
        for level in range(len(self.down) - 1, -1, -1):
            skip = skips[level]
            h = F.relu(_upsample(self.up_coarse[level](h), skip.shape[-2:]) + self.up_skip[level](skip), inplace=True)
        return h


def action_features(action: torch.Tensor, max_tilt: float) -> torch.Tensor:
    """Critic input for an action map (B, N, 2, ...) of (alpha, beta): the angles scaled by max_tilt
    and the approach direction, (B, N, 5, ...)."""
    alpha, beta = action[:, :, 0], action[:, :, 1]
    approach = approach_from_angles(alpha, beta).movedim(-1, 2)
    return torch.cat([action / max_tilt, approach], dim=2)


class EnsembleConvSAC(nn.Module):
    """N ConvSAC agents: per agent a Gaussian actor map and a critic map (mv: Q and variance;
    qr: K quantiles), all evaluated in one vectorised pass.

    `encode(inputs (B, 8, H, W))` -> (actor_emb, critic_emb), each (B, N*C, H, W);
    `actor(actor_emb)` -> pre-squash mean and log-std (B, N, 2, H, W);
    `critic(critic_state_features(critic_emb), action (B, N or 1, 2, H, W))` -> (B, N, O, H, W)
    with O = 2 (mv: mean, raw variance) or K (qr: quantiles); `critic_at` does one pixel per sample.
    """

    def __init__(
        self,
        ensemble_size: int,
        critic_outputs: int,
        trunk_channels: list[int],
        trunk_blocks: int,
        head_hidden: int,
        max_tilt: float,
    ):
        super().__init__()
        N = ensemble_size
        self.ensemble_size = N
        self.critic_outputs = critic_outputs
        self.max_tilt = max_tilt
        self.actor_trunk = EnsembleTrunk(N, INPUT_CHANNELS, list(trunk_channels), trunk_blocks)
        self.critic_trunk = EnsembleTrunk(N, INPUT_CHANNELS, list(trunk_channels), trunk_blocks)
        C = self.actor_trunk.out_channels
        self.embedding_channels = C
        self.actor_hidden = EnsembleConv2d(N, C, head_hidden, 1)
        self.actor_out = EnsembleConv2d(N, head_hidden, 4, 1)
        self.critic_state = EnsembleConv2d(N, C, head_hidden, 1)
        self.critic_action = EnsembleConv2d(N, ACTION_FEATURES, head_hidden, 1)
        self.critic_out = EnsembleConv2d(N, head_hidden, critic_outputs, 1)

    def encode(self, inputs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.actor_trunk(inputs), self.critic_trunk(inputs)

    def actor_parameters(self) -> list[nn.Parameter]:
        return [*self.actor_trunk.parameters(), *self.actor_hidden.parameters(), *self.actor_out.parameters()]

    def critic_parameters(self) -> list[nn.Parameter]:
        actor = {id(p) for p in self.actor_parameters()}
        return [p for p in self.parameters() if id(p) not in actor]

    def actor(self, actor_emb: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        B, _, H, W = actor_emb.shape
        out = self.actor_out(F.relu(self.actor_hidden(actor_emb), inplace=True)).reshape(B, self.ensemble_size, 4, H, W)
        return out[:, :, :2], out[:, :, 2:]

    def critic_state_features(self, critic_emb: torch.Tensor) -> torch.Tensor:
        """The action-independent part of the critic's first layer, (B, N*hidden, H, W): compute it
        once per state and reuse it for every action map evaluated on that state."""
        return self.critic_state(critic_emb)

    def critic(self, state_features: torch.Tensor, action: torch.Tensor, detach_weights: bool = False) -> torch.Tensor:
        """Critic outputs (B, N, O, H, W) for action maps (B, N, 2, H, W) (or (B, 1, 2, H, W),
        broadcast to every agent). `detach_weights` blocks gradients into the critic (actor loss)."""
        B, _, H, W = state_features.shape
        N = self.ensemble_size
        feats = action_features(action.expand(B, N, 2, H, W), self.max_tilt).reshape(B, N * ACTION_FEATURES, H, W)
        h = F.relu(state_features + _conv(self.critic_action, feats, detach_weights), inplace=True)
        return _conv(self.critic_out, h, detach_weights).reshape(B, N, self.critic_outputs, H, W)

    def critic_at(self, critic_emb: torch.Tensor, pixels: torch.Tensor, action: torch.Tensor,
                  detach_weights: bool = False) -> torch.Tensor:
        """Critic outputs (B, N, O) at one pixel per sample, pixels (B, 2) long (row, col), for
        actions (B, 2) (the same action for every agent) or (B, N, 2) (one per agent).
        `detach_weights` blocks gradients into the critic (actor loss)."""
        B, _, H, W = critic_emb.shape
        N = self.ensemble_size
        emb = gather_pixels(critic_emb, pixels).reshape(B, N, self.embedding_channels)
        action = action[:, None, :].expand(B, N, 2) if action.ndim == 2 else action
        feats = action_features(action, self.max_tilt)
        h = F.relu(self.critic_state.pointwise(emb, detach_weights) + self.critic_action.pointwise(feats, detach_weights),
                   inplace=True)
        return self.critic_out.pointwise(h, detach_weights)


def gather_pixels(maps: torch.Tensor, pixels: torch.Tensor) -> torch.Tensor:
    """The values of maps (B, C, H, W) (or (B, ..., H, W)) at one pixel per sample, pixels (B, 2)
    long (row, col) -> (B, C) (or (B, ...))."""
    B, H, W = maps.shape[0], maps.shape[-2], maps.shape[-1]
    flat = maps.reshape(B, -1, H * W)
    index = (pixels[:, 0] * W + pixels[:, 1]).long()[:, None, None].expand(B, flat.shape[1], 1)
    return flat.gather(2, index).reshape(maps.shape[:-2])


def _conv(layer: EnsembleConv2d, x: torch.Tensor, detach_weights: bool) -> torch.Tensor:
    if not detach_weights:
        return layer(x)
    return ensemble_conv(x, layer.weight.detach(), layer.bias.detach(), layer.stride, layer.shared_input)
