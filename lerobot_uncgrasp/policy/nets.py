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
TILT_MARGIN = 1e-6  # relative: squash_tilt's bound is max_tilt * (1 - TILT_MARGIN)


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
        # A one-member trunk (the online learners' agents) runs its encoder's 3x3 convolutions
        # channels-last: oneDNN's strided convolution is 2.5x faster forward and backward in that layout
        # on this CPU, and a learner step 0.94x (benchmarks/bench_train.py). Several members stay
        # channels-first: there the layout changes for the 1x1 layers (channels-first, where the batched
        # matrix product is fastest) cost more than the convolutions gain (the N = 3 dense step: 1.10x).
        self.channels_last = members == 1

    @property
    def stride(self) -> int:
        """The coarsest level's stride: a crop must start on a multiple of it to see the same grid."""
        s = 1
        for down in self.down:
            s *= down.stride
        return s

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        skips, h = self._encode(x)
        return self._decode(skips, h, levels_down_to=0)

    def forward_at(self, x: torch.Tensor, pixels: torch.Tensor) -> torch.Tensor:
        """The embeddings at one pixel per sample, (B, E, C), pixels (B, 2) long (row, col) of x:
        equal to `forward(x)` gathered there, but the full-resolution decoder level runs at those
        pixels only (its bilinear upsampling evaluated in closed form), not on the whole map.
        With pixels (B, K, 2), K pixels per sample from one pass: (B, K, E, C)."""
        skips, h = self._encode(x)
        B, E, C = x.shape[0], self.members, self.out_channels
        if self.down:
            coarse_maps = self.up_coarse[0](self._decode(skips, h, levels_down_to=1))
        out = []
        for at in (pixels.unbind(1) if pixels.ndim == 3 else (pixels,)):
            if not self.down:
                out.append(gather_pixels(h, at).reshape(B, E, C))
                continue
            coarse = bilinear_at(coarse_maps, at, tuple(x.shape[-2:])).reshape(B, E, C)
            skip = gather_pixels(skips[0], at).reshape(B, E, C)
            out.append(F.relu(coarse + self.up_skip[0].pointwise(skip)))
        return torch.stack(out, dim=1) if pixels.ndim == 3 else out[0]

    def _encode(self, x: torch.Tensor) -> tuple[list[torch.Tensor], torch.Tensor]:
        # In-place ReLUs on fresh sums and conv outputs: the network is memory-bound on CPU.
        if self.channels_last:
            x = x.contiguous(memory_format=torch.channels_last)
        skips = [F.relu(self.stem(x), inplace=True)]
        for down in self.down:
            skips.append(F.relu(down(skips[-1]), inplace=True))
        h = skips[-1]
        for conv_a, conv_b in self.blocks:
            h = F.relu(h + conv_b(F.relu(conv_a(h), inplace=True)), inplace=True)
        return skips, h.contiguous()

    def _decode(self, skips: list[torch.Tensor], h: torch.Tensor, levels_down_to: int) -> torch.Tensor:
        for level in range(len(self.down) - 1, levels_down_to - 1, -1):
            skip = skips[level].contiguous()  # channels-first for the 1x1 layers (a no-op if it is)
            h = F.relu(_upsample(self.up_coarse[level](h), skip.shape[-2:]) + self.up_skip[level](skip), inplace=True)
        return h

    def receptive_field_radius(self) -> int:
        """How far (in input cells, along rows or columns) an output cell of `forward` can see:
        walked back through this trunk's layers (their kernels and strides, the bilinear
        upsampling's two taps, both branches of every skip), taking the worst output offset on
        the coarsest grid. An input cell farther away never changes that output."""
        radius = 0
        for p in range(self.stride):
            lo, hi = self._input_interval(p, p)
            radius = max(radius, p - lo, hi - p)
        return radius

    def _input_interval(self, lo: int, hi: int) -> tuple[int, int]:
        """Input cells [lo', hi'] (on an unbounded grid) that outputs [lo, hi] depend on."""

        def conv_back(layer: EnsembleConv2d, a: int, b: int) -> tuple[int, int]:
            r = layer.kernel // 2
            return layer.stride * a - r, layer.stride * b + r

        def upsample_back(a: int, b: int, factor: int) -> tuple[int, int]:
            # align_corners=False reads source floor((x + 0.5) / f - 0.5) and the next one.
            return math.floor((a + 0.5) / factor - 0.5), math.floor((b + 0.5) / factor - 0.5) + 1

        def hull(*intervals):
            return min(i[0] for i in intervals), max(i[1] for i in intervals)

        levels = len(self.down)
        need_skip: list[tuple[int, int] | None] = [None] * (levels + 1)  # on each encoder output
        need = (lo, hi)  # on the decoder output of the current level
        for level in range(levels):
            need_skip[level] = conv_back(self.up_skip[level], *need)
            need = conv_back(self.up_coarse[level], *upsample_back(*need, self.down[level].stride))
        for conv_a, conv_b in reversed(self.blocks):
            need = hull(need, conv_back(conv_a, *conv_back(conv_b, *need)))  # residual: both branches
        need_skip[levels] = need
        for level in range(levels - 1, -1, -1):
            need_skip[level] = hull(need_skip[level], conv_back(self.down[level], *need_skip[level + 1]))
        return conv_back(self.stem, *need_skip[0])


def squash_tilt(u: torch.Tensor, max_tilt: float, dim: int = 2) -> torch.Tensor:
    """The actor's squash: pre-squash (alpha, beta) `u` (size 2 along `dim`) -> max_tilt * tanh(|u|) * u / |u|.

    Bounds the combined tilt, not each angle: |(alpha, beta)| < max_tilt, and the cup's tilt
    acos(cos(alpha) cos(beta)) is at most |(alpha, beta)| (the hypotenuse of a right spherical
    triangle is shorter than the flat one), so every action is within the cell's max_tilt. Squashing
    each angle to +-max_tilt separately allowed combined tilts up to 0.80 rad for a 0.6 rad cell.
    Near 0 it is the identity times max_tilt, like the per-angle tanh it replaces. The bound sits
    TILT_MARGIN inside max_tilt: a saturated float32 angle of exactly max_tilt reads 0.6000000238 rad,
    which the cell's check (`check_grasp`) refuses."""
    r = (u.square().sum(dim=dim, keepdim=True) + 1e-12).sqrt()
    return max_tilt * (1.0 - TILT_MARGIN) * (torch.tanh(r) / r) * u


def squash_tilt_log_det(u: torch.Tensor, max_tilt: float, dim: int = 2) -> torch.Tensor:
    """log |det d squash_tilt / du| (`dim` reduced), for the SAC log-likelihood of squashed actions.
    A radial map g(r) u / r in 2-D has determinant g'(r) g(r) / r."""
    r = (u.square().sum(dim=dim) + 1e-12).sqrt()
    t = torch.tanh(r)
    bound = max_tilt * (1.0 - TILT_MARGIN)
    return torch.log(bound * (1 - t.square()) + 1e-6) + torch.log(bound * t / r + 1e-6)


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
    `critic_q` and `critic_q_on_embedding` give Q alone (B, N, ...), read out by `q_readout` (the first
    output, or the mean of the outputs) through one collapsed output row: the output layer is linear, so
    the mean of its K rows is one row, and the actor's pass costs 1/K of the output layer.
    """

    def __init__(
        self,
        ensemble_size: int,
        critic_outputs: int,
        trunk_channels: list[int],
        trunk_blocks: int,
        head_hidden: int,
        max_tilt: float,
        q_readout: str = "first",
    ):
        super().__init__()
        if q_readout not in ("first", "mean"):
            raise ValueError(f"q_readout must be 'first' (mv: the mean head) or 'mean' (qr: the quantiles' mean), got {q_readout!r}")
        N = ensemble_size
        self.ensemble_size = N
        self.critic_outputs = critic_outputs
        self.q_readout = q_readout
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

    def encode_at(self, inputs: torch.Tensor, pixels: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(actor, critic) embeddings at one pixel per sample, each (B, N, C): `encode` gathered at
        `pixels` (B, 2), without decoding the full-resolution level everywhere; at pixels (B, K, 2),
        each (B, K, N, C)."""
        return self.actor_trunk.forward_at(inputs, pixels), self.critic_trunk.forward_at(inputs, pixels)

    def receptive_field_radius(self) -> int:
        """The larger trunk's receptive-field radius in input cells (see EnsembleTrunk); the heads are 1x1."""
        return max(self.actor_trunk.receptive_field_radius(), self.critic_trunk.receptive_field_radius())

    @property
    def stride(self) -> int:
        return max(self.actor_trunk.stride, self.critic_trunk.stride)

    def actor_parameters(self) -> list[nn.Parameter]:
        return [*self.actor_trunk.parameters(), *self.actor_hidden.parameters(), *self.actor_out.parameters()]

    def critic_parameters(self) -> list[nn.Parameter]:
        actor = {id(p) for p in self.actor_parameters()}
        return [p for p in self.parameters() if id(p) not in actor]

    def actor(self, actor_emb: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        B, _, H, W = actor_emb.shape
        out = self.actor_out(F.relu(self.actor_hidden(actor_emb), inplace=True)).reshape(B, self.ensemble_size, 4, H, W)
        return out[:, :, :2], out[:, :, 2:]

    def actor_at(self, actor_emb_at: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """`actor` on gathered embeddings (B, N, C): pre-squash mean and log-std, each (B, N, 2)."""
        out = self.actor_out.pointwise(F.relu(self.actor_hidden.pointwise(actor_emb_at)))
        # Contiguous, as the full path's gathered maps are: randn_like then draws the same noise.
        return out[..., :2].contiguous(), out[..., 2:].contiguous()

    def critic_state_features(self, critic_emb: torch.Tensor) -> torch.Tensor:
        """The action-independent part of the critic's first layer, (B, N*hidden, H, W): compute it
        once per state and reuse it for every action map evaluated on that state."""
        return self.critic_state(critic_emb)

    def critic(self, state_features: torch.Tensor, action: torch.Tensor, detach_weights: bool = False) -> torch.Tensor:
        """Critic outputs (B, N, O, H, W) for action maps (B, N, 2, H, W) (or (B, 1, 2, H, W),
        broadcast to every agent). `detach_weights` blocks gradients into the critic (actor loss)."""
        B, _, H, W = state_features.shape
        h = self._critic_hidden(state_features, action, detach_weights)
        return _conv(self.critic_out, h, detach_weights).reshape(B, self.ensemble_size, self.critic_outputs, H, W)

    def critic_q(self, state_features: torch.Tensor, action: torch.Tensor, detach_weights: bool = False) -> torch.Tensor:
        """Q (B, N, H, W) of `critic`'s outputs, computed through the collapsed output row (`_q_row`)."""
        B, _, H, W = state_features.shape
        h = self._critic_hidden(state_features, action, detach_weights)
        return ensemble_conv(h, *self._q_row(detach_weights)).reshape(B, self.ensemble_size, H, W)

    def critic_at(self, critic_emb: torch.Tensor, pixels: torch.Tensor, action: torch.Tensor,
                  detach_weights: bool = False) -> torch.Tensor:
        """Critic outputs (B, N, O) at one pixel per sample, pixels (B, 2) long (row, col), for
        actions (B, 2) (the same action for every agent) or (B, N, 2) (one per agent).
        `detach_weights` blocks gradients into the critic (actor loss)."""
        return self.critic_on_embedding(self._embedding_at(critic_emb, pixels), action, detach_weights)

    def critic_q_at(self, critic_emb: torch.Tensor, pixels: torch.Tensor, action: torch.Tensor,
                    detach_weights: bool = False) -> torch.Tensor:
        """Q (B, N) of `critic_at`'s outputs, through the collapsed output row."""
        return self.critic_q_on_embedding(self._embedding_at(critic_emb, pixels), action, detach_weights)

    def critic_on_embedding(self, emb: torch.Tensor, action: torch.Tensor, detach_weights: bool = False) -> torch.Tensor:
        """`critic_at` on embeddings already gathered at the pixels, (B, N, C) -> (B, N, O)."""
        return self.critic_out.pointwise(self._critic_hidden_at(emb, action, detach_weights), detach_weights)

    def critic_q_on_embedding(self, emb: torch.Tensor, action: torch.Tensor, detach_weights: bool = False) -> torch.Tensor:
        """Q (B, N) of `critic_on_embedding`'s outputs, through the collapsed output row."""
        weight, bias = self._q_row(detach_weights)
        h = self._critic_hidden_at(emb, action, detach_weights)
        return (torch.einsum("bei,eoi->beo", h, weight[..., 0, 0]) + bias)[..., 0]

    def _critic_hidden(self, state_features: torch.Tensor, action: torch.Tensor, detach_weights: bool) -> torch.Tensor:
        """The critic's hidden layer (B, N*hidden, H, W) on action maps (B, N or 1, 2, H, W)."""
        B, _, H, W = state_features.shape
        N = self.ensemble_size
        feats = action_features(action.expand(B, N, 2, H, W), self.max_tilt).reshape(B, N * ACTION_FEATURES, H, W)
        return F.relu(state_features + _conv(self.critic_action, feats, detach_weights), inplace=True)

    def _critic_hidden_at(self, emb: torch.Tensor, action: torch.Tensor, detach_weights: bool) -> torch.Tensor:
        """The critic's hidden layer (B, N, hidden) on gathered embeddings (B, N, C), actions (B, 2) or (B, N, 2)."""
        B, N = emb.shape[0], self.ensemble_size
        action = action[:, None, :].expand(B, N, 2) if action.ndim == 2 else action
        feats = action_features(action, self.max_tilt)
        return F.relu(self.critic_state.pointwise(emb, detach_weights) + self.critic_action.pointwise(feats, detach_weights),
                      inplace=True)

    def _embedding_at(self, critic_emb: torch.Tensor, pixels: torch.Tensor) -> torch.Tensor:
        """The critic embedding (B, N*C, H, W) at one pixel per sample -> (B, N, C)."""
        return gather_pixels(critic_emb, pixels).reshape(critic_emb.shape[0], self.ensemble_size, self.embedding_channels)

    def q_of_outputs(self, out: torch.Tensor) -> torch.Tensor:
        """Q (B, N, ...) of critic outputs (B, N, O, ...) by `q_readout`: what `_q_row` computes in one row."""
        return out[:, :, 0] if self.q_readout == "first" else out.mean(dim=2)

    def _q_row(self, detach_weights: bool) -> tuple[torch.Tensor, torch.Tensor]:
        """The output layer's Q row: weight (N, 1, hidden, 1, 1) and bias (N, 1)."""
        weight, bias = self.critic_out.weight, self.critic_out.bias
        if detach_weights:
            weight, bias = weight.detach(), bias.detach()
        if self.q_readout == "first":
            return weight[:, :1], bias[:, :1]
        return weight.mean(dim=1, keepdim=True), bias.mean(dim=1, keepdim=True)


def gather_pixels(maps: torch.Tensor, pixels: torch.Tensor) -> torch.Tensor:
    """The values of maps (B, C, H, W) (or (B, ..., H, W)) at one pixel per sample, pixels (B, 2)
    long (row, col) -> (B, C) (or (B, ...))."""
    pixels = pixels.long()
    # Advanced indexing reads only the B pixels, in any memory layout (a channels-last map too).
    return maps[torch.arange(maps.shape[0], device=maps.device), ..., pixels[:, 0], pixels[:, 1]]


def crop_window(size: int, centres: torch.Tensor, radius: int, stride: int) -> tuple[int, torch.Tensor]:
    """Along one axis of `size` cells: the length n and the per-sample starts (B,) of windows that
    hold every cell within `radius` of `centres` (B,), start on multiples of `stride` (so a strided
    network sees the same grid as on the full axis) and stay inside the axis. n = size (start 0)
    when such a window would not be shorter, or when size is not a multiple of stride."""
    n = -(-(2 * radius + stride) // stride) * stride  # covers the worst misalignment of the centre
    if n >= size or size % stride:
        return size, torch.zeros_like(centres)
    start = torch.div(centres - radius, stride, rounding_mode="floor") * stride
    return n, start.clamp(0, size - n)


def receptive_crops(maps: list[torch.Tensor], pixels: torch.Tensor, radius: int, stride: int
                    ) -> tuple[list[torch.Tensor], torch.Tensor]:
    """Crops of maps [(B, C_i, H, W)] around one pixel per sample (B, 2) (row, col) that hold
    everything within `radius` cells of it (see `crop_window`), and the pixels in crop coordinates.
    A fully convolutional network whose receptive-field radius is at most `radius` computes the
    same output at the pixel from the crop as from the full map (zero padding is the same at the
    map's own border, and the crop's other borders are out of reach)."""
    H, W = maps[0].shape[-2:]
    pixels = pixels.long()
    h, top = crop_window(H, pixels[:, 0], radius, stride)
    w, left = crop_window(W, pixels[:, 1], radius, stride)
    if (h, w) == (H, W):
        return list(maps), pixels
    rows = (top[:, None] + torch.arange(h, device=pixels.device))[:, :, None]  # (B, h, 1)
    cols = (left[:, None] + torch.arange(w, device=pixels.device))[:, None, :]  # (B, 1, w)
    b = torch.arange(len(pixels), device=pixels.device)[:, None, None]
    crops = [m[b, :, rows, cols].permute(0, 3, 1, 2) for m in maps]  # advanced indexing puts C last
    return crops, pixels - torch.stack([top, left], dim=1)


def bilinear_at(maps: torch.Tensor, pixels: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """`F.interpolate(maps, size, mode="bilinear", align_corners=False)` evaluated at one output
    pixel per sample only: maps (B, C, h, w), pixels (B, 2) long on the (H, W) = size grid -> (B, C).
    The source coordinates follow PyTorch's rule (scale in/out, clamped at 0)."""
    B, C, h, w = maps.shape
    flat = maps.reshape(B, C, h * w)

    def taps(dst: torch.Tensor, n_in: int, n_out: int):
        src = ((dst.to(torch.float32) + 0.5) * (n_in / n_out) - 0.5).clamp_min(0.0)
        i0 = src.floor().long().clamp_max(n_in - 1)
        i1 = (i0 + 1).clamp_max(n_in - 1)
        frac = (src - i0.to(torch.float32)).to(maps.dtype)[:, None]
        return i0, i1, 1.0 - frac, frac

    r0, r1, wr0, wr1 = taps(pixels[:, 0], h, size[0])
    c0, c1, wc0, wc1 = taps(pixels[:, 1], w, size[1])

    def at(r: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
        return flat.gather(2, (r * w + c)[:, None, None].expand(B, C, 1))[..., 0]

    return wr0 * (wc0 * at(r0, c0) + wc1 * at(r0, c1)) + wr1 * (wc0 * at(r1, c0) + wc1 * at(r1, c1))


def _conv(layer: EnsembleConv2d, x: torch.Tensor, detach_weights: bool) -> torch.Tensor:
    if not detach_weights:
        return layer(x)
    return ensemble_conv(x, layer.weight.detach(), layer.bias.detach(), layer.stride, layer.shared_input)
