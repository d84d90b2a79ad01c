"""A learner: trains one ensemble agent on its own bootstrap view of the replay, or all N at once.

One Ray actor per agent (`make_learner_actor`), or with `ensemble=True` one actor for the whole
ensemble: one vectorised model, one batch per step, each agent's bootstrap view as per-sample weights
(B, N) instead of its own draw; one process on the machine instead of N. Restartable: a learner that
dies is started again by Ray and continues from the newest weights it had published (or the last
checkpoint). Checkpoints hold one optimizer state per agent in either mode, so a run may resume in
the other.
"""

from __future__ import annotations

import logging
import time
from contextlib import nullcontext
from pathlib import Path

import numpy as np
import torch
from lerobot.utils.device_utils import get_autocast_context

from lerobot_uncgrasp.constants import OBS_COLOR
from lerobot_uncgrasp.online.policies import build_agent, build_ensemble, cpu_state, make_processors
from lerobot_uncgrasp.online.replay import bootstrap_weights
from lerobot_uncgrasp.policy.processor_uncgrasp import BOOTSTRAP_WEIGHTS

logger = logging.getLogger(__name__)

# Added to the run's seed for the agents' views of the pretraining frames, so that an agent's view of
# frame i is not its view of the replay's transition i.
OFFLINE_VIEW_SEED = 1_000_003
MIXED_PRECISIONS = ("no", "bf16")


def checked_mixed_precision(value: str) -> str:
    """`value` if it names a learner precision (MIXED_PRECISIONS), else a ValueError that lists them."""
    if value not in MIXED_PRECISIONS:
        raise ValueError(f"mixed_precision must be one of {MIXED_PRECISIONS}, got {value!r}")
    return value


def offline_sampling_probabilities(num_frames: int, agent: int, kind: str, seed: int, prob: float = 0.5) -> np.ndarray:
    """How often agent `agent` draws each pretraining frame: its bootstrap view of them (the policy's
    `bootstrap` / `bootstrap_prob`, as the replay's transitions), normalised. Without it every agent
    is pulled to the same labels at the same rate, which shrinks the disagreement epistemic UCB
    explores (issue 11). Uniform for `none`, or if a view drew no frame at all."""
    w = offline_view_weights(num_frames, agent, kind, seed, prob)
    return w / w.sum() if w.sum() > 0 else np.full(num_frames, 1.0 / num_frames)


def offline_view_weights(num_frames: int, agent: int, kind: str, seed: int, prob: float = 0.5) -> np.ndarray:
    """Agent `agent`'s bootstrap weight of each pretraining frame (num_frames,): what a one-agent
    learner samples by (`offline_sampling_probabilities`) and the ensemble learner weights by."""
    return bootstrap_weights(np.arange(num_frames), agent, kind, seed + OFFLINE_VIEW_SEED, prob)


def split_optimizer_state(state: dict, num_agents: int) -> list[dict]:
    """The ensemble optimizer's `state_dict()` as one state per agent, each shaped like a one-agent
    learner's (every parameter carries the ensemble axis first, and Adam's moments are elementwise, so
    agent j's share is index j of each moment; its shared step count goes to every agent)."""
    out = []
    for j in range(num_agents):
        per_param = {k: {name: (v[j:j + 1].clone() if isinstance(v, torch.Tensor) and v.ndim > 0 else v)
                         for name, v in st.items()} for k, st in state["state"].items()}
        out.append({"state": per_param, "param_groups": state["param_groups"]})
    return out


def merge_optimizer_states(states: list[dict]) -> dict:
    """The inverse of `split_optimizer_state`: one-agent learners' states stacked into the ensemble's."""
    merged = {}
    for k, first in states[0]["state"].items():
        merged[k] = {name: (torch.cat([s["state"][k][name] for s in states]) if isinstance(v, torch.Tensor) and v.ndim > 0
                            else v) for name, v in first.items()}
    return {"state": merged, "param_groups": states[0]["param_groups"]}


def clip_grad_norm_per_agent(parameters, max_norm: float, num_agents: int) -> torch.Tensor:
    """`clip_grad_norm_` for each agent of a vectorised ensemble on its own (every parameter carries
    the ensemble axis first): clipping the joint norm would let one agent's large gradient shrink the
    others' steps, which N separate learners never do. Returns the agents' norms (N,)."""
    grads = [p.grad for p in parameters if p.grad is not None]
    if not grads:
        return torch.zeros(num_agents)
    norms = torch.stack([g.reshape(num_agents, -1).square().sum(dim=1) for g in grads]).sum(dim=0).sqrt()
    scale = (max_norm / (norms + 1e-6)).clamp(max=1.0)
    for g in grads:
        g.mul_(scale.reshape(-1, *([1] * (g.ndim - 1))))
    return norms


def build_optimizer(policy) -> torch.optim.Optimizer:
    """The policy's optimizer preset over its parameter groups, as lerobot-train builds it."""
    return policy.config.get_optimizer_preset().build(policy.get_optim_params())


def replay_batch_to_tensors(batch: dict) -> dict:
    """A `Replay.sample` batch as tensors for the preprocessor. The maps are already in the policy's
    layout; color stays uint8 (the preprocessor scales it, `color_to_unit`). Copies: Ray hands out
    read-only arrays."""
    return {k: torch.from_numpy(np.array(v)) for k, v in batch.items()}


class Learner:
    def __init__(
        self,
        agent: int,
        policy_cfg,
        init_path: str | None,
        replay,
        params,
        batch_size: int = 12,
        sync_every: int = 10,
        checkpoint_every: int = 500,
        start_step: int = 0,
        optimizer_state_path: str | None = None,
        offline_dataset: dict | None = None,
        offline_fraction: float = 0.0,
        device: str = "cpu",
        torch_threads: int = 1,
        seed: int = 0,
        ensemble: bool = False,
        mixed_precision: str = "no",
    ):
        """One agent (`agent`), or with `ensemble` every agent (`agent` is then ignored, and
        `optimizer_state_path` is the folder holding `learner_<j>` for each)."""
        import ray

        torch.set_num_threads(torch_threads)
        self.replay, self.params = replay, params
        self.ensemble = bool(ensemble)
        self.agents = list(range(policy_cfg.ensemble_size)) if self.ensemble else [int(agent)]
        self.agent = -1 if self.ensemble else int(agent)
        self.batch_size, self.sync_every, self.checkpoint_every = batch_size, sync_every, checkpoint_every
        self.device = device
        self.mixed_precision = checked_mixed_precision(mixed_precision)
        self.restarted = False
        full = build_ensemble(policy_cfg, init_path, device="cpu")
        self.policy = full.to(device) if self.ensemble else build_agent(policy_cfg, full, agent, device=device)
        if not self.ensemble:
            del full
        self.preprocessor, _ = make_processors(self.policy.config, init_path)
        self.optimizer = build_optimizer(self.policy)
        self.grad_clip = float(getattr(self.policy.config, "grad_clip_norm", 0.0) or 0.0)
        self.step = int(start_step)
        latest = [ray.get(params.latest.remote(j)) for j in self.agents] if params is not None else [None]  # None: in process
        if all(entry is not None and entry[0] > self.step for entry in latest):
            # Ray restarted this learner mid-run: continue from the weights it last published.
            self.step = min(entry[0] for entry in latest)
            for i, (_, state) in enumerate(latest):
                self.policy.load_agent_state_dict(self.agents[i] if self.ensemble else 0, state)
            self.restarted = True
            logger.warning("Learner %s restarted at step %d (fresh optimizer state)", self._name, self.step)
            if self.step % self.checkpoint_every == 0:
                # Killed between publishing a checkpoint step's weights and depositing its snapshot, it would never
                # deposit that step again: deposit it now, or the run loses that checkpoint. (A step already
                # written gets an incomplete second entry, which the driver never takes.)
                self._deposit_snapshot()
        elif optimizer_state_path is not None and Path(optimizer_state_path).is_dir():
            self._load_optimizer(Path(optimizer_state_path))
        self.offline: dict[str, torch.Tensor] | None = None
        self.offline_fraction = offline_fraction
        self.offline_p: np.ndarray | None = None
        self.offline_w: torch.Tensor | None = None  # (frames, N): the ensemble learner's per-agent weights
        if offline_dataset and offline_fraction > 0:
            self.offline = load_offline_frames(offline_dataset.get("repo_id") or "local/offline", offline_dataset.get("root"))
            n = len(self.offline[OBS_COLOR])
            if self.ensemble:
                self.offline_w = torch.from_numpy(np.stack(
                    [offline_view_weights(n, j, policy_cfg.bootstrap, seed, policy_cfg.bootstrap_prob) for j in self.agents],
                    axis=1)).float()
            else:
                self.offline_p = offline_sampling_probabilities(n, agent, policy_cfg.bootstrap, seed, policy_cfg.bootstrap_prob)
        self.rng = np.random.default_rng([seed, len(self.agents) if self.ensemble else agent, self.step] + ([7] if self.ensemble else []))
        self.wait_s = 0.0
        self.train_s = 0.0  # data_s + model_s: everything after the replay handed out a batch
        self.data_s = 0.0  # that batch to tensors on the device, through the preprocessor
        self.model_s = 0.0  # forward, backward, clipping, optimizer step
        self.last_info: dict = {}

    @property
    def _name(self) -> str:
        return "of the ensemble" if self.ensemble else str(self.agent)

    def _load_optimizer(self, path: Path) -> None:
        """A one-agent learner reads `path` itself; the ensemble reads `path/../learner_<j>` for each agent
        through one-agent optimizers (LeRobot's `load_optimizer_state`) and stacks them."""
        from lerobot.optim.optimizers import load_optimizer_state

        if not self.ensemble:
            self.optimizer = load_optimizer_state(self.optimizer, path)
            return
        states = []
        for j in self.agents:
            opt = build_optimizer(build_agent(self.policy.config, self.policy, j))
            states.append(load_optimizer_state(opt, path / f"learner_{j}").state_dict())
        self.optimizer.load_state_dict(merge_optimizer_states(states))

    def optimizer_states(self) -> list[dict]:
        """Each agent's optimizer state, shaped as a one-agent learner's (what checkpoints hold)."""
        state = self.optimizer.state_dict()
        return split_optimizer_state(state, len(self.agents)) if self.ensemble else [state]

    def _transition_batch(self, batch: dict) -> dict:
        return replay_batch_to_tensors(batch)

    def offline_batch(self) -> dict:
        """A batch of pretraining frames: from this agent's bootstrap view of them (`offline_p`), or for
        the ensemble drawn uniformly with each agent's view as weights (BOOTSTRAP_WEIGHTS (B, N))."""
        n = len(self.offline[OBS_COLOR])
        idx = torch.from_numpy(self.rng.choice(n, size=self.batch_size, replace=True, p=self.offline_p))
        batch = {k: v[idx] for k, v in self.offline.items()}
        if self.offline_w is not None:
            batch[BOOTSTRAP_WEIGHTS] = self.offline_w[idx]
        return batch

    def autocast(self):
        """The forward pass's precision: bf16 autocast under `mixed_precision="bf16"` (weights, gradients and
        the optimizer stay float32), as lerobot-train's `--accelerator.mixed_precision=bf16` runs it."""
        if self.mixed_precision == "bf16":
            return get_autocast_context(torch.device(self.device).type, torch.bfloat16)
        return nullcontext()

    def train_step(self, batch: dict) -> dict:
        t0 = time.perf_counter()
        self.policy.train()
        weights = batch.pop(BOOTSTRAP_WEIGHTS, None)  # not a feature: around the preprocessor
        batch = self.preprocessor(batch)
        if weights is not None:
            batch[BOOTSTRAP_WEIGHTS] = weights
        batch = {k: v.to(self.device, non_blocking=True) if isinstance(v, torch.Tensor) else v for k, v in batch.items()}
        t1 = time.perf_counter()
        self.data_s += t1 - t0
        with self.autocast():
            loss, info = self.policy.forward(batch)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if self.grad_clip > 0:
            if self.ensemble:
                clip_grad_norm_per_agent(self.policy.parameters(), self.grad_clip, len(self.agents))
            else:
                torch.nn.utils.clip_grad_norm_(self.policy.parameters(), self.grad_clip)
        self.optimizer.step()
        self.model_s += time.perf_counter() - t1
        info = {k: float(v) for k, v in (info or {}).items() if isinstance(v, (int, float)) or (isinstance(v, torch.Tensor) and v.numel() == 1)}
        info["loss"] = float(loss.detach())
        return info

    def _sample(self):
        import ray

        if self.ensemble:
            return ray.get(self.replay.sample_ensemble.remote(self.batch_size, self.step))
        return ray.get(self.replay.sample.remote(self.agent, self.batch_size, self.step))

    def _agent_state(self, i: int) -> dict:
        return cpu_state(self.policy.agent_state_dict(self.agents[i] if self.ensemble else 0))

    def _deposit_snapshot(self) -> None:
        """Every agent's weights and optimizer state at this step, for the driver's checkpoint."""
        import ray

        optimizer_states = self.optimizer_states()
        ray.get([self.params.deposit_snapshot.remote(j, self.step, self._agent_state(i), optimizer_states[i])
                 for i, j in enumerate(self.agents)])

    def run(self, target_steps: int) -> dict:
        """Train until `target_steps`, keeping the replay's ratio of steps per grasp."""
        while self.step < target_steps:
            use_offline = self.offline is not None and self.rng.random() < self.offline_fraction
            t0 = time.perf_counter()
            batch, grasps = self._sample()
            if batch is None:  # ahead of the ratio (or nothing collected yet): wait for grasps
                time.sleep(0.02)
                self.wait_s += time.perf_counter() - t0
                continue
            t1 = time.perf_counter()
            batch = self.offline_batch() if use_offline else self._transition_batch(batch)
            self.data_s += time.perf_counter() - t1
            self.last_info = self.train_step(batch)
            self.train_s += time.perf_counter() - t1
            self.step += 1
            self.last_info.update(step=self.step, wait_s=self.wait_s, train_s=self.train_s, data_s=self.data_s,
                                  model_s=self.model_s)
            if self.step % self.sync_every == 0 or self.step == target_steps:
                for i, j in enumerate(self.agents):
                    self.params.push.remote(j, self.step, self._agent_state(i), self.last_info)
            if self.step % self.checkpoint_every == 0 or self.step == target_steps:
                self._deposit_snapshot()
        for j in self.agents:
            self.replay.report_learner_step.remote(j, self.step)
        return {"agent": self.agent, "step": self.step, "wait_s": self.wait_s, "train_s": self.train_s,
                "data_s": self.data_s, "model_s": self.model_s, **self.last_info}

    def get_step(self) -> int:
        return self.step


def load_offline_frames(repo_id: str, root: str | None) -> dict[str, torch.Tensor]:
    """Every frame of a pretraining dataset as stacked tensors (the maps and dense targets), decoded
    once: a learner samples them thousands of times (300 scenes at 48 x 64 are about 30 MB)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_uncgrasp.constants import PRETRAINING_FRAME_KEYS, VIDEO_BACKEND

    dataset = LeRobotDataset(repo_id, root=root, video_backend=VIDEO_BACKEND)
    missing = [k for k in PRETRAINING_FRAME_KEYS if k not in dataset.features]
    if missing:
        raise ValueError(f"{root or repo_id} is not an uncgrasp pretraining dataset: it lacks {missing}")
    frames = [dataset[i] for i in range(len(dataset))]
    return {k: torch.stack([f[k] for f in frames]) for k in PRETRAINING_FRAME_KEYS}


def make_learner_actor(num_gpus: float = 0.0, num_cpus: float = 0.5, name: str | None = None,
                       resources: dict | None = None, **kwargs):
    """A restartable Ray actor; `name` lets an operator (or a test) find it with `ray.get_actor`."""
    import ray

    return (
        ray.remote(max_restarts=-1, max_task_retries=0)(Learner)
        .options(num_gpus=num_gpus, num_cpus=num_cpus, name=name, resources=resources or None)
        .remote(**kwargs)
    )
