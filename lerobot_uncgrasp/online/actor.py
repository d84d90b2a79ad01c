"""An actor: runs the acting ensemble on one env (a twin, or a real cell) and feeds the replay.

Every attempt goes to the replay before the next decision (durable on return), so a killed actor
loses at most the grasp in flight. An exception inside a grasp marks the attempt failed, resets
the scene and is logged; an actor that Ray restarts closes the bin it was in and starts a new one.
"""

from __future__ import annotations

import logging
import time
import traceback

import numpy as np
import torch

from lerobot_uncgrasp.datasets.episodes import GraspAttempt
from lerobot_uncgrasp.online.policies import build_ensemble, make_processors
from lerobot_uncgrasp.policy.uncertainty import diagnostics_row

logger = logging.getLogger(__name__)


def make_grasp_env(env_cfg):
    """One (non-vectorised) gym env from a LeRobot EnvConfig, e.g. uncgrasp_bin/hard."""
    import importlib

    import gymnasium as gym

    if env_cfg.gym_id not in gym.registry:
        importlib.import_module(env_cfg.package_name)
    return gym.make(env_cfg.gym_id, disable_env_checker=True, **env_cfg.gym_kwargs)


def _scalar(x, default=float("nan")) -> float:
    if x is None:
        return default
    if isinstance(x, torch.Tensor):
        return float(x.reshape(-1)[0]) if x.numel() else default
    return float(np.asarray(x).reshape(-1)[0])


def attempt_grasp(env, action: np.ndarray, actor_id: int = 0, seq: int = 0, info_out: dict | None = None) -> tuple[bool, int, bool, bool, bool]:
    """One grasp on the env: (success, objects_remaining, terminated, truncated, error); the env's
    info dict goes into `info_out` when given (`info_out["refused"]`: the cell refused it).

    An exception inside the grasp (a driver fault, a physics blow-up) is logged and counted as a
    failed attempt that ends the bin (truncated), so the caller resets the scene."""
    try:
        _, reward, terminated, truncated, info = env.step(action)
    except Exception:
        logger.error("Actor %d: grasp %d raised; counted as failed, scene reset\n%s", actor_id, seq, traceback.format_exc())
        return False, -1, False, True, True
    if info_out is not None:
        info_out.update(info)
    success = bool(info.get("grasp_success", reward > 0))
    return success, int(info.get("objects_remaining", -1)), bool(terminated), bool(truncated), False


class GraspActor:
    def __init__(
        self,
        actor_id: int,
        policy_cfg,
        init_path: str | None,
        env_cfg,
        replay,
        params,
        explore: bool = True,
        strategy: str = "ucb",
        scene_seed: int = 10_000,
        torch_threads: int = 1,
        policy_step: int = 0,
        live_view=None,
    ):
        torch.set_num_threads(torch_threads)
        self.actor_id, self.replay, self.params = actor_id, replay, params
        self.explore, self.strategy = explore, strategy
        self.scene_seed_base = scene_seed + 100_000 * actor_id
        self.policy = build_ensemble(policy_cfg, init_path, device="cpu").eval()
        self.preprocessor, self.postprocessor = make_processors(self.policy.config, init_path)
        self.env = make_grasp_env(env_cfg)
        self.version = 0
        self.policy_step = int(policy_step)
        self.wait_s = 0.0
        self.act_s = 0.0
        self.errors = 0
        # The live view is logged here, in the actor: the maps, the policy's reward and uncertainty maps
        # on them and the chosen grasp exist only in this process (the driver sees replay counts), and
        # the outcome comes back here before the next decision. `live_view` is a viz.live_view.LiveViewTarget.
        self.live_view = None
        if live_view is not None:
            from lerobot_uncgrasp.viz.live_view import LiveView

            self.live_view = LiveView(live_view)

    def _pull_weights(self) -> None:
        import ray

        fresh = ray.get(self.params.pull.remote(self.version))
        if fresh is None:
            return
        self.version, states, steps = fresh
        for agent, state in states.items():
            self.policy.load_agent_state_dict(agent, state)
        self.policy_step = min(steps.values()) if len(steps) == self.policy.config.ensemble_size else self.policy_step

    def _decide(self, maps, seq: int = 0) -> tuple[np.ndarray | None, dict]:
        if hasattr(self.policy, "set_online_step"):
            self.policy.set_online_step(self.policy_step)
        batch = self.preprocessor(maps.to_policy_batch())
        with torch.no_grad():
            action = self.policy.select_action(batch, explore=self.explore)
        sel = dict(getattr(self.policy, "last_selection", {}) or {})
        if bool(_scalar(sel.get("no_grasp"), 0.0)):
            return None, sel
        action = np.asarray(self.postprocessor(action), dtype=np.float32).reshape(-1)[:5]
        if self.live_view is not None:
            self.live_view.log_decision(self.policy, maps, sel, action, step=seq, policy_step=self.policy_step)
        return action, sel

    def run(self) -> dict:
        """Act until the replay says the run is over; returns timing and counts."""
        import ray

        seq = ray.get(self.replay.num_attempts.remote(self.actor_id))
        bins = ray.get(self.replay.bins_done.remote(self.actor_id))
        if ray.get(self.replay.pending.remote(self.actor_id)):  # a restart: that scene is gone
            bins = ray.get(self.replay.end_bin.remote(self.actor_id, bins))
        scene = self.scene_seed_base + bins
        self.env.reset(seed=scene)
        self.policy.reset()  # a new bin: forget the pixels refused in the last
        grasps = empty_resets = 0
        while True:
            t0 = time.perf_counter()
            may_act, over = ray.get(self.replay.may_act.remote(self.actor_id))
            if over:
                break
            if not may_act:  # the learners are behind: throttle, do not starve them
                time.sleep(0.02)
                self.wait_s += time.perf_counter() - t0
                continue
            t1 = time.perf_counter()
            self._pull_weights()
            maps = self.env.unwrapped.last_maps
            action, sel = self._decide(maps, seq)
            if action is None:  # nothing graspable seen: a new bin
                logger.warning("Actor %d: no grasp (%s); a new bin", self.actor_id, (sel.get("reason") or ["nothing graspable"])[0])
                bins = ray.get(self.replay.end_bin.remote(self.actor_id, bins))
                empty_resets += 1
                scene = self.scene_seed_base + bins + 7919 * empty_resets
                self.env.reset(seed=scene)
                self.policy.reset()  # a new bin: forget the pixels refused in the last
                continue
            info: dict = {}
            success, remaining, terminated, truncated, error = attempt_grasp(self.env, action, self.actor_id, seq, info)
            if info.get("refused") and sel.get("pixel") is not None:
                self.policy.exclude_pixel(sel["pixel"][0])  # a refusal moves nothing: never ask for it again this bin
            self.errors += int(error)
            if self.live_view is not None:
                self.live_view.log_outcome(success, error=error, note=f"actor {self.actor_id}, scene {scene}")
            pixel = sel.get("pixel")
            pixel = (0, 0) if pixel is None else np.asarray(torch.as_tensor(pixel).reshape(-1)[:2].cpu(), dtype=np.int64)
            attempt = GraspAttempt(
                maps=maps,
                action=action,
                success=success,
                pixel=pixel,
                q=_scalar(sel.get("q")),
                uncertainty=_scalar(sel.get("uncertainty")),
                ucb_ratio=_scalar(sel.get("delta"), 0.0),
                explore=self.explore,
                policy_step=self.policy_step,
                error=error,
                objects_remaining=remaining,
                done=bool(terminated or truncated),
                scene_seed=scene,
                task=f"pick the objects out of the bin ({self.strategy})",
            )
            diagnostics = {**diagnostics_row(sel.get("diagnostics")), "refused": float(bool(info.get("refused", False))),
                           "explore": float(self.explore)}
            ray.get(self.replay.add.remote(self.actor_id, seq, attempt, diagnostics))
            seq += 1
            grasps += 1
            if terminated or truncated:
                bins = ray.get(self.replay.end_bin.remote(self.actor_id, bins))
                scene = self.scene_seed_base + bins
                self.env.reset(seed=scene)
                self.policy.reset()  # a new bin: forget the pixels refused in the last
            self.act_s += time.perf_counter() - t1
        ray.get(self.replay.end_bin.remote(self.actor_id, bins))
        result = {"actor": self.actor_id, "grasps": grasps, "wait_s": self.wait_s, "act_s": self.act_s, "errors": self.errors}
        if self.live_view is not None:
            saved = self.live_view.close()
            result["live_view"] = str(saved) if saved is not None else None
        return result


def make_grasp_actor(num_cpus: float = 0.5, name: str | None = None, resources: dict | None = None, **kwargs):
    import ray

    return (
        ray.remote(max_restarts=-1, max_task_retries=0)(GraspActor)
        .options(num_cpus=num_cpus, name=name, resources=resources or None)
        .remote(**kwargs)
    )

