"""The online run on a Ray cluster of two nodes on this machine (the head and a worker, each its own
`ray start` on a loopback address), the worker node killed mid-run: the grasp actor placed on it
dies with it, Ray restarts it on the node that replaces it, and the run finishes its budget with
no attempt lost or duplicated.

Loopback only: Ray rewrites `--node-ip-address=127.0.0.1` (and `localhost`) to the address it
detects for the machine (not loopback), so the nodes take other loopback addresses, 127.0.0.2 to
127.0.0.4, which Ray keeps as given."""

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import psutil
import pytest

from lerobot_uncgrasp.datasets.episodes import load_grasp_attempts

# Three Ray nodes and the twin: minutes on a loaded 2-core machine, so outside the default run
# (`pytest -m cluster tests/test_ray_cluster.py` runs it).
pytestmark = [pytest.mark.timeout(900), pytest.mark.cluster]

RAY = str(Path(sys.executable).with_name("ray"))
HEAD_IP, WORKER_IP, REPLACEMENT_IP = "127.0.0.2", "127.0.0.3", "127.0.0.4"
WORKER_RESOURCE = "uncgrasp_worker_node"  # only the worker nodes have it: the grasp actor asks for it
HEAD_RESOURCE = "uncgrasp_head_node"  # only the head has it: the learners ask for it, so they stay there
TINY_POLICY = dict(map_height=24, map_width=32, trunk_channels=[8, 16], trunk_blocks=1, head_hidden=8)
TINY_ENV = dict(task="hard", num_objects=4, camera_width=160, camera_height=120, map_height=24, map_width=32)


def _free_port(ip: str) -> int:
    with socket.socket() as s:
        s.bind((ip, 0))
        return s.getsockname()[1]


class RayNode:
    """One `ray start --block` node; `kill()` SIGKILLs its whole process tree (the `ray start`,
    its raylet and agents, and the Ray workers the raylet started, which sit in sessions of their own)."""

    def __init__(self, ip: str, temp_dir: Path, args: list[str], env: dict):
        self.ip = ip
        temp_dir.mkdir(parents=True)
        self.log_path = temp_dir / "ray_start.log"
        cmd = [RAY, "start", "--block", f"--node-ip-address={ip}", f"--temp-dir={temp_dir}", "--disable-usage-stats", *args]
        with open(self.log_path, "w") as log:
            self.proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True)

    def started(self, timeout: float = 300.0) -> bool:
        """Whether the node came up. False as soon as its raylet is gone: the raylet gives up when its
        Python agents take more than 15 s to start, which a loaded 2-core machine can make them."""
        t0, raylet_seen = time.time(), False
        while "Ray runtime started" not in self.log_path.read_text():
            raylet = any(p.name() == "raylet" for p in self.processes() if p.is_running())
            raylet_seen |= raylet
            if self.proc.poll() is not None or (raylet_seen and not raylet) or time.time() - t0 > timeout:
                return False
            time.sleep(0.2)
        return True

    def processes(self) -> list[psutil.Process]:
        try:
            root = psutil.Process(self.proc.pid)
            return [root, *root.children(recursive=True)]
        except psutil.NoSuchProcess:
            return []

    def kill(self) -> list[str]:
        """SIGKILL the node's processes; returns their command lines."""
        procs = self.processes()
        names = []
        for p in procs:
            try:
                names.append(" ".join(p.cmdline()))
                p.kill()
            except psutil.NoSuchProcess:
                pass
        psutil.wait_procs(procs, timeout=30)
        self.proc.wait(timeout=30)
        return names


def start_node(nodes: list[RayNode], ip: str, temp_dir: Path, args, env: dict, tries: int = 3) -> RayNode:
    """Start a node (appended to `nodes`, for the teardown), again if it did not come up; `args` may be
    a function of the try, for a head that needs a fresh port each time."""
    for attempt in range(tries):
        node = RayNode(ip, temp_dir / f"try{attempt}", args(attempt) if callable(args) else args, env)
        nodes.append(node)
        if node.started():
            return node
        node.kill()
    raise AssertionError(f"ray start at {ip} did not come up in {tries} tries:\n{node.log_path.read_text()[-3000:]}")


@pytest.fixture
def cluster_dir():
    # Short: Ray's unix socket paths under it must stay below 108 characters (tmp_path is long).
    path = Path(tempfile.mkdtemp(prefix="uncg-ray-"))
    yield path
    shutil.rmtree(path, ignore_errors=True)


def _ray_env() -> dict:
    return dict(os.environ, MUJOCO_GL="egl", OMP_NUM_THREADS="1", HF_HUB_OFFLINE="1", RAY_USAGE_STATS_ENABLED="0",
                # The GCS checks nodes every 0.5 s and declares one dead after 6 missed checks (default: 3 s x 5),
                # so the lost node's actor is restarted within seconds.
                RAY_health_check_period_ms="500", RAY_health_check_timeout_ms="2000",
                RAY_health_check_failure_threshold="6",
                # No idle workers started ahead: the run's actors need its runtime env, so they could not use
                # them, and each costs seconds of CPU; a slow worker is waited for, not killed after 60 s.
                RAY_enable_worker_prestart="0", RAY_prestart_worker_first_driver="0",
                RAY_worker_register_timeout_seconds="600")


def _wait_for(path: Path, timeout: float, driver: subprocess.Popen, log: Path) -> None:
    t0 = time.time()
    while not path.exists():
        if driver.poll() is not None:
            raise AssertionError(f"uncgrasp-online ended (rc {driver.returncode}) before {path} appeared:\n"
                                 f"{log.read_text()[-3000:]}")
        if time.time() - t0 > timeout:
            raise AssertionError(f"{path} did not appear within {timeout} s")
        time.sleep(0.05)


def _snapshot_attempts(replay_actor_dir: Path, into: Path):
    """The attempts on disk now, read from a copy (opening a writer on the live folder could roll
    back a bin the replay is folding)."""
    journal = replay_actor_dir.with_name(replay_actor_dir.name + ".journal")
    for path in (replay_actor_dir, journal):
        if path.exists():
            shutil.copytree(path, into / path.name)
    return load_grasp_attempts(into / replay_actor_dir.name)


def kill_worker_node_mid_run(work_dir: Path, cluster_dir: Path, budget: int = 4, phase=print) -> dict:
    """Run `uncgrasp-online` on a head and a worker node, its grasp actor on the worker; SIGKILL the
    worker node's processes once the first attempt is durable; start a replacement node; wait for
    the run. Returns what the caller judges: the command lines killed, the attempts on disk at the
    kill (`before`), the driver's exit code and log tail. (benchmarks/probe_safety.py runs it too.)"""
    env = _ray_env()
    out, log = work_dir / "run", work_dir / "online.log"
    # The driver is the CLI in a process of its own, as an operator would run it: the caller's process
    # never joins the cluster (a Ray driver whose GCS goes away aborts its whole process).
    # One ensemble member, so one learner: every Ray process costs seconds of imports on a 2-core machine.
    cmd = [sys.executable, "-m", "lerobot_uncgrasp.scripts.uncgrasp_online", "--policy.type=uncgrasp", "--policy.ensemble_size=1",
           *[f"--policy.{k}={json.dumps(v) if isinstance(v, list) else v}" for k, v in TINY_POLICY.items()],
           "--env.type=uncgrasp_bin", *[f"--env.{k}={v}" for k, v in TINY_ENV.items()],
           f"--online_steps={6 * budget}", f"--checkpoint_every={6 * budget}", "--sync_every=3", "--max_lead_grasps=1",
           "--progress=false", "--log_every_s=0.3", f"--output_dir={out}",
           f"--actor_resources={json.dumps({WORKER_RESOURCE: 0.5})}",
           f"--learner_resources={json.dumps({HEAD_RESOURCE: 0.01})}"]
    nodes: list[RayNode] = []
    driver = None
    ports = [_free_port(HEAD_IP) for _ in range(3)]  # the head's GCS port, a fresh one per try
    try:
        def head_args(attempt):
            return ["--head", f"--port={ports[attempt]}", "--num-cpus=2", "--include-dashboard=false",
                    f"--dashboard-port={_free_port(HEAD_IP)}", "--no-monitor", f"--resources={json.dumps({HEAD_RESOURCE: 1})}"]

        start_node(nodes, HEAD_IP, cluster_dir / "head", head_args, env)
        address = f"{HEAD_IP}:{ports[len(nodes) - 1]}"  # nodes holds the head's tries so far
        phase("head node up")
        worker_args = [f"--address={address}", "--num-cpus=1", f"--resources={json.dumps({WORKER_RESOURCE: 1})}"]
        worker = start_node(nodes, WORKER_IP, cluster_dir / "worker", worker_args, env)
        phase("worker node up")

        with open(log, "w") as f:
            driver = subprocess.Popen([*cmd, f"--ray_address={address}"], stdout=f, stderr=subprocess.STDOUT, env=env,
                                      start_new_session=True)
        # Mid-run: the first attempt is durable, the actor on the worker node is acting.
        _wait_for(out / "replay" / "actor_00.journal" / "episode_000000" / "attempt_0000.npz", 600, driver, log)
        phase("first attempt durable")
        killed = worker.kill()
        phase("worker node killed")
        before = _snapshot_attempts(out / "replay" / "actor_00", work_dir / "at_kill")

        # The cell's computer comes back as a new node with the same resource; Ray restarts the actor there.
        start_node(nodes, REPLACEMENT_IP, cluster_dir / "replacement", worker_args, env)
        phase("replacement node up")
        rc = driver.wait(timeout=600)
        phase("run finished")
    finally:
        if driver is not None and driver.poll() is None:
            os.killpg(driver.pid, signal.SIGKILL)
            driver.wait()
        for node in reversed(nodes):  # the head last: the others report to it
            node.kill()
    return {"killed": killed, "before": before, "rc": rc, "log": log.read_text()[-3000:], "out": out}


def test_worker_node_killed_mid_run_the_run_finishes_with_no_attempt_lost_or_duplicated(tmp_path, cluster_dir):
    t0 = time.time()

    def phase(what):  # shown when the test fails: where the time went on a loaded machine
        print(f"{time.time() - t0:6.1f} s  {what}", flush=True)

    budget = 4  # grasps: 24 learner steps at 6 per grasp
    run = kill_worker_node_mid_run(tmp_path, cluster_dir, budget, phase)
    assert any("GraspActor" in name for name in run["killed"]), run["killed"]  # the grasp actor was on the worker node
    before, out = run["before"], run["out"]
    assert 1 <= len(before) < budget, len(before)  # killed mid-run, not after it
    assert run["rc"] == 0, run["log"]
    result = json.loads((out / "online_summary.json").read_text())
    assert result["restarts"]["actors"] >= 1 and result["restarts"]["learners"] == 0  # only the worker's actor died
    assert result["grasps"] == budget and result["learner_step"] == 6 * budget
    after = load_grasp_attempts(out / "replay" / "actor_00")
    assert len(after) == budget  # none lost, none duplicated
    for a, b in zip(before, after[: len(before)], strict=True):  # the attempts from before the kill, kept as they were
        np.testing.assert_array_equal(a.maps.height, b.maps.height)
        np.testing.assert_array_equal(a.action, b.action)
    assert len(distinct_attempts(after)) == budget  # no attempt recorded twice
    # The restarted actor did not go on with the bin it lost (that scene is gone): a new bin, a new seed.
    assert after[len(before)].scene_seed != before[-1].scene_seed
    assert (out / "checkpoints" / "last").resolve().name == f"{6 * budget:06d}"


def distinct_attempts(attempts) -> set:
    """Attempts told apart by their scene, maps and action: an attempt recorded twice counts once."""
    return {(a.scene_seed, a.maps.height.tobytes(), a.action.tobytes()) for a in attempts}
