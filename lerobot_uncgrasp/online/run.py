"""Ape-X-style online grasp learning on Ray (the `uncgrasp-online` command: `scripts/uncgrasp_online.py`).

    uncgrasp-online --config_path=configs/online_ucb_epistemic_cosine.json \
        --policy.path=outputs/train/offline_mv/checkpoints/last/pretrained_model --output_dir=outputs/online_mv

Actors (one per twin or cell) act with the ensemble and append every attempt to the replay; one
learner trains the vectorised ensemble, each agent on its own bootstrap view (as weights), at
`train_ratio` steps per grasp (or, with `ensemble_learner=false`, one learner per agent); a
parameter buffer carries weights from the learners to the actors every `sync_every` updates; this
driver writes a LeRobot checkpoint every `checkpoint_every` learner steps and shows a live line.
Rerunning the same command resumes from `checkpoints/last` with the replay intact.
"""


import json
import logging
import math
import time
from pathlib import Path

from lerobot_uncgrasp.online.actor import make_grasp_actor
from lerobot_uncgrasp.online.checkpoint import last_checkpoint, save_online_checkpoint
from lerobot_uncgrasp.online.config import OnlineConfig
from lerobot_uncgrasp.online.learner import make_learner_actor
from lerobot_uncgrasp.online.parameters import make_parameter_buffer_actor
from lerobot_uncgrasp.online.policies import build_ensemble, make_processors
from lerobot_uncgrasp.online.replay import make_replay_actor
from lerobot_uncgrasp.policy.uncertainty import ucb_delta

logger = logging.getLogger(__name__)

RAY_NAMESPACE = "uncgrasp"  # actors are named uncgrasp_learner_<j>, uncgrasp_actor_<k> in it
LOCAL_NODE_IP = "127.0.0.2"  # loopback that Ray keeps as given (see _start_ray)
LOCAL_START_TRIES = 3  # a loaded machine can make Ray's local start miss its fixed 30 s limit


def _start_ray(cfg: OnlineConfig) -> bool:
    """Join `ray_address`, or start a small local instance; returns whether we started it."""
    import ray

    if ray.is_initialized():
        return False
    # RAY_worker_niceness, an increment over the niceness a worker inherits: Ray adds 15, so the actors and learners,
    # the whole run, yield to anything else on the machine (two evaluations beside a run slowed it about 7x here). 0: they
    # run as nicely as the driver.
    env = {"env_vars": {"HF_HUB_OFFLINE": "1", "TOKENIZERS_PARALLELISM": "false", "OMP_NUM_THREADS": str(cfg.torch_threads),
                        "RAY_worker_niceness": "0"}}
    if cfg.ray_address:
        ray.init(address=cfg.ray_address, runtime_env=env, namespace=RAY_NAMESPACE)
        learner_gpus, _ = _learner_resources(cfg, _num_learners(cfg))
        needed = _cpus_needed(cfg, learners_on_gpus=learner_gpus > 0)
        available = ray.cluster_resources().get("CPU", 0.0)
        if available < needed:
            raise ValueError(f"The cluster at {cfg.ray_address} has {available:g} CPUs; this run's "
                             f"{cfg.num_actors} actor(s) and learners ask for {needed:g} (0.5 each): they would never start")
    else:
        # A local instance of its own (address="local": never one that another process or a
        # `ray start` left on this machine), on loopback: none of its processes talks to another over the
        # machine's network address. Not 127.0.0.1: Ray replaces "127.0.0.1" and "localhost" with the
        # address it detects for the machine (seen: every process of the run on 192.0.2.2); any other
        # 127.x address it keeps. Its logical CPUs fit every process the run starts.
        for attempt in range(LOCAL_START_TRIES):
            try:
                ray.init(address="local", num_cpus=max(cfg.num_cpus, math.ceil(_cpus_needed(cfg))), include_dashboard=False,
                         runtime_env=env, namespace=RAY_NAMESPACE, configure_logging=False, _node_ip_address=LOCAL_NODE_IP)
                break
            except Exception as e:  # Ray raises a bare Exception when its raylet misses a fixed 30 s start limit
                if "timed out during startup" not in str(e) or attempt == LOCAL_START_TRIES - 1:
                    raise
                logger.warning("The local Ray instance did not start within Ray's 30 s (a busy machine): trying again")
                ray.shutdown()
    return True


def _num_learners(cfg: OnlineConfig) -> int:
    return 1 if cfg.ensemble_learner else cfg.policy.ensemble_size


def _cpus_needed(cfg: OnlineConfig, learners_on_gpus: bool = False) -> float:
    """Ray CPUs the run's processes ask for: 0.5 per actor and per CPU learner."""
    learners = _num_learners(cfg) if cfg.learn and not learners_on_gpus else 0
    return 0.5 * (cfg.num_actors + learners)


def _learner_resources(cfg: OnlineConfig, num_agents: int) -> tuple[float, str]:
    import ray

    if cfg.learner_device == "cpu":
        return 0.0, "cpu"
    gpus = ray.cluster_resources().get("GPU", 0.0)
    if gpus >= 1 or (cfg.learner_device == "cuda" and gpus > 0):
        return min(1.0, gpus / num_agents), "cuda"
    if cfg.learner_device == "cuda":
        raise RuntimeError("learner_device=cuda but the Ray cluster has no GPU")
    return 0.0, "cpu"


def _exploring_delta(policy_cfg, explore: bool, step: int) -> float:
    """The UCB ratio the actors explore with when the slowest learner is at `step` (0 unless UCB explores)."""
    if not explore or policy_cfg.exploration != "ucb":
        return 0.0
    return ucb_delta(policy_cfg.ucb_schedule, policy_cfg.ucb_ratio, step, policy_cfg.ucb_schedule_steps)


class _Logger:
    """metrics.jsonl always; TensorBoard when asked for (needs the `tensorboard` package)."""

    def __init__(self, output_dir: Path, tensorboard: bool):
        self.path = output_dir / "metrics.jsonl"
        self.tb = None
        if tensorboard:
            try:
                from torch.utils.tensorboard import SummaryWriter
            except ImportError as e:
                raise ImportError("tensorboard=true needs the tensorboard package: pip install tensorboard") from e
            self.tb = SummaryWriter(str(output_dir / "tensorboard"))

    def log(self, step: int, values: dict) -> None:
        with open(self.path, "a") as f:
            f.write(json.dumps({"step": step, **values}) + "\n")
        if self.tb is not None:
            for k, v in values.items():
                if isinstance(v, (int, float)) and math.isfinite(v):
                    self.tb.add_scalar(k, v, step)


def run_online(cfg: OnlineConfig) -> dict:
    """Run (or resume) one online experiment; returns the summary also written to online_summary.json."""
    import ray
    from ray.exceptions import RayActorError

    cfg.validate()
    out = Path(cfg.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    policy_cfg = cfg.policy
    N = policy_cfg.ensemble_size
    resume = last_checkpoint(out)
    start_step, init_path, optimizer_dirs = 0, cfg.policy.pretrained_path, {}
    if resume is not None:
        start_step, ckpt = resume
        init_path = ckpt / "pretrained_model"
        optimizer_dirs = {j: ckpt / "training_state" / f"learner_{j}" for j in range(N)}
        logger.info("Resuming from %s (learner step %d)", ckpt, start_step)
    if cfg.learn and start_step >= cfg.online_steps:
        logger.info("%s already finished %d online steps", out, start_step)
        summary_path = out / "online_summary.json"
        return json.loads(summary_path.read_text()) if summary_path.exists() else {"step": start_step}
    init_path = str(init_path) if init_path is not None else None

    started_ray = _start_ray(cfg)
    try:
        ensemble = build_ensemble(policy_cfg, init_path)  # the driver's copy, for checkpoints
        preprocessor, postprocessor = make_processors(ensemble.config, init_path)
        grid_shape = (policy_cfg.map_height, policy_cfg.map_width)
        # The replay writes under output_dir and the buffer holds what the checkpoints are made of:
        # both live on the driver's node, so losing another node of a cluster never loses them.
        driver_node = ray.get_runtime_context().get_node_id()
        replay = make_replay_actor(
            node_id=driver_node,
            root=str(out / "replay"),
            grid_shape=grid_shape,
            num_actors=cfg.num_actors,
            num_agents=N if cfg.learn else 0,
            train_ratio=cfg.train_ratio,
            max_lead_grasps=cfg.max_lead_grasps,
            max_grasps=cfg.max_grasps,
            bootstrap=policy_cfg.bootstrap,
            bootstrap_prob=policy_cfg.bootstrap_prob,
            seed=cfg.seed,
        )
        params = make_parameter_buffer_actor(N, node_id=driver_node)
        grasps_at_start = ray.get(replay.stats.remote())["grasps"]
        for j in range(N):  # the replay paces actors by the learners' steps: tell it where they start
            replay.report_learner_step.remote(j, start_step)

        learners, learner_runs = {}, {}
        if cfg.learn:
            # One learner per agent, or one for the whole ensemble (key 0) with `ensemble_learner`.
            groups = [None] if cfg.ensemble_learner else list(range(N))
            num_gpus, device = _learner_resources(cfg, len(groups))
            offline = {"repo_id": cfg.offline_dataset_repo_id, "root": cfg.offline_dataset_root}
            for key, j in enumerate(groups):
                if j is None:
                    state_path = str(ckpt / "training_state") if resume is not None else None
                else:
                    state_path = str(optimizer_dirs[j]) if j in optimizer_dirs else None
                learners[key] = make_learner_actor(
                    name="uncgrasp_learner" if j is None else f"uncgrasp_learner_{j}",
                    resources=dict(cfg.learner_resources),
                    num_gpus=num_gpus,
                    num_cpus=0.5 if num_gpus == 0 else 0.0,
                    agent=0 if j is None else j,
                    ensemble=j is None,
                    policy_cfg=policy_cfg,
                    init_path=init_path,
                    replay=replay,
                    params=params,
                    batch_size=cfg.batch_size,
                    sync_every=cfg.sync_every,
                    checkpoint_every=cfg.checkpoint_every,
                    start_step=start_step,
                    optimizer_state_path=state_path,
                    offline_dataset=offline,
                    offline_fraction=cfg.offline_fraction,
                    device=device,
                    torch_threads=cfg.learner_threads or cfg.torch_threads,
                    seed=cfg.seed,
                    mixed_precision=cfg.mixed_precision,
                )
                learner_runs[learners[key].run.remote(cfg.online_steps)] = key
        live_view = None
        if cfg.display_data:  # one target (recording id, viewer or file) for the run; each actor logs its own grasps
            from lerobot_uncgrasp.viz.live_view import live_view_target

            live_view = live_view_target(cfg.display_path, cfg.display_ip, cfg.display_port, default_path=out / "live.rrd")
        actors, actor_runs = {}, {}
        for k in range(cfg.num_actors):
            actors[k] = make_grasp_actor(
                name=f"uncgrasp_actor_{k}",
                resources=dict(cfg.actor_resources),
                actor_id=k,
                policy_cfg=policy_cfg,
                init_path=init_path,
                env_cfg=cfg.env,
                replay=replay,
                params=params,
                explore=cfg.explore,
                strategy=cfg.strategy_name,
                scene_seed=cfg.scene_seed,
                torch_threads=cfg.torch_threads,
                policy_step=start_step,
                live_view=live_view.for_actor(k, cfg.num_actors) if live_view is not None else None,
            )
            actor_runs[actors[k].run.remote()] = k

        log = _Logger(out, cfg.tensorboard)
        results = {"learners": {}, "actors": {}}
        restarts = {"learners": 0, "actors": 0}
        failing: dict[tuple[str, int], float] = {}
        t_start = time.time()
        from tqdm import tqdm

        bar = tqdm(total=cfg.online_steps if cfg.learn else cfg.max_grasps, initial=start_step if cfg.learn else grasps_at_start,
                   desc=f"online {cfg.strategy_name}", disable=not cfg.progress, dynamic_ncols=True)
        last_checkpoint_step = start_step
        while learner_runs or actor_runs:
            done, _ = ray.wait(list(learner_runs) + list(actor_runs), num_returns=1, timeout=cfg.log_every_s)
            for ref in done:
                is_learner = ref in learner_runs
                who = learner_runs.pop(ref) if is_learner else actor_runs.pop(ref)
                try:
                    result = ray.get(ref)
                    results["learners" if is_learner else "actors"][who] = result
                except RayActorError as e:  # died (killed, OOM, crash): Ray restarts it; run it again
                    kind = "learners" if is_learner else "actors"
                    if time.time() - failing.get((kind, who), -1e9) > 30.0:  # a new death, not the same restart
                        restarts[kind] += 1
                        logger.warning("%s %d died (%s); Ray restarts it, acting continues with the last weights",
                                       kind[:-1], who, type(e).__name__)
                    failing[(kind, who)] = time.time()
                    time.sleep(0.5)
                    if is_learner:
                        learner_runs[learners[who].run.remote(cfg.online_steps)] = who
                    else:
                        actor_runs[actors[who].run.remote()] = who
            if cfg.learn and not learner_runs:
                replay.stop.remote()  # learners done: the actors finish their grasp and stop
            # checkpoints the learners have all deposited
            while (snap := ray.get(params.take_snapshot.remote())) is not None:
                step, per_agent = snap
                for j, (state, _) in per_agent.items():
                    ensemble.load_agent_state_dict(j, state)
                stats = ray.get(replay.stats.remote())
                save_online_checkpoint(out, step, cfg.online_steps, cfg, ensemble, preprocessor, postprocessor,
                                       {j: o for j, (_, o) in per_agent.items()}, {"grasps": stats["grasps"]})
                last_checkpoint_step = max(last_checkpoint_step, step)
            stats = ray.get(replay.stats.remote())
            pstatus = ray.get(params.status.remote())
            steps = list(stats["learner_steps"].values()) or [0]
            slowest = min(steps)
            new_grasps = stats["grasps"] - grasps_at_start
            values = {
                "grasps": stats["grasps"],
                "ratio": (sum(steps) / len(steps) - start_step) / new_grasps if cfg.learn and new_grasps else float("nan"),
                "success_rate": stats["recent_success_rate"],
                "delta": _exploring_delta(policy_cfg, cfg.explore, slowest),
                "errors": stats["errors"],
            }
            losses = [i.get("loss") for i in pstatus["infos"].values() if "loss" in i]
            if losses:
                values["loss"] = sum(losses) / len(losses)
            recent = {f"diag_{k}": v for k, v in stats["diagnostics_recent"].items()}  # the last 50 decisions
            log.log(slowest, {**values, **recent, "time": time.time() - t_start})
            bar.n = slowest if cfg.learn else stats["grasps"]
            bar.set_postfix({k: (f"{v:.3g}" if isinstance(v, float) else v) for k, v in values.items()}, refresh=True)
        bar.close()

        stats = ray.get(replay.stats.remote())
        ray.get(replay.close.remote())
        wall = time.time() - t_start
        new_grasps = stats["grasps"] - grasps_at_start
        learner_steps = [r.get("step", start_step) - start_step for r in results["learners"].values()]
        summary = {
            "strategy": cfg.strategy_name,
            "grasps": stats["grasps"],
            "grasps_this_session": new_grasps,
            "successes": stats["successes"],
            "grasp_success_rate": stats["successes"] / stats["grasps"] if stats["grasps"] else float("nan"),
            "errors": stats["errors"],
            "learner_step": last_checkpoint_step,
            "wall_s": wall,
            "grasps_per_minute": 60.0 * new_grasps / wall if wall > 0 else float("nan"),
            "achieved_ratio": (sum(learner_steps) / len(learner_steps)) / new_grasps if learner_steps and new_grasps else float("nan"),
            "actor_wait_s": sum(r.get("wait_s", 0.0) for r in results["actors"].values()),
            "actor_act_s": sum(r.get("act_s", 0.0) for r in results["actors"].values()),
            "learner_wait_s": sum(r.get("wait_s", 0.0) for r in results["learners"].values()),
            "learner_train_s": sum(r.get("train_s", 0.0) for r in results["learners"].values()),
            "learner_data_s": sum(r.get("data_s", 0.0) for r in results["learners"].values()),  # of train_s
            "learner_model_s": sum(r.get("model_s", 0.0) for r in results["learners"].values()),  # of train_s
            "restarts": restarts,
            "diagnostics": stats["diagnostics"],  # every decision of the run (replay/diagnostics_actor_*.jsonl)
            "num_actors": cfg.num_actors,
            "ensemble_size": N,
        }
        if cfg.display_data:  # the actors' .rrd files (none when they streamed to a viewer)
            summary["live_view"] = sorted(r["live_view"] for r in results["actors"].values() if r.get("live_view"))
        (out / "online_summary.json").write_text(json.dumps(summary, indent=2))
        logger.info("Online run done: %s", summary)
        return summary
    finally:
        if started_ray:
            ray.shutdown()

