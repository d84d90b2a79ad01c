"""The online run's configuration: a draccus dataclass like LeRobot's TrainPipelineConfig.

`uncgrasp-online --config_path=configs/online_ucb_epistemic_cosine.json --output_dir=...`
or flags: `--policy.path=<offline checkpoint> --policy.exploration=ucb --policy.uncertainty=epistemic
--policy.ucb_schedule=cosine --env.type=uncgrasp_bin --env.task=hard --online_steps=3000`.

How the actors explore is the policy's (`--policy.exploration/uncertainty/ucb_ratio/ucb_schedule`,
`UncGraspConfig`), and so is the learners' bootstrap (`--policy.bootstrap/bootstrap_prob`); this
config names only what belongs to the run: whether it learns and explores, its length, pace and engine.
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
from lerobot_uncgrasp.registry import register_all

register_all()  # the "uncgrasp" policy and the "uncgrasp_bin" env must be known before parsing

logger = logging.getLogger(__name__)


@dataclass
class OnlineConfig:
    # The policy to start from: `--policy.path=<offline checkpoint>/pretrained_model`, or
    # `--policy.type=uncgrasp` for a fresh one (a smoke test, not the paper). Its exploration
    # fields say how the actors explore; a cosine delta decays over `policy.ucb_schedule_steps`.
    policy: PreTrainedConfig | None = None
    env: EnvConfig | None = None
    output_dir: Path | None = None

    # `learn=false`: no learners, the actors only collect `collect_grasps` grasps with the policy as
    # it is; with `explore=false` as well that is the offline baseline (greedy, never updated).
    learn: bool = True
    # `explore=false`: the actors act greedily (argmax Q with the mean action) instead of exploring
    # the way the policy's `exploration` says.
    explore: bool = True
    collect_grasps: int = 100

    # Learning: `online_steps` training steps per agent, at
    # `train_ratio` steps per collected grasp; the grasp budget follows (3000 / 6 = 500 grasps).
    online_steps: int = 3000
    train_ratio: float = 6.0
    batch_size: int = 12
    # One learner process for the whole ensemble (the vectorised model, each agent's bootstrap view as
    # per-sample weights). false: one learner process per agent, each sampling its own view (the paper's
    # layout; with a GPU per agent on a cluster). On 2 cores the ensemble learner runs 1.42x the grasps per
    # minute and learns alike (docs/results/online_learning).
    ensemble_learner: bool = True
    # Learners push weights to the parameter buffer every `sync_every` updates; actors pull them.
    sync_every: int = 10
    checkpoint_every: int = 500
    # How many grasps the actors may run ahead of the learners before they are throttled.
    max_lead_grasps: int = 2
    # Mix offline data (dense targets from the pretraining dataset) into learner steps.
    offline_dataset_repo_id: str | None = None
    offline_dataset_root: str | None = None
    offline_fraction: float = 0.0

    # Acting: one actor per cell or twin.
    num_actors: int = 1
    scene_seed: int = 10_000  # first training scene; evaluation scenes use other seeds
    max_grasp_retries: int = 0

    # Engine: a local Ray instance (started here) unless `ray_address` names a cluster.
    ray_address: str | None = None
    num_cpus: int = 2
    learner_device: str = "auto"  # auto: a GPU per learner where the cluster has them, else cpu
    torch_threads: int = 1  # per Ray process; keep (processes x threads) <= cores
    # Threads of each learner process (default: torch_threads). The one ensemble learner may take the
    # cores that N per-agent learners would, while the actor mostly waits for it.
    learner_threads: int | None = None
    # The learners' forward pass: "no" (float32) or "bf16" (autocast; weights, gradients and Adam stay
    # float32), the values of lerobot-train's --accelerator.mixed_precision. On a CPU with AMX the
    # ensemble's learner step costs about 0.7x (docs/results/speed/report.md); without it bf16 may be slower.
    mixed_precision: str = "no"
    # Extra Ray resources the learners / actors require, to pin them to nodes of a cluster
    # (e.g. {"learner_node": 0.01} with a node started with --resources='{"learner_node": 1}').
    learner_resources: dict[str, float] = field(default_factory=dict)
    actor_resources: dict[str, float] = field(default_factory=dict)

    seed: int = 0
    log_every_s: float = 2.0
    tensorboard: bool = False  # needs the `tensorboard` package
    progress: bool = True
    # Live view in Rerun (`lerobot_uncgrasp.viz.live_view`), logged by each actor: per grasp the maps, the
    # reward and uncertainty maps, the chosen grasp and the success rate. `display_path=<x>.rrd` saves a
    # recording (one file per actor when there are several), `display_ip` + `display_port` stream to a
    # viewer there; neither: a spawned viewer, or where there is no screen `<output_dir>/live.rrd`.
    display_data: bool = False
    display_path: str | None = None
    display_ip: str | None = None
    display_port: int | None = None

    def __post_init__(self):
        policy_path = parser.get_path_arg("policy")
        if policy_path:
            if self.policy is not None:
                # draccus built a policy from the config file's `policy` section (it has no `path`),
                # and the checkpoint at --policy.path would silently replace it.
                raise ValueError(
                    f"--policy.path={policy_path} and a config file whose `policy` section has no `path`: put the "
                    "path into that section (`\"policy\": {\"path\": ..., \"ucb_schedule\": ...}`) or drop the section"
                )
            self.policy = policy_config_from_path(policy_path)
        if self.output_dir is not None:
            self.output_dir = Path(self.output_dir)

    @classmethod
    def __get_path_fields__(cls) -> list[str]:
        return ["policy"]

    def validate(self) -> None:
        if self.policy is None:
            raise ValueError("No policy: give --policy.path=<offline checkpoint> (or --policy.type=uncgrasp)")
        if self.policy.type != "uncgrasp":
            raise ValueError(f"uncgrasp-online trains the uncgrasp policy, got policy type {self.policy.type!r}")
        if self.env is None:
            raise ValueError("No env: give --env.type=uncgrasp_bin --env.task=hard (or a config with an env)")
        if self.output_dir is None:
            raise ValueError("Give --output_dir: checkpoints, the replay and logs go there, and a rerun resumes from it")
        env_maps = (getattr(self.env, "map_height", None), getattr(self.env, "map_width", None))
        policy_maps = (self.policy.map_height, self.policy.map_width)
        if env_maps[0] is not None and env_maps != policy_maps:
            raise ValueError(
                f"The env serves {env_maps[0]}x{env_maps[1]} maps, the policy reads {policy_maps[0]}x{policy_maps[1]}: "
                f"give --env.map_height={policy_maps[0]} --env.map_width={policy_maps[1]}"
            )
        from lerobot_uncgrasp.online.learner import checked_mixed_precision  # torch and the policy: not for --help

        checked_mixed_precision(self.mixed_precision)  # here, before Ray starts, not inside the learner's actor
        if self.learner_threads is not None and self.learner_threads < 1:
            raise ValueError(f"learner_threads must be at least 1 (or unset), got {self.learner_threads}")
        for name in ("online_steps", "batch_size", "sync_every", "checkpoint_every", "num_actors", "num_cpus",
                     "collect_grasps"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be at least 1, got {getattr(self, name)}")
        if not self.train_ratio > 0:
            raise ValueError(f"train_ratio must be positive, got {self.train_ratio}")
        if not 0.0 <= self.offline_fraction < 1.0:
            raise ValueError(f"offline_fraction must be in [0, 1), got {self.offline_fraction}")
        if self.offline_fraction > 0 and not (self.offline_dataset_repo_id or self.offline_dataset_root):
            raise ValueError("offline_fraction > 0 needs offline_dataset_repo_id or offline_dataset_root")
        if self.display_data:
            from lerobot_uncgrasp.viz.live_view import check_display_args

            check_display_args(self.display_path, self.display_ip, self.display_port)
        if self.learn and self.policy.ucb_schedule == "cosine" and self.policy.ucb_schedule_steps != self.online_steps:
            logger.warning(
                "delta decays over policy.ucb_schedule_steps=%d learner steps, the run has online_steps=%d; "
                "give --policy.ucb_schedule_steps=%d to decay it over the run",
                self.policy.ucb_schedule_steps, self.online_steps, self.online_steps,
            )

    @property
    def strategy_name(self) -> str:
        """How the actors choose grasps (`ucb/epistemic/cosine`, `sac`, `greedy`), for logs and episodes."""
        return self.policy.exploration_name(self.explore)

    @property
    def max_grasps(self) -> int:
        """The grasp budget: enough grasps for `online_steps` at `train_ratio`."""
        if not self.learn:
            return self.collect_grasps
        return math.ceil(self.online_steps / self.train_ratio)
