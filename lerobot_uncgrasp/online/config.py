"""The online run's configuration: a draccus dataclass like LeRobot's TrainPipelineConfig.

`uncgrasp-online --config_path=configs/online_mv_ucb_epistemic_cosine.json --output_dir=...`
or flags: `--policy.path=<offline checkpoint> --env.type=uncgrasp_bin --env.task=hard
--strategy=ucb --uncertainty=epistemic --ucb_schedule=cosine --online_steps=3000`.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from pathlib import Path

from lerobot.configs import parser
from lerobot.configs.policies import PreTrainedConfig
from lerobot.envs.configs import EnvConfig

from lerobot_uncgrasp.cli import policy_config_from_path
from lerobot_uncgrasp.exploration import ExplorationSettings
from lerobot_uncgrasp.registry import register_all

register_all()  # the "uncgrasp" policy and the "uncgrasp_bin" env must be known before parsing

logger = logging.getLogger(__name__)


@dataclass
class OnlineConfig(ExplorationSettings):
    # The policy to start from: `--policy.path=<offline checkpoint>/pretrained_model`, or
    # `--policy.type=uncgrasp` for a fresh one (a smoke test, not the paper).
    policy: PreTrainedConfig | None = None
    env: EnvConfig | None = None
    output_dir: Path | None = None

    # Exploration: --strategy, --uncertainty, --ucb_schedule, --ucb_ratio (ExplorationSettings);
    # a cosine delta decays over `online_steps`.

    # Learning: `online_steps` training steps per learner (one learner per ensemble agent), at
    # `train_ratio` steps per collected grasp; the grasp budget follows (3000 / 6 = 500 grasps).
    online_steps: int = 3000
    train_ratio: float = 6.0
    batch_size: int = 12
    # Learners push weights to the parameter buffer every `sync_every` updates; actors pull them.
    sync_every: int = 10
    checkpoint_every: int = 500
    # How many grasps the actors may run ahead of the learners before they are throttled.
    max_lead_grasps: int = 2
    # Bootstrap of each learner's view of the replay: `poisson` (Poisson(1) weights per
    # transition), `bernoulli` (each transition kept with p=0.5) or `none` (plain uniform).
    bootstrap: str = "poisson"
    # Mix offline data (dense targets from the pretraining dataset) into learner steps.
    offline_dataset_repo_id: str | None = None
    offline_dataset_root: str | None = None
    offline_fraction: float = 0.0
    # For strategy `offline` (no learners): how many grasps to collect.
    offline_grasps: int = 100

    # Acting: one actor per cell or twin.
    num_actors: int = 1
    scene_seed: int = 10_000  # first training scene; evaluation scenes use other seeds
    max_grasp_retries: int = 0

    # Engine: a local Ray instance (started here) unless `ray_address` names a cluster.
    ray_address: str | None = None
    num_cpus: int = 2
    learner_device: str = "auto"  # auto: a GPU per learner where the cluster has them, else cpu
    torch_threads: int = 1  # per Ray process; keep (processes x threads) <= cores
    # Extra Ray resources the learners / actors require, to pin them to nodes of a cluster
    # (e.g. {"learner_node": 0.01} with a node started with --resources='{"learner_node": 1}').
    learner_resources: dict[str, float] = field(default_factory=dict)
    actor_resources: dict[str, float] = field(default_factory=dict)

    seed: int = 0
    log_every_s: float = 2.0
    tensorboard: bool = False  # needs the `tensorboard` package
    progress: bool = True

    def __post_init__(self):
        policy_path = parser.get_path_arg("policy")
        if policy_path:
            self.policy = policy_config_from_path(policy_path)
        if self.output_dir is not None:
            self.output_dir = Path(self.output_dir)

    @classmethod
    def __get_path_fields__(cls) -> list[str]:
        return ["policy"]

    def validate(self) -> None:
        if self.policy is None:
            raise ValueError("No policy: give --policy.path=<offline checkpoint> (or --policy.type=uncgrasp)")
        if self.env is None:
            raise ValueError("No env: give --env.type=uncgrasp_bin --env.task=hard (or a config with an env)")
        if self.output_dir is None:
            raise ValueError("Give --output_dir: checkpoints, the replay and logs go there, and a rerun resumes from it")
        self.validate_exploration()
        if self.bootstrap not in ("poisson", "bernoulli", "none"):
            raise ValueError(f"bootstrap must be poisson, bernoulli or none, got {self.bootstrap!r}")
        for name in ("online_steps", "batch_size", "sync_every", "checkpoint_every", "num_actors", "num_cpus"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be at least 1, got {getattr(self, name)}")
        if not self.train_ratio > 0:
            raise ValueError(f"train_ratio must be positive, got {self.train_ratio}")
        if not 0.0 <= self.offline_fraction < 1.0:
            raise ValueError(f"offline_fraction must be in [0, 1), got {self.offline_fraction}")
        if self.offline_fraction > 0 and not (self.offline_dataset_repo_id or self.offline_dataset_root):
            raise ValueError("offline_fraction > 0 needs offline_dataset_repo_id or offline_dataset_root")
        if self.policy.type != "uncgrasp":
            raise ValueError(f"uncgrasp-online trains the uncgrasp policy, got policy type {self.policy.type!r}")

    @property
    def learns(self) -> bool:
        return self.strategy != "offline"

    @property
    def max_grasps(self) -> int:
        """The grasp budget: enough grasps for `online_steps` at `train_ratio`."""
        if not self.learns:
            return self.offline_grasps
        return math.ceil(self.online_steps / self.train_ratio)
