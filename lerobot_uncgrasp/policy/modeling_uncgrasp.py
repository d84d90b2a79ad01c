"""The `uncgrasp` policy: an ensemble of N ConvSAC agents with MV or QR critics and UCB grasp selection.

Data path of one decision: maps (color, height, mask) -> normals from the height map -> one
vectorised pass of N actors and N critics -> Q, uncertainty and action maps -> argmax over valid
pixels -> (x, y, z, alpha, beta) in the base frame.

Normals are computed here, in the model's input path, not in a processor step: `forward` applies
the training augmentation (a rotation of the height map) first, and normals derived afterwards
stay consistent with the rotated scene by construction; the online learners, which call
`forward` on replay batches directly, get the same inputs as `lerobot-train`.
"""

from __future__ import annotations

import logging
import math

import torch
import torch.nn.functional as F
from lerobot.policies.pretrained import PreTrainedPolicy
from torch import Tensor, nn

from lerobot_uncgrasp.constants import (
    ACTION,
    DENSE_TARGET_KEYS,
    GRASP_PIXEL,
    OBS_COLOR,
    OBS_HEIGHT,
    OBS_MASK,
    REWARD,
    TARGET_ACTION,
    TARGET_Q,
)
from lerobot_uncgrasp.perception import normals_from_height, surface_centred_pixels
from lerobot_uncgrasp.perception.normals import normals_radius
from lerobot_uncgrasp.policy.configuration_uncgrasp import UncGraspConfig
from lerobot_uncgrasp.policy.losses import quantile_huber_loss
from lerobot_uncgrasp.policy.nets import (
    INPUT_CHANNELS,
    EnsembleConvSAC,
    gather_pixels,
    receptive_crops,
    squash_tilt,
    squash_tilt_log_det,
)
from lerobot_uncgrasp.policy.processor_uncgrasp import BOOTSTRAP_WEIGHTS, check_policy_maps
from lerobot_uncgrasp.policy.uncertainty import (
    mv_uncertainty,
    qr_uncertainty,
    selection_diagnostics,
    ucb,
    ucb_bonus_map,
    ucb_delta,
    uncertainty_map,
)

logger = logging.getLogger(__name__)


class UncGraspPolicy(PreTrainedPolicy):
    """Ensemble ConvSAC grasp policy (see the package docs and UncGraspConfig).

    Attributes set by the caller: `explore` (bool, default False: greedy argmax Q with the mean
    action, as evaluation requires); `set_online_step(step)` drives the cosine UCB schedule.
    After every `select_action`, `last_selection` holds per-sample `pixel` (B, 2) long (-1 for
    no grasp), `ranked_pixel` (B, 2) the pixel the score ranked first (`pixel` unless `pick_centring_radius`
    moved it), `q` (B,) the ensemble's Q of the executed grasp, `uncertainty` (B,) the configured
    uncertainty map at that pixel, `delta` (float, the UCB ratio used; 0 unless UCB explored),
    `no_grasp` (B,) bool and `diagnostics` (`uncertainty.selection_diagnostics`: the UCB bonus
    against the Q gap, whether exploration changed the choice, the agents' spread there).
    """

    config_class = UncGraspConfig
    name = "uncgrasp"

    def __init__(self, config: UncGraspConfig, dataset_stats=None, dataset_meta=None, **kwargs):
        super().__init__(config)
        config.validate_features()
        self.config = config
        self.grid = config.grid
        N = config.ensemble_size
        self.model = EnsembleConvSAC(
            ensemble_size=N,
            critic_outputs=config.critic_outputs,
            trunk_channels=config.trunk_channels,
            trunk_blocks=config.trunk_blocks,
            head_hidden=config.head_hidden,
            max_tilt=config.max_tilt,
            q_readout="first" if config.critic == "mv" else "mean",
        )
        self.log_temperature = nn.Parameter(
            torch.full((N,), math.log(config.temperature_init)), requires_grad=config.learn_temperature
        )
        K = config.num_quantiles
        self.register_buffer("quantile_taus", (2 * torch.arange(K, dtype=torch.float32) + 1) / (2 * K), persistent=False)
        self.explore = False
        self.online_step = 0
        self.last_selection: dict | None = None
        # The (B, H, W) maps the last select_action ranked on (q, q_ucb, v_*): references, kept for live views.
        self.last_maps: dict[str, Tensor] = {}
        self._excluded: dict[int, set[tuple[int, int]]] = {}  # batch sample -> pixels refused this episode
        self._excluded_regions: Tensor | None = None  # (B, H, W) bool: discs around failed grasps (`reset`)
        self._last_pick: tuple[Tensor, Tensor, Tensor] | None = None  # pixel (B, 2), height and mask (B, H, W)
        self._failed_picks: list[Tensor] = []  # the pixels (B, 2) of the failed grasps this episode (-1: none)

    # ---------------------------------------------------------------- loading

    @classmethod
    def from_pretrained(cls, pretrained_name_or_path, *, config=None, **kwargs):
        """LeRobot's loader, with the checkpoint checked first: a missing local folder is reported
        as such (not as a bad Hub repo id), and every JSON and safetensors file of a local folder
        (config, weights, the processors loaded next to it) must parse, with finite weights; the
        error names the file (`hub.verify.verify_pretrained_model`). A Hub repo id is downloaded
        first (bounded in time, `hub.limits`); one the project ships falls back to its shipped copy
        when the Hub cannot serve it, and says so (`hub.transfer.pull_checkpoint`)."""
        from lerobot_uncgrasp.hub.transfer import resolve_pretrained
        from lerobot_uncgrasp.hub.verify import check_local_path, verify_pretrained_model

        check_local_path(pretrained_name_or_path)
        download = {k: kwargs[k] for k in ("cache_dir", "local_files_only", "force_download") if kwargs.get(k)}
        folder = resolve_pretrained(pretrained_name_or_path, revision=kwargs.get("revision"), **download)
        verify_pretrained_model(folder)
        return super().from_pretrained(folder, config=config, **kwargs)

    @classmethod
    def _load_as_safetensor(cls, model, model_file: str, map_location: str, strict: bool):
        """Load the weights with every error naming `model_file`: unreadable or truncated files, NaN or
        inf weights, and weights missing for this config (LeRobot's loader would leave them random)."""
        from lerobot_uncgrasp.hub.verify import CheckpointError, load_safetensors_file

        tensors = load_safetensors_file(model_file)
        expected = model.state_dict()
        missing = sorted(set(expected) - set(tensors))
        unexpected = sorted(set(tensors) - set(expected))
        if missing or (strict and unexpected):
            raise CheckpointError(
                f"{model_file}: does not match this policy config: missing {missing[:5]}{' ...' if len(missing) > 5 else ''}, "
                f"unexpected {unexpected[:5]}{' ...' if len(unexpected) > 5 else ''}"
            )
        bad_shapes = [f"{k} {tuple(tensors[k].shape)} != {tuple(v.shape)}" for k, v in expected.items() if tensors[k].shape != v.shape]
        if bad_shapes:
            raise CheckpointError(f"{model_file}: tensor shapes do not match this policy config: {bad_shapes[:3]}")
        model.load_state_dict({k: tensors[k] for k in expected}, strict=True)
        return model

    # ---------------------------------------------------------------- LeRobot API

    def get_optim_params(self) -> list[dict]:
        groups = [
            {"params": self.model.actor_parameters(), "lr": self.config.actor_lr},
            {"params": self.model.critic_parameters(), "lr": self.config.critic_lr},
        ]
        if self.config.learn_temperature:
            groups.append({"params": [self.log_temperature], "lr": self.config.temperature_lr})
        return groups

    def reset(self):
        """A new episode: forget the last selection, the pixels the cell refused and the failed spots."""
        self.last_selection = None
        self._excluded = {}
        self._excluded_regions = None
        self._last_pick = None
        self._failed_picks = []

    def set_online_step(self, step: int) -> None:
        """The online step count that drives the cosine UCB schedule."""
        self.online_step = int(step)

    @property
    def ucb_delta(self) -> float:
        c = self.config
        return ucb_delta(c.ucb_schedule, c.ucb_ratio, self.online_step, c.ucb_schedule_steps)

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], **kwargs) -> Tensor:
        return self.select_action(batch, **kwargs).unsqueeze(1)

    # ---------------------------------------------------------------- inference

    def _inputs(self, batch: dict[str, Tensor]) -> tuple[dict[str, Tensor], Tensor]:
        """The maps and the network input (B, 8, H, W): color, normals, height, mask."""
        obs = self._checked_maps(batch)
        return obs, self._network_input(obs[OBS_COLOR], obs[OBS_HEIGHT], obs[OBS_MASK])

    def _checked_maps(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        """The three maps on the policy's device. They come cleaned by the preprocessor
        (`sanitize_maps`, the one place they are); here only their keys and shapes are checked."""
        check_policy_maps(batch, self.config.map_height, self.config.map_width)
        device = self.log_temperature.device
        return {k: batch[k].to(device) for k in (OBS_COLOR, OBS_HEIGHT, OBS_MASK)}

    def _network_input(self, color: Tensor, height: Tensor, mask: Tensor) -> Tensor:
        """(B, 8, h, w): color, normals, height, mask, from sanitised maps of any size (a crop too)."""
        normals = normals_from_height(height, mask, self.grid.cell_size, self.config.normals_smoothing)
        x = torch.cat([color * 2.0 - 1.0, normals, height / self.config.height_scale, mask], dim=1)
        assert x.shape[1] == INPUT_CHANNELS
        return x

    def _actor_maps(self, actor_emb: Tensor) -> tuple[Tensor, Tensor]:
        """Pre-squash mean and log-std (B, N, 2, H, W), log-std bounded softly to [log_std_min, log_std_max]."""
        return self._bounded_log_std(*self.model.actor(actor_emb))

    def _bounded_log_std(self, mean: Tensor, raw_log_std: Tensor) -> tuple[Tensor, Tensor]:
        lo, hi = self.config.log_std_min, self.config.log_std_max
        return mean, lo + 0.5 * (hi - lo) * (torch.tanh(raw_log_std) + 1.0)

    def input_radius(self) -> int:
        """How far (in map cells) the networks' output at a pixel can see into the raw maps: the
        trunks' receptive field (computed from their layers) plus the normals' own reach."""
        return self.model.receptive_field_radius() + normals_radius(self.config.normals_smoothing)

    def _embeddings_at(self, obs: dict[str, Tensor], pixels: Tensor, reach: int = 0) -> tuple[Tensor, Tensor]:
        """(actor, critic) embeddings (B, N, C) at one pixel per sample, computed on crops of the
        maps that hold the pixels' receptive fields (the whole map when those are as large) and
        decoded at full resolution only there: the same values, loss and gradients as the full map.
        With pixels (B, K, 2) within `reach` cells of each sample's first, (B, K, N, C) from one crop."""
        centre = pixels[:, 0] if pixels.ndim == 3 else pixels
        crops, at = receptive_crops([obs[OBS_COLOR], obs[OBS_HEIGHT], obs[OBS_MASK]], centre,
                                    self.input_radius() + reach, self.model.stride)
        if pixels.ndim == 3:
            at = pixels - (centre - at)[:, None]
        return self.model.encode_at(self._network_input(*crops), at)

    def _outcome_disc(self, obs: dict[str, Tensor], pixels: Tensor) -> tuple[Tensor, Tensor, int]:
        """The cells a transition's outcome teaches (`outcome_disc_radius`): (B, K, 2) long, the executed
        cell first, and their weights (B, K) (same surface, inside the map, valid depth; each row sums to
        1), and the disc's reach in cells. K = 1 (weight 1) without the disc."""
        R = self.config.outcome_disc_radius / self.grid.cell_size
        reach = math.floor(R + 1e-6)
        B = pixels.shape[0]
        if reach < 1:
            return pixels[:, None], torch.ones(B, 1, device=pixels.device), 0
        d = torch.arange(-reach, reach + 1, device=pixels.device)
        offsets = torch.cartesian_prod(d, d)
        offsets = offsets[offsets.square().sum(dim=1) <= R**2 + 1e-6]
        offsets = torch.cat([offsets.new_zeros(1, 2), offsets[offsets.abs().sum(dim=1) > 0]])  # (K, 2)
        height, valid = obs[OBS_HEIGHT][:, 0], obs[OBS_MASK][:, 0] > 0.5
        H, W = height.shape[-2:]
        cells = pixels[:, None] + offsets[None]  # (B, K, 2)
        inside = (cells >= 0).all(dim=2) & (cells[..., 0] < H) & (cells[..., 1] < W)
        cells = torch.where(inside[..., None], cells, pixels[:, None])
        b = torch.arange(B, device=pixels.device)[:, None]
        at = height[b, cells[..., 0], cells[..., 1]]
        step = (at - at[:, :1]).abs()
        same = inside & valid[b, cells[..., 0], cells[..., 1]] & (step <= self.config.outcome_disc_max_step)
        same[:, 0] = True
        weight = same.float()
        return cells, weight / weight.sum(dim=1, keepdim=True), reach

    def _critic_q(self, out: Tensor) -> Tensor:
        """Q (B, N, ...) from raw critic outputs (B, N, O, ...): the mean head (mv) or the quantile mean (qr)."""
        return self.model.q_of_outputs(out)

    def _variance(self, out: Tensor) -> Tensor:
        return F.softplus(out[:, :, 1]) + self.config.min_variance

    def _ensemble_maps(self, out: Tensor) -> dict[str, Tensor]:
        if self.config.critic == "mv":
            member_q, member_var = out[:, :, 0], self._variance(out)
            return {**mv_uncertainty(member_q, member_var), "member_q": member_q, "member_var": member_var}
        return {**qr_uncertainty(out), "member_q": out.mean(dim=2), "member_quantiles": out}

    def _forward_maps(self, x: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
        """The networks on input maps x (B, 8, h, w): pre-squash mean and log-std (B, N, 2, h, w), A_mu (B, 2, h, w)
        (the mean of the agents' A_mu,j), the critics' state features, and every critic's raw outputs on A_mu."""
        actor_emb, critic_emb = self.model.encode(x)
        mean, log_std = self._actor_maps(actor_emb)
        action_map = squash_tilt(mean, self.config.max_tilt).mean(dim=1)
        state_features = self.model.critic_state_features(critic_emb)
        return mean, log_std, action_map, state_features, self.model.critic(state_features, action_map.unsqueeze(1))

    def _predict(self, batch: dict[str, Tensor]) -> tuple[dict[str, Tensor], dict[str, Tensor]]:
        obs, x = self._inputs(batch)
        mean, log_std, action_map, state_features, out = self._forward_maps(x)
        maps = self._ensemble_maps(out)
        v = uncertainty_map(maps, self.config.uncertainty)
        u = ucb_bonus_map(v, self.config.ucb_scale)
        maps["q_ucb"] = ucb(maps["q"], u, self.ucb_delta)
        maps["action_map"] = action_map
        internals = {"mean": mean, "log_std": log_std, "state_features": state_features, "obs": obs, "v": v, "u": u}
        return maps, internals

    def _rotation_averaged_q(self, obs: dict[str, Tensor], q_map: Tensor) -> Tensor:
        """(B, H, W): `q_map` (the unturned maps' ensemble Q) averaged with the ensemble Q of the maps turned by
        k quarter turns (k = 2 for `greedy_rotations` 2; 1, 2, 3 for 4), each computed on its own A_mu and
        turned back. A fully convolutional net takes the (W, H) maps of an odd turn as they are."""
        turns = (2,) if self.config.greedy_rotations == 2 else (1, 2, 3)
        total = q_map.clone()
        for k in turns:
            turned = [torch.rot90(obs[key], k, dims=(-2, -1)) for key in (OBS_COLOR, OBS_HEIGHT, OBS_MASK)]
            out = self._forward_maps(self._network_input(*turned))[-1]
            total += torch.rot90(self._critic_q(out).mean(dim=1), -k, dims=(-2, -1))
        return total / (len(turns) + 1)

    @torch.no_grad()
    def greedy_q(self, batch: dict[str, Tensor]) -> Tensor:
        """(B, H, W): the Q a greedy decision ranks the pixels by (before the LCB and erosion rules): the
        ensemble's Q, averaged over quarter turns of the maps when `greedy_rotations` > 1."""
        maps, internals = self._predict(batch)
        if self.config.greedy_rotations == 1:
            return maps["q"]
        return self._rotation_averaged_q(internals["obs"], maps["q"])

    @torch.no_grad()
    def predict_maps(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        """Inference only (no gradients). Maps (B, H, W): q, v_epistemic, v_aleatoric, v_total, q_ucb (with the scheduled delta);
        action_map (B, 2, H, W) = mean of the agents' A_mu; member_q (B, N, H, W); and member_var
        (B, N, H, W) for mv or member_quantiles (B, N, K, H, W) for qr."""
        maps, _ = self._predict(batch)
        return maps

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], explore: bool | None = None, **kwargs) -> Tensor:
        """One grasp per sample, (B, 5) = x, y, z [m, base frame], alpha, beta [rad].

        Greedy: argmax Q with A_mu. Exploring with `ucb`: argmax Q + delta * V with A_mu; with `sac`:
        an action map sampled from the ensemble's Gaussian policy, argmax of Q on it, the sampled
        action there. A greedy decision (any, with `pick_centring_when_exploring`) with
        `pick_centring_radius` moves that pixel to the middle of its surface (`perception.surface_centred_pixels`) and reads the grasp there. Only pixels with
        valid depth that were not refused in this episode (`exclude_pixel`) are candidates. A sample gets a NaN action and `no_grasp` True, with the
        reason in `last_selection["reason"]`, when no candidate is left, or when the network's score
        or action is not finite at any valid pixel: a network that outputs NaN or inf is broken,
        and none of its grasps is trusted."""
        explore = self.explore if explore is None else bool(explore)
        maps, internals = self._predict(batch)
        self.last_maps = {k: maps[k] for k in ("q", "q_ucb", "v_epistemic", "v_aleatoric", "v_total")}
        action_map, q_map, delta = maps["action_map"], maps["q"], 0.0
        if not explore:
            if self.config.greedy_rotations > 1:
                q_map = self._rotation_averaged_q(internals["obs"], q_map)
            score = q_map
            if self.config.greedy_lcb_ratio > 0:
                score = ucb(q_map, ucb_bonus_map(maps["v_epistemic"], "std"), -self.config.greedy_lcb_ratio)
        elif self.config.exploration == "ucb":
            score, delta = maps["q_ucb"], self.ucb_delta
        else:
            action_map = self._sample_ensemble_action_map(internals["mean"], internals["log_std"])
            score = q_map = self.model.critic_q(internals["state_features"], action_map.unsqueeze(1)).mean(dim=1)  # Q of the sampled actions
        height, mask = internals["obs"][OBS_HEIGHT][:, 0], internals["obs"][OBS_MASK][:, 0] > 0.5
        B, H, W = score.shape
        self._exclude_unchanged_picks(height, mask, area=not explore)
        finite = torch.isfinite(score) & torch.isfinite(q_map) & torch.isfinite(action_map).all(dim=1)
        broken = (mask & ~finite).reshape(B, -1).any(dim=1)  # (B,): a non-finite output where it could be chosen
        candidates = mask & finite & ~self._excluded_mask(B, H, W, score.device)
        if self.config.pick_erosion > 0:
            score = eroded_score(score, mask & finite, self.config.pick_erosion)
        # Masked out with a boolean, never by a score: -inf survives no nan_to_num and no argmax tie.
        flat = torch.where(candidates, score, torch.zeros_like(score)).reshape(B, H * W)
        no_grasp = broken | ~candidates.reshape(B, -1).any(dim=1)
        flat = torch.where(candidates.reshape(B, -1), flat, torch.full_like(flat, -torch.inf))
        index = torch.where(no_grasp, 0, flat.argmax(dim=1))
        rows, cols = index // W, index % W
        batch_index = torch.arange(B, device=score.device)
        chosen_ok = candidates[batch_index, rows, cols]
        no_grasp = no_grasp | ~chosen_ok  # belt and braces: the chosen pixel itself must be a candidate
        # The stop rule: a greedy decision stops when the map's best Q is below min_grasp_q ("nothing looks
        # graspable"); an explorer, which learns what its critic rates low by grasping there, only when even its best
        # exploration score (flat: the ranked score, -inf off the candidates) is below min_explore_score.
        threshold = self.config.min_explore_score if explore else self.config.min_grasp_q
        too_low = torch.zeros_like(no_grasp)
        if threshold > 0:
            best = flat.amax(dim=1) if explore else torch.where(candidates, q_map, -torch.inf).reshape(B, -1).amax(dim=1)
            too_low = ~no_grasp & (best < threshold)
            no_grasp = no_grasp | too_low
        ranked = torch.stack([rows, cols], dim=1)
        if self.config.pick_centring_radius > 0 and (not explore or self.config.pick_centring_when_exploring):
            centred = surface_centred_pixels(height, candidates, ranked, self.config.pick_centring_radius / self.grid.cell_size,
                                             self.config.pick_centring_max_step)
            rows, cols = torch.where(no_grasp[:, None], ranked, centred).unbind(dim=1)
        x, y = self.grid.pixel_to_xy(rows.to(score.dtype), cols.to(score.dtype))
        z = self.grid.floor_z + height[batch_index, rows, cols]
        tilt, q_at = action_map[batch_index, :, rows, cols], q_map[batch_index, rows, cols]
        if self.config.pick_centring_tilt != "moved":
            own_q = q_map if explore and self.config.exploration == "sac" else maps["q"]  # Q of action_map, unturned
            tilt, q_at = self._centred_tilt(internals["state_features"], action_map, ranked.clamp_min(0), rows, cols, tilt,
                                            own_q[batch_index, rows, cols])
        action = torch.cat([torch.stack([x, y, z], dim=1), tilt], dim=1)
        action[no_grasp] = torch.nan
        q_at = torch.where(no_grasp, torch.nan, q_at)  # Q of the executed grasp
        v_at = torch.where(no_grasp, torch.nan, internals["v"][batch_index, rows, cols])
        pixel = torch.stack([rows, cols], dim=1)
        pixel[no_grasp] = -1
        ranked[no_grasp] = -1
        reasons = [((f"the best exploration score is below min_explore_score = {threshold:g}: nothing looks worth a try"
                     if explore else f"the best grasp's Q is below min_grasp_q = {threshold:g}: nothing looks graspable")
                    if too_low[b] else self._no_grasp_reason(mask[b], finite[b], candidates[b])) if no_grasp[b] else ""
                   for b in range(B)]
        if broken.any():
            logger.error("uncgrasp: no grasp, %s", next(r for r, bad in zip(reasons, broken.tolist(), strict=True) if bad))
        # The decision the score made: centring moves the grasp, not the choice exploration made.
        diagnostics = selection_diagnostics(maps["q"], internals["u"], maps["member_q"], candidates, ranked,
                                            self.ucb_delta if self.config.exploration == "ucb" else 0.0)
        self.last_selection = {"pixel": pixel, "ranked_pixel": ranked, "q": q_at, "uncertainty": v_at, "delta": delta, "no_grasp": no_grasp,
                               "reason": reasons, "diagnostics": diagnostics}
        if self.config.retry_exclusion_radius > 0:
            self._last_pick = (pixel.clone(), height.clone(), mask.clone())
        return action

    def _centred_tilt(self, state_features: Tensor, action_map: Tensor, ranked: Tensor, rows: Tensor, cols: Tensor,
                      moved_tilt: Tensor, moved_q: Tensor) -> tuple[Tensor, Tensor]:
        """The tilt (B, 2) a centred grasp executes at (rows, cols) by `pick_centring_tilt`, and the ensemble's Q (B,)
        of that tilt there: the ranked pixel's A_mu, or whichever of it and the moved cell's A_mu rates higher."""
        B, _, H, W = action_map.shape
        batch_index = torch.arange(B, device=action_map.device)
        ranked_tilt = action_map[batch_index, :, ranked[:, 0], ranked[:, 1]]
        uniform = ranked_tilt[:, None, :, None, None].expand(B, 1, 2, H, W)  # the critic reads each pixel's action alone
        ranked_q = self.model.critic_q(state_features, uniform).mean(dim=1)[batch_index, rows, cols]
        if self.config.pick_centring_tilt == "ranked":
            return ranked_tilt, ranked_q
        better = (ranked_q > moved_q)[:, None]
        return torch.where(better, ranked_tilt, moved_tilt), torch.maximum(ranked_q, moved_q)

    def _pick_discs(self, pixel: Tensor, H: int, W: int, radius_m: float | None = None) -> Tensor:
        """(B, H, W) bool: the cells within `radius_m` (default `retry_exclusion_radius`) of each sample's pick
        (none for pixel -1)."""
        radius = (self.config.retry_exclusion_radius if radius_m is None else radius_m) / self.grid.cell_size
        rows = torch.arange(H, device=pixel.device)[None, :, None]
        cols = torch.arange(W, device=pixel.device)[None, None, :]
        r, c = pixel[:, 0, None, None], pixel[:, 1, None, None]
        return ((rows - r).square() + (cols - c).square() <= radius**2 + 1e-6) & (r >= 0)

    def _exclude_unchanged_picks(self, height: Tensor, mask: Tensor, area: bool = True) -> None:
        """Exclude the disc around the last pick where nothing in it moved since (`retry_exclusion_radius`):
        the grasp failed and the same heights would draw it again. Cells seen before and now count. With
        `area` (greedy decisions: every online run learned without it), also where the disc's mean height fell
        by less than `retry_min_drop` (the object is still there), and `retry_area_radius`'s area."""
        last = self._last_pick
        if self.config.retry_exclusion_radius <= 0 or last is None or last[1].shape != height.shape:
            return
        pixel, before, seen_before = last
        disc = self._pick_discs(pixel, *height.shape[1:])
        both = disc & mask & seen_before
        seen = both.flatten(1).any(dim=1)
        change = torch.where(both, (height - before).abs(), torch.zeros_like(height)).flatten(1).amax(dim=1)
        failed = seen & (change < self.config.retry_min_height_change)
        if area and self.config.retry_min_drop > 0:
            drop = torch.where(both, before - height, torch.zeros_like(height)).flatten(1).sum(dim=1)
            failed = failed | (seen & (drop < self.config.retry_min_drop * both.flatten(1).sum(dim=1)))
        if failed.any():
            region = disc & failed[:, None, None]
            if self.config.retry_area_radius > 0 and area:
                region = region | self._failed_area(torch.where(failed[:, None], pixel, -1), *height.shape[1:])
            self._excluded_regions = region if self._excluded_regions is None else self._excluded_regions | region

    def _failed_area(self, failed: Tensor, H: int, W: int) -> Tensor:
        """(B, H, W) bool: the disc of `retry_area_radius` around this failure (pixel (B, 2), -1 for none) where
        it is the `retry_area_failures`-th failure of the episode within that radius, and nothing elsewhere."""
        if self._failed_picks and self._failed_picks[0].shape != failed.shape:
            self._failed_picks = []  # another batch: its episode's failures are not these
        self._failed_picks.append(failed.clone())
        radius = self.config.retry_area_radius / self.grid.cell_size
        earlier = torch.stack(self._failed_picks, dim=1).float()  # (B, F, 2), this one included
        near = ((earlier - failed[:, None].float()).norm(dim=2) <= radius + 1e-6) & (earlier[..., 0] >= 0)
        crowded = (near.sum(dim=1) >= self.config.retry_area_failures) & (failed[:, 0] >= 0)
        return self._pick_discs(failed, H, W, self.config.retry_area_radius) & crowded[:, None, None]

    @staticmethod
    def _no_grasp_reason(mask: Tensor, finite: Tensor, candidates: Tensor) -> str:
        valid = int(mask.sum())
        if valid == 0:
            return "no pixel with valid depth in the height map"
        bad = int((mask & ~finite).sum())
        if bad:
            return (f"the network's output is not finite (NaN or inf) at {bad} of the {valid} valid pixels: "
                    f"the checkpoint or the inputs are broken, no grasp is trusted")
        if not candidates.any():
            return (f"every one of the {valid} valid pixels was refused by the cell or lies where a grasp failed "
                    f"in this episode")
        return "the chosen pixel is not a candidate"

    def exclude_pixel(self, pixel, sample: int = 0) -> None:
        """Never choose `pixel` (row, col) again for batch sample `sample` until `reset()`: a grasp
        the cell refused moves nothing, so the same observation would ask for it again."""
        r, c = (int(v) for v in torch.as_tensor(pixel).reshape(-1)[:2].tolist())
        if r >= 0 and c >= 0:
            self._excluded.setdefault(int(sample), set()).add((r, c))

    def _excluded_mask(self, B: int, H: int, W: int, device) -> Tensor:
        regions = self._excluded_regions
        if regions is not None and regions.shape == (B, H, W):
            excluded = regions.to(device).clone()
        else:
            excluded = torch.zeros(B, H, W, dtype=torch.bool, device=device)
        for b, pixels in self._excluded.items():
            for r, c in pixels:
                if b < B and r < H and c < W:
                    excluded[b, r, c] = True
        return excluded

    def _sample_ensemble_action_map(self, mean: Tensor, log_std: Tensor) -> Tensor:
        """One draw (B, 2, H, W) from the ensemble's Gaussian policy: the agents' pre-squash means and
        standard deviations averaged per pixel, then squashed into the cell's tilt cone (`squash_tilt`)."""
        u = mean.mean(dim=1) + log_std.exp().mean(dim=1) * torch.randn_like(mean[:, 0])
        return squash_tilt(u, self.config.max_tilt, dim=1)

    # ---------------------------------------------------------------- training

    def forward(self, batch: dict[str, Tensor], reduction: str = "mean") -> tuple[Tensor, dict[str, float]]:
        """Loss on dense offline targets (target.q / target.action) and/or grasp
        transitions (grasp.pixel, action, next.reward: the critic loss at the executed pixel only).

        Returns (loss, logs); `reduction="none"` gives the per-sample loss (B,)."""
        has_dense = all(k in batch for k in DENSE_TARGET_KEYS)
        has_transitions = GRASP_PIXEL in batch
        if not (has_dense or has_transitions):
            raise ValueError(
                f"uncgrasp's forward needs dense targets {list(DENSE_TARGET_KEYS)} or grasp transitions "
                f"({GRASP_PIXEL!r}, {ACTION!r}, {REWARD!r}); got keys {sorted(batch)}"
            )
        crop = self._dense_crop_size() if has_dense and not has_transitions and self.training else None
        if crop is None and has_dense and not has_transitions and self.config.augmentation and self.training:
            from lerobot_uncgrasp.policy.augmentation import augment_dense_batch

            batch = augment_dense_batch(batch, self.config)
        c = self.config
        online = has_transitions and not has_dense
        local = online and c.local_transition_loss
        device = self.log_temperature.device
        if online and c.augment_transitions and self.training and isinstance(batch.get(ACTION), Tensor):
            from lerobot_uncgrasp.policy.augmentation import augment_dense_batch

            obs = self._checked_maps(batch)
            batch = augment_dense_batch({**batch, **obs, GRASP_PIXEL: batch[GRASP_PIXEL].to(device),
                                         ACTION: batch[ACTION].to(device)}, c)
        if local:
            # Only the executed pixels carry a loss: compute what they need (`_embeddings_at`).
            obs = self._checked_maps(batch)
            B = obs[OBS_HEIGHT].shape[0]
            pixels, executed, reward, attempted = self._transitions(batch, B)
            cells, cell_weight, reach = self._outcome_disc(obs, pixels)
            actor_cells, critic_cells = self._embeddings_at(obs, cells, reach)  # (B, K, N, C)
            actor_at, critic_at = actor_cells[:, 0], critic_cells[:, 0]
        else:
            obs, x, batch = self._cropped_dense_inputs(batch, crop) if crop else (*self._inputs(batch), batch)
            B = x.shape[0]
            valid = obs[OBS_MASK][:, 0]  # (B, H, W)
            actor_emb, critic_emb = self.model.encode(x)
            state_features = self.model.critic_state_features(critic_emb)
        N = c.ensemble_size
        per_agent = torch.zeros(B, N, device=device)  # (B, N): each agent's loss per sample
        logs: dict[str, float] = {}

        if has_dense:
            target_q, target_action, labelled = self._dense_targets(batch, obs)
            out = self.model.critic(state_features, target_action.unsqueeze(1))
            pixel_loss = self._critic_pixel_loss(out, target_q.unsqueeze(1))  # (B, N, H, W)
            critic_dense = _masked_mean(pixel_loss, labelled.unsqueeze(1))
            per_agent = per_agent + critic_dense
            logs["critic_dense_loss"] = critic_dense.mean().item()
            with torch.no_grad():
                logs["q_error_dense"] = _masked_mean((self._critic_q(out) - target_q.unsqueeze(1)).abs(), labelled.unsqueeze(1)).mean().item()

        if has_transitions:
            if not local:
                pixels, executed, reward, attempted = self._transitions(batch, B)
            if local:  # at every cell of the outcome's disc (only the executed one without it)
                K = cells.shape[1]
                out_cells = self.model.critic_on_embedding(critic_cells.flatten(0, 1), executed.repeat_interleave(K, dim=0))
                cell_loss = self._critic_pixel_loss(out_cells, reward.repeat_interleave(K)[:, None]).reshape(B, K, N)
                critic_grasp = (cell_loss * cell_weight[..., None]).sum(dim=1) * attempted[:, None]  # (B, N)
                out_at = out_cells.reshape(B, K, *out_cells.shape[1:])[:, 0]  # (B, N, O)
            else:
                out_at = self.model.critic_at(critic_emb, pixels, executed)  # (B, N, O)
                critic_grasp = self._critic_pixel_loss(out_at, reward[:, None]) * attempted[:, None]  # (B, N)
            per_agent = per_agent + critic_grasp
            n = attempted.sum().clamp_min(1.0)
            logs["critic_grasp_loss"] = (critic_grasp.sum() / (n * N)).item()
            logs["q_grasp"] = ((self._critic_q(out_at) * attempted[:, None]).sum() / (n * N)).item()

        # Actor: maximise each agent's own Q on its own action (critic frozen for this term). On
        # dense data at every valid pixel; on grasp transitions only at the executed pixel, the
        # paper's online objective: elsewhere the critic has seen no outcome, and an actor chasing
        # its untrained slope in (alpha, beta) would tilt every pixel away from the surface normals.
        if local:
            mean, log_std = self._bounded_log_std(*self.model.actor_at(actor_at))  # (B, N, 2)
        else:
            mean, log_std = self._actor_maps(actor_emb)  # (B, N, 2, H, W)
            if online:
                mean, log_std = gather_pixels(mean, pixels), gather_pixels(log_std, pixels)  # (B, N, 2)
        if c.exploration == "sac":
            u = mean + log_std.exp() * torch.randn_like(mean)
            action = squash_tilt(u, c.max_tilt)
            gaussian = -0.5 * ((u - mean) / log_std.exp()).square() - log_std - 0.5 * math.log(2 * math.pi)
            log_pi = gaussian.sum(dim=2) - squash_tilt_log_det(u, c.max_tilt)  # (B, N[, H, W])
        else:
            action = squash_tilt(mean, c.max_tilt)
            log_pi = None
        if online:
            q_actor = (self.model.critic_q_on_embedding(critic_at.detach(), action, detach_weights=True) if local
                       else self.model.critic_q_at(critic_emb.detach(), pixels, action, detach_weights=True))
            temperature = self.log_temperature.exp().detach()[None, :]
            valid_n = attempted[:, None]  # (B, 1): one pixel per sample
        else:
            q_actor = self.model.critic_q(state_features.detach(), action, detach_weights=True)
            temperature = self.log_temperature.exp().detach()[None, :, None, None]
            valid_n = valid.unsqueeze(1)

        def reduce(per_pixel: Tensor) -> Tensor:  # -> (B, N)
            return per_pixel * valid_n if online else _masked_mean(per_pixel, valid_n)

        actor_pixel = -q_actor if log_pi is None else temperature * log_pi - q_actor
        actor_loss = reduce(actor_pixel)
        per_agent = per_agent + actor_loss
        logs["actor_loss"] = actor_loss.mean().item()
        if log_pi is not None:
            logs["entropy"] = -reduce(log_pi.detach()).mean().item()
            logs["temperature"] = self.log_temperature.exp().mean().item()
            if c.learn_temperature:
                target_entropy = -2.0 if c.target_entropy is None else c.target_entropy
                log_temperature = self.log_temperature[None, :] if online else self.log_temperature[None, :, None, None]
                temp_loss = reduce(-log_temperature * (log_pi.detach() + target_entropy))
                per_agent = per_agent + temp_loss
        if has_dense and c.bc_weight > 0:
            bc = _masked_mean((squash_tilt(mean, c.max_tilt) - target_action.unsqueeze(1)).square().sum(dim=2), labelled.unsqueeze(1))
            per_agent = per_agent + c.bc_weight * bc
            logs["bc_loss"] = bc.mean().item()

        weights = self._bootstrap_weights(batch, B, device)
        if reduction == "none":
            loss = (weights * per_agent).sum(dim=1) / N
        elif reduction == "mean":
            loss = ((weights * per_agent).sum(dim=0) / weights.sum(dim=0).clamp_min(1e-6)).sum()
        else:
            raise ValueError(f"reduction must be 'mean' or 'none', got {reduction!r}")
        logs["loss"] = loss.mean().item()
        return loss, logs

    def _critic_pixel_loss(self, out: Tensor, target: Tensor) -> Tensor:
        """Per-agent, per-pixel critic loss: out (B, N, O, ...) against target (B, 1, ...) ->
        (B, N, ...). beta-NLL (mv, `nll_beta`) or quantile Huber averaged over the K quantiles (qr)."""
        if self.config.critic == "mv":
            q, var = out[:, :, 0], self._variance(out)
            nll = 0.5 * (torch.log(var) + (target - q).square() / var)
            beta = self.config.nll_beta
            return nll if beta == 0 else nll * var.detach() ** beta
        return quantile_huber_loss(out, target, self.quantile_taus, self.config.huber_kappa)

    def _dense_crop_size(self) -> tuple[int, int] | None:
        """The (rows, cols) of the dense training crops, None for the whole map (no `dense_crop`, or
        a map not larger than it)."""
        crop = self.config.dense_crop
        if crop is None:
            return None
        if len(crop) != 2 or min(int(v) for v in crop) < 1:
            raise ValueError(f"dense_crop must be [rows, cols] of positive ints (or null), got {crop}")
        H, W = self.config.map_height, self.config.map_width
        h, w = min(int(crop[0]), H), min(int(crop[1]), W)
        return None if (h, w) == (H, W) else (h, w)

    def _cropped_dense_inputs(self, batch: dict[str, Tensor], crop: tuple[int, int]):
        """(obs, network input, batch) on one random `crop` window per sample, augmented if configured
        (`crop_dense_batch`): the maps are cut with a margin for the normals, which are then exact
        inside the window, and trimmed to it."""
        from lerobot_uncgrasp.policy.augmentation import crop_dense_batch

        obs = self._checked_maps(batch)
        m = normals_radius(self.config.normals_smoothing)
        device = obs[OBS_HEIGHT].device
        cropped = crop_dense_batch({**{k: batch[k].to(device) for k in DENSE_TARGET_KEYS}, **obs}, crop, m, self.config,
                                   augment=self.config.augmentation)
        x = self._network_input(cropped[OBS_COLOR], cropped[OBS_HEIGHT], cropped[OBS_MASK])
        h, w = crop
        obs = {k: cropped[k][..., m:m + h, m:m + w] for k in (OBS_COLOR, OBS_HEIGHT, OBS_MASK)}
        return obs, x[..., m:m + h, m:m + w], {**batch, **{k: cropped[k] for k in DENSE_TARGET_KEYS}}

    def _dense_targets(self, batch, obs) -> tuple[Tensor, Tensor, Tensor]:
        H, W = obs[OBS_MASK].shape[-2:]  # the map's size, or a training crop's
        device = obs[OBS_MASK].device
        target_q = _as_maps(batch[TARGET_Q], (H, W), TARGET_Q).to(device)
        target_action = batch[TARGET_ACTION].float().to(device)
        if target_action.ndim != 4 or tuple(target_action.shape[1:]) != (2, H, W):
            raise ValueError(f"{TARGET_ACTION} must be (B, 2, {H}, {W}), got {tuple(target_action.shape)}")
        finite = torch.isfinite(target_q) & torch.isfinite(target_action).all(dim=1)
        labelled = finite & (obs[OBS_MASK][:, 0] > 0.5)
        return (
            torch.where(finite, target_q, 0.0),
            torch.where(finite.unsqueeze(1), target_action, 0.0),
            labelled.float(),
        )

    def _transitions(self, batch, B: int) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """Executed pixels (B, 2) long, executed (alpha, beta) (B, 2), rewards (B,) and whether a
        grasp was attempted (B,) float: a "no grasp" decision (pixel (-1, -1), as select_action
        reports it) carries no outcome and is left out of the critic loss."""
        H, W = self.config.map_height, self.config.map_width
        device = self.log_temperature.device
        action, reward = batch.get(ACTION), batch.get(REWARD)
        if not isinstance(action, Tensor) or not isinstance(reward, Tensor):
            raise ValueError(f"grasp transitions need tensors {ACTION!r} (B, 5) and {REWARD!r} (B, 1) beside {GRASP_PIXEL!r}")
        if action.shape != (B, 5):
            raise ValueError(f"{ACTION} must be (B, 5) = x, y, z, alpha, beta, got {tuple(action.shape)}")
        pixels = batch[GRASP_PIXEL].reshape(B, 2).long().to(device)
        attempted = ~(pixels < 0).all(dim=1)
        p = pixels[attempted]
        if ((p[:, 0] < 0) | (p[:, 0] >= H) | (p[:, 1] < 0) | (p[:, 1] >= W)).any():
            raise ValueError(f"{GRASP_PIXEL} outside the {H}x{W} map: {pixels.tolist()}")
        executed = action[:, 3:5].float().to(device)
        reward = reward.reshape(B).float().to(device)
        ok = attempted[:, None]
        return (
            torch.where(ok, pixels, 0),
            torch.where(ok & torch.isfinite(executed), executed, 0.0),
            torch.where(attempted & torch.isfinite(reward), reward, 0.0),
            attempted.float(),
        )

    def _bootstrap_weights(self, batch, B: int, device) -> Tensor:
        N = self.config.ensemble_size
        if BOOTSTRAP_WEIGHTS in batch:
            w = batch[BOOTSTRAP_WEIGHTS].float().to(device)
            if w.shape != (B, N):
                raise ValueError(f"{BOOTSTRAP_WEIGHTS} must be (B, N) = ({B}, {N}), got {tuple(w.shape)}")
            return w
        if not self.training or self.config.bootstrap == "none":
            return torch.ones(B, N, device=device)
        if self.config.bootstrap == "poisson":
            return torch.poisson(torch.ones(B, N, device=device))
        return torch.bernoulli(torch.full((B, N), self.config.bootstrap_prob, device=device))

    # ---------------------------------------------------------------- per-agent weights (online learners)

    def agent_state_dict(self, j: int) -> dict[str, Tensor]:
        """Agent j's weights (actor, critic, temperature), each tensor without the ensemble axis:
        agent j of an N-ensemble and agent 0 of a 1-ensemble exchange these exactly."""
        self._check_agent(j)
        return {name: p.detach()[j].clone() for name, p in self.named_parameters()}

    def load_agent_state_dict(self, j: int, state: dict[str, Tensor]) -> None:
        """Overwrite agent j's weights with `state` (from `agent_state_dict` of any ensemble size)."""
        self._check_agent(j)
        params = dict(self.named_parameters())
        if set(state) != set(params):
            raise ValueError(
                f"agent state keys do not match this policy: missing {sorted(set(params) - set(state))}, "
                f"unexpected {sorted(set(state) - set(params))}"
            )
        with torch.no_grad():
            for name, p in params.items():
                value = state[name]
                if tuple(value.shape) != tuple(p.shape[1:]):
                    raise ValueError(f"agent state {name}: shape {tuple(value.shape)}, expected {tuple(p.shape[1:])}")
                p[j].copy_(value)

    def _check_agent(self, j: int) -> None:
        if not 0 <= j < self.config.ensemble_size:
            raise IndexError(f"agent index {j} outside the ensemble of {self.config.ensemble_size}")


def eroded_score(score: Tensor, valid: Tensor, radius: int) -> Tensor:
    """(B, H, W): at each pixel the lowest score in the (2 radius + 1)^2 window around it, where pixels
    outside `valid` (and outside the map) count as the sample's lowest valid score."""
    low = torch.where(valid, score, torch.full_like(score, torch.inf)).flatten(1).min(dim=1).values  # (B,)
    low = torch.where(torch.isfinite(low), low, torch.zeros_like(low))[:, None, None]
    above_low = torch.where(valid, score - low, torch.zeros_like(score))  # the border pads with 0, i.e. low
    padded = F.pad(above_low[:, None], (radius,) * 4, value=0.0)
    return low - F.max_pool2d(-padded, 2 * radius + 1, stride=1)[:, 0]


def _masked_mean(values: Tensor, mask: Tensor) -> Tensor:
    """Mean over the last two (pixel) axes where mask is 1: values (B, N, H, W), mask broadcastable -> (B, N)."""
    mask = mask.expand_as(values)
    return (values * mask).sum(dim=(-2, -1)) / mask.sum(dim=(-2, -1)).clamp_min(1.0)


def _as_maps(value: Tensor, size: tuple[int, int], key: str) -> Tensor:
    """(B, H, W) float from (B, H, W) or (B, 1, H, W)."""
    if value.ndim == 4 and value.shape[1] == 1:
        value = value[:, 0]
    if value.ndim != 3 or tuple(value.shape[1:]) != size:
        raise ValueError(f"{key} must be (B, {size[0]}, {size[1]}), got {tuple(value.shape)}")
    return value.float()
