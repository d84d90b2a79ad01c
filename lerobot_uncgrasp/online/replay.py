"""The shared replay: every grasp attempt, in memory for sampling and on disk for safety.

Persistence is one grasp-episode LeRobotDataset per actor (`<root>/actor_<k>`, written through
`GraspEpisodeWriter`, so a killed process loses at most the attempt in flight); the in-memory copy
is rebuilt from those datasets and their journals when the replay (re)starts.

The replay is also where the pace is kept, since both sides talk to it: a learner may take a step
while its step count is below `train_ratio` x grasps, and actors may act while the grasps are at
most `max_lead_grasps` ahead of what the slowest learner has consumed.
"""

from __future__ import annotations

import json
import logging
import time
from collections import deque
from pathlib import Path

import numpy as np

from lerobot_uncgrasp.constants import ACTION, GRASP_PIXEL, OBS_COLOR, OBS_HEIGHT, OBS_MASK, REWARD
from lerobot_uncgrasp.datasets.episodes import GraspAttempt, GraspEpisodeWriter, read_attempts
from lerobot_uncgrasp.policy.processor_uncgrasp import BOOTSTRAP_WEIGHTS
from lerobot_uncgrasp.policy.uncertainty import summarize_diagnostics

RECENT = 50  # attempts behind the "recent" success rate and diagnostics

logger = logging.getLogger(__name__)


def bootstrap_weights(indices: np.ndarray, agent: int, kind: str, seed: int, prob: float = 0.5) -> np.ndarray:
    """Per-transition weights of one agent's bootstrap view, as the policy's `bootstrap` and
    `bootstrap_prob` say: Poisson(1), or a transition kept with probability `prob` (weight 1/prob,
    so the mean weight is 1), or 1. Deterministic in (seed, agent, index), so a restarted learner
    or replay sees the same view."""
    if kind == "none":
        return np.ones(len(indices))
    if kind not in ("poisson", "bernoulli"):
        raise ValueError(f"bootstrap must be poisson, bernoulli or none, got {kind!r}")
    if not 0 < prob <= 1:
        raise ValueError(f"bootstrap_prob must be in (0, 1], got {prob}")
    out = np.empty(len(indices))
    for n, i in enumerate(indices):
        rng = np.random.default_rng([seed, agent, int(i)])
        out[n] = rng.poisson(1.0) if kind == "poisson" else float(rng.random() < prob) / prob
    return out


class Replay:
    """Transitions of grasp attempts. Run as a Ray actor (`ReplayActor`) or in process (tests)."""

    def __init__(
        self,
        root: str | Path,
        grid_shape: tuple[int, int],
        num_actors: int = 1,
        num_agents: int = 1,
        train_ratio: float = 6.0,
        max_lead_grasps: int = 2,
        max_grasps: int | None = None,
        bootstrap: str = "poisson",
        bootstrap_prob: float = 0.5,
        seed: int = 0,
        repo_id_prefix: str = "local/uncgrasp_replay",
    ):
        self.root = Path(root)
        self.grid_shape = tuple(grid_shape)
        self.num_agents = num_agents
        self.train_ratio = float(train_ratio)
        self.max_lead_grasps = int(max_lead_grasps)
        self.max_grasps = max_grasps
        self.bootstrap, self.bootstrap_prob = bootstrap, float(bootstrap_prob)
        self.seed = seed
        self.learner_steps = dict.fromkeys(range(num_agents), 0)
        self.learners_active = num_agents > 0
        self.stopped = False
        self._granted: set[int] = set()  # actors with a grasp in flight (see may_act)
        self._color, self._height, self._mask = [], [], []
        self._action, self._pixel, self._reward = [], [], []
        self._weights = np.zeros((num_agents, 0))
        self._recent = deque(maxlen=RECENT)
        self._errors = 0
        self._diagnostics: list[dict[str, float]] = []  # per attempt, in arrival order (`diagnostics_path`)
        self.writers: dict[int, GraspEpisodeWriter] = {}
        for k in range(num_actors):
            path = self.root / f"actor_{k:02d}"
            self.writers[k] = GraspEpisodeWriter(path, repo_id=f"{repo_id_prefix}_{k:02d}", grid_shape=self.grid_shape)
            for attempt in read_attempts(self.writers[k]):
                self._append(attempt)
            self._diagnostics += self._read_diagnostics(k)
        if self.size:
            logger.info("Replay restored %d attempts from %s", self.size, self.root)

    # -- writing ---------------------------------------------------------------------------

    def _append(self, a: GraspAttempt) -> None:
        maps = a.maps.policy_arrays()  # the grasp's one conversion (the actor's decision made it already)
        self._color.append(maps[OBS_COLOR])  # (3, H, W) uint8
        self._height.append(maps[OBS_HEIGHT])  # (1, H, W) float32
        self._mask.append(maps[OBS_MASK])
        self._action.append(np.asarray(a.action, dtype=np.float32))
        self._pixel.append(np.asarray(a.pixel, dtype=np.int64))
        self._reward.append(np.float32(1.0 if a.success else 0.0))
        self._recent.append(bool(a.success))
        self._errors += int(a.error)
        i = len(self._reward) - 1
        w = np.array([bootstrap_weights(np.array([i]), j, self.bootstrap, self.seed, self.bootstrap_prob)[0]
                      for j in range(self.num_agents)])
        self._weights = np.concatenate([self._weights, w[:, None]], axis=1)

    def add(self, actor_id: int, seq: int, attempt: GraspAttempt, diagnostics: dict[str, float] | None = None) -> int:
        """Record the actor's attempt number `seq` durably, with its decision's `diagnostics` (a row of
        `selection_diagnostics` plus `refused`) appended to `diagnostics_path(actor_id)`; returns the
        grasps in the replay.

        Idempotent in `seq`, so Ray may retry it after a replay restart without duplicating."""
        writer = self.writers[actor_id]
        if seq < writer.num_attempts:
            return self.size
        if seq != writer.num_attempts:
            raise ValueError(f"Actor {actor_id} sent attempt {seq}, the replay expected {writer.num_attempts}")
        writer.add_attempt(attempt)
        self._append(attempt)
        if diagnostics is not None:
            row = {k: float(v) for k, v in diagnostics.items()}
            with open(self.diagnostics_path(actor_id), "a") as f:
                f.write(json.dumps({"seq": int(seq), **row}) + "\n")
            self._diagnostics.append(row)
        self._granted.discard(actor_id)
        return self.size

    def diagnostics_path(self, actor_id: int) -> Path:
        """One JSON line per attempt of actor `actor_id`: its `seq` and decision diagnostics."""
        return self.root / f"diagnostics_actor_{actor_id:02d}.jsonl"

    def _read_diagnostics(self, actor_id: int) -> list[dict[str, float]]:
        """The rows of attempts the replay holds (a line written for an attempt that a crash lost is
        dropped; a torn last line too)."""
        path = self.diagnostics_path(actor_id)
        if not path.exists():
            return []
        rows: dict[int, dict[str, float]] = {}
        for line in path.read_text().splitlines():
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                continue
            seq = int(row.pop("seq", -1))
            if 0 <= seq < self.writers[actor_id].num_attempts:
                rows[seq] = row
        return [rows[s] for s in sorted(rows)]

    def num_attempts(self, actor_id: int) -> int:
        return self.writers[actor_id].num_attempts

    def end_bin(self, actor_id: int, bins_before: int) -> int:
        """Close the actor's bin in flight (it becomes a LeRobot episode); idempotent in
        `bins_before` (the bins the actor had seen done). Returns the bins done."""
        writer = self.writers[actor_id]
        if writer.num_episodes == bins_before:
            writer.end_episode()
        return writer.num_episodes

    def bins_done(self, actor_id: int) -> int:
        return self.writers[actor_id].num_episodes

    def pending(self, actor_id: int) -> int:
        return len(self.writers[actor_id].pending_attempts)

    # -- pacing ----------------------------------------------------------------------------

    @property
    def size(self) -> int:
        return len(self._reward)

    def may_act(self, actor_id: int = 0) -> tuple[bool, bool]:
        """(actor `actor_id` may run a grasp now, the run is over).

        A yes holds a slot until that actor's next `add`, so several actors asking at once never
        overshoot the grasp budget or the learners' lead."""
        over = self.stopped or (self.max_grasps is not None and self.size >= self.max_grasps)
        if over:
            return False, True
        others = sum(1 for k in self._granted if k != actor_id)
        if self.max_grasps is not None and self.size + others >= self.max_grasps:
            return False, False  # the last grasps are in flight on other actors
        if self.learners_active:
            slowest = min(self.learner_steps.values())
            if self.size + others >= slowest / self.train_ratio + self.max_lead_grasps:
                return False, False
        self._granted.add(actor_id)
        return True, False

    def report_learner_step(self, agent: int, step: int) -> None:
        self.learner_steps[agent] = int(step)

    def stop(self) -> None:
        self.stopped = True

    # -- sampling --------------------------------------------------------------------------

    def sample(self, agent: int, batch_size: int, learner_step: int) -> tuple[dict | None, int]:
        """A batch from `agent`'s bootstrap view if its next step keeps the ratio, else None.

        Returns (batch, grasps): batch holds color (B, 3, H, W) uint8, height/mask (B, 1, H, W),
        action (B, 5), grasp.pixel (B, 2) int64, next.reward (B, 1).
        """
        self.learner_steps[agent] = int(learner_step)
        n = self.size
        if n == 0 or learner_step >= self.train_ratio * n:
            return None, n
        w = self._weights[agent, :n]
        p = w / w.sum() if w.sum() > 0 else np.full(n, 1.0 / n)
        rng = np.random.default_rng([self.seed, agent, int(learner_step), 7])
        idx = rng.choice(n, size=batch_size, replace=True, p=p)
        return self._gather(idx), n

    def sample_ensemble(self, batch_size: int, learner_step: int) -> tuple[dict | None, int]:
        """A uniform batch for the ensemble learner, with every agent's bootstrap view as weights:
        `sample`'s keys plus bootstrap.weights (B, N) float32. None while a step would break the ratio."""
        for agent in self.learner_steps:
            self.learner_steps[agent] = int(learner_step)
        n = self.size
        if n == 0 or learner_step >= self.train_ratio * n:
            return None, n
        rng = np.random.default_rng([self.seed, self.num_agents, int(learner_step), 11])
        idx = rng.choice(n, size=batch_size, replace=True)
        return {**self._gather(idx), BOOTSTRAP_WEIGHTS: self._weights[:, idx].T.astype(np.float32)}, n

    def _gather(self, idx: np.ndarray) -> dict:
        return {
            OBS_COLOR: np.stack([self._color[i] for i in idx]),
            OBS_HEIGHT: np.stack([self._height[i] for i in idx]),
            OBS_MASK: np.stack([self._mask[i] for i in idx]),
            ACTION: np.stack([self._action[i] for i in idx]),
            GRASP_PIXEL: np.stack([self._pixel[i] for i in idx]),
            REWARD: np.array([[self._reward[i]] for i in idx], dtype=np.float32),
        }

    def stats(self) -> dict:
        return {
            "grasps": self.size,
            "successes": int(sum(self._reward)),
            "recent_success_rate": float(np.mean(self._recent)) if self._recent else float("nan"),
            "errors": self._errors,
            "learner_steps": dict(self.learner_steps),
            "bins": sum(w.num_episodes for w in self.writers.values()),
            "time": time.time(),
            "diagnostics": summarize_diagnostics(self._diagnostics),
            "diagnostics_recent": summarize_diagnostics(self._diagnostics[-RECENT:]),
        }

    def close(self) -> None:
        for k in self.writers:
            self.writers[k].end_episode()


def make_replay_actor(node_id: str | None = None, **kwargs):
    """The Replay as a restartable Ray actor (it reloads from disk when restarted), on node `node_id`
    when given: the driver's, since `root` is a path on the driver's disk (on another node of a
    cluster it would write the datasets where the driver, its checkpoints and a rerun never look)."""
    import ray

    options = {"scheduling_strategy": on_node(node_id)} if node_id else {}
    return ray.remote(max_restarts=-1, max_task_retries=-1, num_cpus=0)(Replay).options(**options).remote(**kwargs)


def on_node(node_id: str):
    """Ray's scheduling strategy that keeps an actor (and its restarts) on node `node_id`."""
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    return NodeAffinitySchedulingStrategy(node_id=node_id, soft=False)
