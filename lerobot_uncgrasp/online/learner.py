"""A learner: trains one ensemble agent on its own bootstrap view of the replay.

One Ray actor per agent (`make_learner_actor`), restartable: a learner that dies is started again
by Ray and continues from the newest weights it had published (or the last checkpoint).
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np
import torch

from lerobot_uncgrasp.constants import OBS_COLOR
from lerobot_uncgrasp.online.policies import build_agent, build_ensemble, cpu_state, make_processors
from lerobot_uncgrasp.online.replay import bootstrap_weights

logger = logging.getLogger(__name__)

# Added to the run's seed for the agents' views of the pretraining frames, so that an agent's view of
# frame i is not its view of the replay's transition i.
OFFLINE_VIEW_SEED = 1_000_003


def offline_sampling_probabilities(num_frames: int, agent: int, kind: str, seed: int, prob: float = 0.5) -> np.ndarray:
    """How often agent `agent` draws each pretraining frame: its bootstrap view of them (the policy's
    `bootstrap` / `bootstrap_prob`, as the replay's transitions), normalised. Without it every agent
    is pulled to the same labels at the same rate, which shrinks the disagreement epistemic UCB
    explores (issue 11). Uniform for `none`, or if a view drew no frame at all."""
    w = bootstrap_weights(np.arange(num_frames), agent, kind, seed + OFFLINE_VIEW_SEED, prob)
    return w / w.sum() if w.sum() > 0 else np.full(num_frames, 1.0 / num_frames)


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
    ):
        import ray

        torch.set_num_threads(torch_threads)
        self.agent, self.replay, self.params = agent, replay, params
        self.batch_size, self.sync_every, self.checkpoint_every = batch_size, sync_every, checkpoint_every
        self.device = device
        self.restarted = False
        ensemble = build_ensemble(policy_cfg, init_path, device="cpu")
        self.policy = build_agent(policy_cfg, ensemble, agent, device=device)
        del ensemble
        self.preprocessor, _ = make_processors(self.policy.config, init_path)
        self.optimizer = self.policy.config.get_optimizer_preset().build(self.policy.get_optim_params())
        self.grad_clip = float(getattr(self.policy.config, "grad_clip_norm", 0.0) or 0.0)
        self.step = int(start_step)
        latest = ray.get(params.latest.remote(agent)) if params is not None else None  # None: in process
        if latest is not None and latest[0] > self.step:
            # Ray restarted this learner mid-run: continue from the weights it last published.
            self.step = latest[0]
            self.policy.load_agent_state_dict(0, latest[1])
            self.restarted = True
            logger.warning("Learner %d restarted at step %d (fresh optimizer state)", agent, self.step)
        elif optimizer_state_path is not None and Path(optimizer_state_path).is_dir():
            from lerobot.optim.optimizers import load_optimizer_state

            self.optimizer = load_optimizer_state(self.optimizer, Path(optimizer_state_path))
        self.offline: dict[str, torch.Tensor] | None = None
        self.offline_fraction = offline_fraction
        self.offline_p: np.ndarray | None = None
        if offline_dataset and offline_fraction > 0:
            self.offline = load_offline_frames(offline_dataset.get("repo_id") or "local/offline", offline_dataset.get("root"))
            self.offline_p = offline_sampling_probabilities(len(self.offline[OBS_COLOR]), agent, policy_cfg.bootstrap, seed,
                                                            policy_cfg.bootstrap_prob)
        self.rng = np.random.default_rng([seed, agent, self.step])
        self.wait_s = 0.0
        self.train_s = 0.0  # data_s + model_s: everything after the replay handed out a batch
        self.data_s = 0.0  # that batch to tensors on the device, through the preprocessor
        self.model_s = 0.0  # forward, backward, clipping, optimizer step
        self.last_info: dict = {}

    def _transition_batch(self, batch: dict) -> dict:
        return replay_batch_to_tensors(batch)

    def offline_batch(self) -> dict:
        """A batch of pretraining frames from this agent's bootstrap view of them (`offline_p`)."""
        idx = torch.from_numpy(self.rng.choice(len(self.offline[OBS_COLOR]), size=self.batch_size, replace=True,
                                               p=self.offline_p))
        return {k: v[idx] for k, v in self.offline.items()}

    def train_step(self, batch: dict) -> dict:
        t0 = time.perf_counter()
        self.policy.train()
        batch = self.preprocessor(batch)
        batch = {k: v.to(self.device, non_blocking=True) if isinstance(v, torch.Tensor) else v for k, v in batch.items()}
        t1 = time.perf_counter()
        self.data_s += t1 - t0
        loss, info = self.policy.forward(batch)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if self.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(self.policy.parameters(), self.grad_clip)
        self.optimizer.step()
        self.model_s += time.perf_counter() - t1
        info = {k: float(v) for k, v in (info or {}).items() if isinstance(v, (int, float)) or (isinstance(v, torch.Tensor) and v.numel() == 1)}
        info["loss"] = float(loss.detach())
        return info

    def run(self, target_steps: int) -> dict:
        """Train until `target_steps`, keeping the replay's ratio of steps per grasp."""
        import ray

        while self.step < target_steps:
            use_offline = self.offline is not None and self.rng.random() < self.offline_fraction
            t0 = time.perf_counter()
            batch, grasps = ray.get(self.replay.sample.remote(self.agent, self.batch_size, self.step))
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
                self.params.push.remote(self.agent, self.step, cpu_state(self.policy.agent_state_dict(0)), self.last_info)
            if self.step % self.checkpoint_every == 0 or self.step == target_steps:
                ray.get(
                    self.params.deposit_snapshot.remote(
                        self.agent, self.step, cpu_state(self.policy.agent_state_dict(0)), self.optimizer.state_dict()
                    )
                )
        self.replay.report_learner_step.remote(self.agent, self.step)
        return {"agent": self.agent, "step": self.step, "wait_s": self.wait_s, "train_s": self.train_s,
                "data_s": self.data_s, "model_s": self.model_s, **self.last_info}

    def get_step(self) -> int:
        return self.step


def load_offline_frames(repo_id: str, root: str | None) -> dict[str, torch.Tensor]:
    """Every frame of a pretraining dataset as stacked tensors (the maps and dense targets), decoded
    once: a learner samples them thousands of times (300 scenes at 48 x 64 are about 30 MB)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_uncgrasp.constants import OBS_HEIGHT, OBS_MASK, TARGET_ACTION, TARGET_MASK, TARGET_Q, VIDEO_BACKEND

    dataset = LeRobotDataset(repo_id, root=root, video_backend=VIDEO_BACKEND)
    keys = (OBS_COLOR, OBS_HEIGHT, OBS_MASK, TARGET_Q, TARGET_ACTION, TARGET_MASK)
    missing = [k for k in keys if k not in dataset.features]
    if missing:
        raise ValueError(f"{root or repo_id} is not an uncgrasp pretraining dataset: it lacks {missing}")
    frames = [dataset[i] for i in range(len(dataset))]
    return {k: torch.stack([f[k] for f in frames]) for k in keys}


def make_learner_actor(num_gpus: float = 0.0, num_cpus: float = 0.5, name: str | None = None,
                       resources: dict | None = None, **kwargs):
    """A restartable Ray actor; `name` lets an operator (or a test) find it with `ray.get_actor`."""
    import ray

    return (
        ray.remote(max_restarts=-1, max_task_retries=0)(Learner)
        .options(num_gpus=num_gpus, num_cpus=num_cpus, name=name, resources=resources or None)
        .remote(**kwargs)
    )
