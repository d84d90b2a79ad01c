"""The online pipeline end to end on Ray with the twin, at a tiny scale: checkpoints in LeRobot's
layout, the ratio, a learner killed mid-run, the driver SIGKILLed and rerun, grasp faults."""

import json
import os
import signal
import subprocess
import sys
import threading
import time

import gymnasium as gym
import numpy as np
import pytest
import torch

from lerobot_uncgrasp.datasets.episodes import load_grasp_attempts

# Ray + the twin in several processes: slow on a loaded 2-core machine. One xdist worker runs every test
# that starts a Ray instance (group "ray"): two starting at once on 2 cores can miss Ray's 30 s start limit.
pytestmark = [pytest.mark.timeout(900), pytest.mark.xdist_group("ray")]

TINY_POLICY = dict(map_height=24, map_width=32, trunk_channels=[8, 16], trunk_blocks=1, head_hidden=8)
TINY_ENV = dict(task="hard", num_objects=4, camera_width=160, camera_height=120, map_height=24, map_width=32)


def _wait_for(path, timeout, proc=None):
    t0 = time.time()
    while not path.exists():
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"process ended (rc {proc.returncode}) before {path} appeared")
        if time.time() - t0 > timeout:
            raise AssertionError(f"{path} did not appear within {timeout} s")
        time.sleep(0.2)


def test_the_runs_ray_workers_are_as_nice_as_its_driver(tmp_path):
    """Not Ray's default of 15 more, which lets any other process on the machine starve the actors and learners."""
    import ray

    from lerobot_uncgrasp.envs.configs import UncGraspBinEnvConfig
    from lerobot_uncgrasp.online.config import OnlineConfig
    from lerobot_uncgrasp.online.run import _start_ray
    from lerobot_uncgrasp.policy.configuration_uncgrasp import UncGraspConfig

    def niceness() -> int:  # nested: pickled by value, so a worker need not import this module
        return os.nice(0)

    cfg = OnlineConfig(policy=UncGraspConfig(**TINY_POLICY), env=UncGraspBinEnvConfig(**TINY_ENV), output_dir=tmp_path / "run")
    assert _start_ray(cfg)
    try:
        assert ray.get(ray.remote(num_cpus=0)(niceness).remote(), timeout=300) == niceness()
    finally:
        ray.shutdown()


def test_online_run_checkpoints_and_survives_a_killed_learner(tmp_path):
    import ray

    from lerobot_uncgrasp.envs.configs import UncGraspBinEnvConfig
    from lerobot_uncgrasp.online.config import OnlineConfig
    from lerobot_uncgrasp.online.run import RAY_NAMESPACE, run_online
    from lerobot_uncgrasp.policy.configuration_uncgrasp import UncGraspConfig
    from lerobot_uncgrasp.policy.modeling_uncgrasp import UncGraspPolicy

    out = tmp_path / "run"
    policy = UncGraspConfig(**TINY_POLICY, ucb_schedule="cosine", ucb_schedule_steps=18)
    cfg = OnlineConfig(policy=policy, env=UncGraspBinEnvConfig(**TINY_ENV), output_dir=out,
                       online_steps=18, checkpoint_every=6, sync_every=3, progress=False, log_every_s=0.3,
                       ensemble_learner=False)  # one learner per agent, so that one of them can be killed
    result, failure = {}, []

    def run():
        try:
            result.update(run_online(cfg))
        except BaseException as e:  # surfaced below, in the test's thread
            failure.append(e)

    runner = threading.Thread(target=run, daemon=True)
    runner.start()
    _wait_for(out / "replay" / "actor_00.journal" / "episode_000000" / "attempt_0000.npz", 600)
    ray.kill(ray.get_actor("uncgrasp_actor_0", namespace=RAY_NAMESPACE), no_restart=False)  # Ray restarts it
    _wait_for(out / "checkpoints" / "000006" / "pretrained_model" / "model.safetensors", 600)
    ray.kill(ray.get_actor("uncgrasp_learner_1", namespace=RAY_NAMESPACE), no_restart=False)  # and this learner
    runner.join(timeout=600)
    if failure:
        raise failure[0]
    assert not runner.is_alive() and result, "the online run did not finish"

    assert result["restarts"]["learners"] >= 1 and result["restarts"]["actors"] >= 1
    assert result["grasps"] == 3 and result["learner_step"] == 18  # 18 steps at 6 per grasp
    assert 5.0 <= result["achieved_ratio"] <= 6.0
    assert result["grasps_per_minute"] > 0
    steps = sorted(int(p.name) for p in (out / "checkpoints").iterdir() if p.name.isdigit())
    assert steps == [6, 12, 18]
    last = out / "checkpoints" / "last"
    assert last.is_symlink() and last.resolve().name == "000018"
    assert (last / "training_state" / "learner_2" / "optimizer_state.safetensors").exists()
    policy = UncGraspPolicy.from_pretrained(str(last / "pretrained_model"))
    assert policy.config.ensemble_size == 3 and policy.config.exploration == "ucb" and policy.config.ucb_schedule == "cosine"
    H, W = TINY_POLICY["map_height"], TINY_POLICY["map_width"]
    batch = {"observation.images.color": torch.rand(1, 3, H, W), "observation.height": torch.rand(1, 1, H, W) * 0.05,
             "observation.valid_mask": torch.ones(1, 1, H, W)}
    assert torch.isfinite(policy.select_action(batch)).all()
    # the three learners trained different agents: the saved ensemble members differ
    a0, a1 = policy.agent_state_dict(0), policy.agent_state_dict(1)
    assert any(not torch.equal(a0[k], a1[k]) for k in a0)
    attempts = load_grasp_attempts(out / "replay" / "actor_00")
    assert len(attempts) == 3 and all(a.task.endswith("(ucb/epistemic/cosine)") for a in attempts)
    assert attempts[0].ucb_ratio == pytest.approx(1.0)  # delta at step 0 of the cosine schedule
    lines = (out / "metrics.jsonl").read_text().splitlines()
    assert lines and {"grasps", "ratio", "success_rate", "delta"} <= set(json.loads(lines[-1]))

    # the same run again: already finished, nothing added
    again = run_online(cfg)
    assert again["grasps"] == 3 and len(load_grasp_attempts(out / "replay" / "actor_00")) == 3


def test_driver_sigkill_and_rerun_resumes_with_the_replay_intact(tmp_path):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "lerobot_uncgrasp.scripts.uncgrasp_online", "--policy.type=uncgrasp",
           *[f"--policy.{k}={json.dumps(v) if isinstance(v, list) else v}" for k, v in TINY_POLICY.items()],
           "--env.type=uncgrasp_bin", *[f"--env.{k}={v}" for k, v in TINY_ENV.items()],
           "--policy.uncertainty=total", "--policy.ucb_ratio=2.0", "--online_steps=18", "--checkpoint_every=6", "--sync_every=3", "--progress=false",
           f"--output_dir={out}"]
    first = cmd + ["--ensemble_learner=false"]  # one learner per agent
    env = dict(os.environ, HF_HUB_OFFLINE="1", MUJOCO_GL="egl")
    log = open(tmp_path / "first.log", "w")
    proc = subprocess.Popen(first, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        _wait_for(out / "checkpoints" / "000006" / "training_state" / "online_state.json", 600, proc)
        time.sleep(1.0)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the driver and everything it started
        proc.wait()
    before = load_grasp_attempts(out / "replay" / "actor_00")
    assert 1 <= len(before) <= 3
    # Resumed by one learner for the whole ensemble (the default): the per-agent checkpoint is its checkpoint too.
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
    summary = json.loads((out / "online_summary.json").read_text())
    assert summary["learner_step"] == 18 and summary["grasps"] == 3
    after = load_grasp_attempts(out / "replay" / "actor_00")
    assert len(after) == 3  # nothing duplicated or lost
    # the typed exploration flags reached the actors (no other setting overrode them)
    assert all(a.task.endswith("(ucb/total/fixed)") and a.ucb_ratio == pytest.approx(2.0) for a in after)
    output = done.stdout + done.stderr
    for noise in ("Traceback", "torchcodec", "FFmpeg", "libavutil"):  # a run that works prints no traceback
        assert noise not in output, output[-3000:]
    for a, b in zip(before, after, strict=False):  # the attempts of the killed run are kept as they were
        np.testing.assert_array_equal(a.maps.height, b.maps.height)
        np.testing.assert_allclose(a.action, b.action)
    assert (out / "checkpoints" / "last").resolve().name == "000018"
    assert all((out / "checkpoints" / "last" / "training_state" / f"learner_{j}" / "optimizer_state.safetensors").exists()
               for j in range(3))


class _FaultyCell(gym.Wrapper):
    """A stand-in for a cell whose driver faults on one grasp (hardware cannot fault on cue here)."""

    def step(self, action):
        raise RuntimeError("vacuum pump timeout")


def test_a_grasp_that_raises_is_a_failed_attempt_that_ends_the_bin():
    from lerobot_uncgrasp.online.actor import attempt_grasp

    env = _FaultyCell(gym.make("CartPole-v1"))
    env.reset(seed=0)
    success, remaining, terminated, truncated, error = attempt_grasp(env, np.zeros(5, np.float32))
    assert (success, terminated, truncated, error) == (False, False, True, True)


def test_two_actors_feed_one_replay(tmp_path):
    """Several cells (here two twins) act for the same learner (one for the whole ensemble): one replay,
    disjoint bins."""
    from lerobot_uncgrasp.envs.configs import UncGraspBinEnvConfig
    from lerobot_uncgrasp.online.config import OnlineConfig
    from lerobot_uncgrasp.online.run import run_online
    from lerobot_uncgrasp.policy.configuration_uncgrasp import UncGraspConfig

    out = tmp_path / "run"
    cfg = OnlineConfig(policy=UncGraspConfig(**TINY_POLICY), env=UncGraspBinEnvConfig(**TINY_ENV), output_dir=out,
                       online_steps=36, checkpoint_every=18, sync_every=3, num_actors=2, max_lead_grasps=2,
                       progress=False, log_every_s=0.3)
    result = run_online(cfg)
    assert result["grasps"] == 6 and result["learner_step"] == 36  # the budget, not one grasp more
    per_actor = [load_grasp_attempts(out / "replay" / f"actor_{k:02d}") for k in range(2)]
    assert sum(len(a) for a in per_actor) == 6 and all(per_actor), [len(a) for a in per_actor]
    seeds = [{a.scene_seed for a in attempts} for attempts in per_actor]
    assert not seeds[0] & seeds[1]  # each twin grasps its own bins
    assert (out / "checkpoints" / "000036" / "pretrained_model" / "model.safetensors").exists()
    from lerobot_uncgrasp.policy.modeling_uncgrasp import UncGraspPolicy

    policy = UncGraspPolicy.from_pretrained(str(out / "checkpoints" / "000036" / "pretrained_model"))
    a0, a1 = policy.agent_state_dict(0), policy.agent_state_dict(1)
    assert any(not torch.equal(a0[k], a1[k]) for k in a0)  # the agents stay apart
