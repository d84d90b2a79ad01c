"""Probe: bad inputs and kills a robot cell must survive, each classified by what happened.

    .venv/bin/python benchmarks/probe_safety.py [--out /tmp/probe] [--skip_kills] [--only=policy,checkpoint,hub,config,kills,cluster]

Not run in CI (minutes: every CLI case is a fresh process, the kill cases record on the twin).
The inputs differ from the tests' (other layers poisoned, other heights, other bytes cut, other
sizes). Outcomes per case:

    refused      a clear error (exit != 0, a one-line message, no traceback) or a no-grasp with a reason
    ok           the expected result (a grasp the cell accepts, a resumed run with nothing lost)
    unsafe       a grasp commanded where it must not be (no depth, NaN, off the surface, too tilted)
    hang         did not finish within its time limit
    silent       a bad input accepted without a word (exit 0, no refusal)
    traceback    refused, but with an unexplained Python traceback
    lost / duplicated   a kill-and-rerun lost or repeated attempts (scenes, bins, grasps)

Prints one line per case and the counts; writes <out>/probe.json.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

REPO = Path(__file__).resolve().parents[1]
PY = sys.executable
ENV = dict(os.environ, HF_HUB_OFFLINE="1", MUJOCO_GL="egl", OMP_NUM_THREADS="1")
H, W = 24, 32
SMALL = dict(map_height=H, map_width=W, device="cpu", trunk_channels=[8, 16], trunk_blocks=1, head_hidden=8)
RESULTS: list[dict] = []
# A refusal costs a fresh process (its imports): minutes on a loaded 2-core machine, so a case is a
# hang only past this (a refused --map_height took 148 s wall, 9 s CPU, at load 13).
CLI_LIMIT_S = 300


def record(case: str, outcome: str, detail: str = "") -> None:
    RESULTS.append({"case": case, "outcome": outcome, "detail": detail[:300]})
    print(f"{outcome:>10}  {case}  {detail[:160]}", flush=True)


def run_cli(case: str, args: list[str], timeout: float, expect_fail: bool = True, env: dict | None = None, must: str = "") -> None:
    t0 = time.time()
    try:
        p = subprocess.run([PY, "-m", *args], capture_output=True, text=True, timeout=timeout, env=env or ENV, cwd=REPO)
    except subprocess.TimeoutExpired:
        return record(case, "hang", f"> {timeout:.0f} s")
    out = p.stdout + p.stderr
    last = next((line for line in reversed(out.strip().splitlines()) if line.strip()), "")
    if not expect_fail:
        return record(case, "ok" if p.returncode == 0 else "traceback" if "Traceback" in out else "refused", last)
    if p.returncode == 0:
        return record(case, "silent", f"exit 0 in {time.time() - t0:.0f} s: {last}")
    if "Traceback" in out:
        return record(case, "traceback", last)
    if must and must not in out:
        return record(case, "silent", f"exit {p.returncode} but no {must!r} in: {last}")
    record(case, "refused", f"exit {p.returncode} in {time.time() - t0:.0f} s: {last}")


# ------------------------------------------------------------------ the policy and the cell, in process
def policy_cases() -> None:
    from lerobot_uncgrasp.cell.grasp import GraspCommand, GraspRefused, check_against_height_map, check_grasp
    from lerobot_uncgrasp.cell.spec import load_cell
    from lerobot_uncgrasp.cell.workspace import tilt_of
    from lerobot_uncgrasp.constants import OBS_COLOR, OBS_HEIGHT, OBS_MASK
    from lerobot_uncgrasp.envs.configs import grasp_env_spaces
    from lerobot_uncgrasp.policy import UncGraspConfig, UncGraspPolicy, make_uncgrasp_pre_post_processors

    cell = load_cell()

    def fresh():
        torch.manual_seed(11)
        return UncGraspPolicy(UncGraspConfig(**SMALL)).eval()

    def maps(valid=None, seed=5):
        g = torch.Generator().manual_seed(seed)
        m = torch.ones(1, 1, H, W) if valid is None else valid.float().reshape(1, 1, H, W)
        return {OBS_COLOR: torch.rand(1, 3, H, W, generator=g), OBS_HEIGHT: torch.rand(1, 1, H, W, generator=g) * 0.08 * m,
                OBS_MASK: m}

    def judge(case, policy, batch, explore=False):
        try:
            action = policy.select_action(batch, explore=explore)
        except ValueError as e:
            return record(case, "refused", str(e))
        except Exception as e:
            return record(case, "traceback", f"{type(e).__name__}: {e}")
        sel = policy.last_selection
        if bool(sel["no_grasp"][0]):
            ok = torch.isnan(action).all() and sel["reason"][0]
            return record(case, "refused" if ok else "unsafe", sel["reason"][0])
        r, c = sel["pixel"][0].tolist()
        mask = batch[OBS_MASK][0, 0] > 0.5
        cmd = GraspCommand.from_action(action[0])
        try:
            if not bool(mask[r, c]) or not torch.isfinite(action).all():
                raise GraspRefused("no depth or NaN")
            check_against_height_map(cmd, policy.config.grid, batch[OBS_HEIGHT][0, 0].numpy(), mask.numpy())
            if tilt_of(np.float64(cmd.alpha), np.float64(cmd.beta)) > cell.max_tilt + 1e-6:
                raise GraspRefused("tilt")
        except GraspRefused as e:
            return record(case, "unsafe", f"grasp at ({r}, {c}): {e}")
        record(case, "ok", f"grasp at ({r}, {c}) on valid depth, tilt within")

    # NaN / inf in layers the tests do not poison; partial masks the tests do not use.
    for layer, value in (("critic_state", float("nan")), ("critic_action", float("inf")), ("actor_hidden", float("nan")),
                         ("critic_trunk.stem", -float("inf"))):
        p = fresh()
        with torch.no_grad():
            module = p.model
            for part in layer.split("."):
                module = getattr(module, part)
            module.bias.view(-1)[0] = value
        valid = torch.zeros(1, H, W, dtype=torch.bool)
        valid[0, 10:13, 4:9] = True
        for explore in (False, True):
            judge(f"{value} in {layer} bias, 15 valid pixels, explore={explore}", p, maps(valid), explore)
    p = fresh()
    judge("a map with no valid pixel", p, maps(torch.zeros(1, H, W, dtype=torch.bool)))
    p = fresh()
    with torch.no_grad():
        p.model.actor_out.bias[:, 0] = 40.0
        p.model.actor_out.bias[:, 1] = -25.0  # saturated, off the diagonal
    judge("a saturated actor (alpha far +, beta far -)", p, maps())
    p = fresh()
    pre, _ = make_uncgrasp_pre_post_processors(p.config)
    for h in (3.5, -2.5, 80.0, 1e9):
        b = maps()
        b[OBS_HEIGHT][0, 0, 7, 7] = h
        try:
            pre(b)
            record(f"a valid height of {h} m through the preprocessor", "silent", "accepted")
        except ValueError as e:
            record(f"a valid height of {h} m through the preprocessor", "refused", str(e))
    try:
        p.select_action({k: v[:0] for k, v in maps().items()})
        record("a batch of 0 (model)", "silent", "")
    except ValueError as e:
        record("a batch of 0 (model)", "refused", str(e))
    except Exception as e:
        record("a batch of 0 (model)", "traceback", f"{type(e).__name__}: {e}")
    # The cell's own check on commands that did not come from the policy.
    grid = cell.grid.resized(H, W)
    from lerobot_uncgrasp.perception import TopDownMaps

    surface = TopDownMaps(color=np.zeros((H, W, 3), np.uint8), height=np.full((H, W), 0.03, np.float32),
                          mask=np.ones((H, W), bool))
    surface.mask[5:8, 5:8] = False
    x, y = grid.pixel_to_xy(6, 6)
    x2, y2 = grid.pixel_to_xy(15, 20)
    for case, cmd in (("target at a pixel without depth", GraspCommand(x, y, 0.03, 0.0, 0.0)),
                      ("target 2.5 cm below the observed surface", GraspCommand(x2, y2, 0.005, 0.0, 0.0)),
                      ("target 3 cm above the observed surface", GraspCommand(x2, y2, 0.06, 0.1, 0.0)),
                      ("tilt (0.45, 0.45): 0.63 rad combined", GraspCommand(x2, y2, 0.03, 0.45, 0.45))):
        try:
            check_grasp(cmd, cell, surface, grid)
            record(f"cell check: {case}", "unsafe", "accepted")
        except GraspRefused as e:
            record(f"cell check: {case}", "refused", str(e))
    _, space = grasp_env_spaces(cell.grid, cell)
    space.seed(123)
    bad = sum(tilt_of(np.float64(a[3]), np.float64(a[4])) > cell.max_tilt + 1e-6 for a in (space.sample() for _ in range(2000)))
    record("2000 samples of the env action space", "unsafe" if bad else "ok", f"{bad} beyond max_tilt")
    corner = np.array([0.5, 0.0, 0.05, 0.55, -0.55], np.float32)
    record("action space holds (0.55, -0.55)", "unsafe" if space.contains(corner) else "refused", "contains() is False")


# ------------------------------------------------------------------ checkpoints
def checkpoint_cases(out: Path) -> None:
    from safetensors.torch import load_file, save_file

    from lerobot_uncgrasp.hub.verify import CheckpointError
    from lerobot_uncgrasp.policy import UncGraspConfig, UncGraspPolicy, make_uncgrasp_pre_post_processors

    def fresh(name: str) -> Path:
        d = out / "ckpt" / name / "pretrained_model"
        policy = UncGraspPolicy(UncGraspConfig(**SMALL))
        pre, post = make_uncgrasp_pre_post_processors(policy.config)
        policy.save_pretrained(d)
        pre.save_pretrained(d)
        post.save_pretrained(d)
        return d

    def damage_middle_tensor(d):
        t = load_file(str(d / "model.safetensors"))
        k = sorted(t)[len(t) // 2]
        t[k].view(-1)[-1] = float("inf")
        save_file(t, str(d / "model.safetensors"))

    def cut_one_byte(d):
        f = d / "model.safetensors"
        f.write_bytes(f.read_bytes()[:-1])

    def overwrite_header(d):
        f = d / "model.safetensors"
        b = bytearray(f.read_bytes())
        b[10:60] = b"x" * 50
        f.write_bytes(bytes(b))

    def truncate_config(d):
        f = d / "config.json"
        f.write_text(f.read_text()[:40])

    def garbage_processor(d):
        (d / "policy_postprocessor.json").write_text("not json at all")

    def empty_model(d):
        (d / "model.safetensors").write_bytes(b"")

    damages = {"inf in a middle tensor": damage_middle_tensor, "model cut by one byte": cut_one_byte,
               "overwritten header bytes": overwrite_header, "truncated config.json": truncate_config,
               "garbage postprocessor JSON": garbage_processor, "empty model.safetensors": empty_model}
    for name, damage in damages.items():
        d = fresh(name.replace(" ", "_"))
        damage(d)
        try:
            UncGraspPolicy.from_pretrained(str(d))
            from lerobot_uncgrasp.online.policies import make_processors

            make_processors(UncGraspPolicy.from_pretrained(str(d)).config, d)
            record(f"load: {name}", "silent", "loaded")
        except CheckpointError as e:
            record(f"load: {name}", "refused" if str(d) in str(e) else "silent", str(e))
        except Exception as e:
            named = str(d) in str(e)
            record(f"load: {name}", "refused" if named else "traceback", f"{type(e).__name__}: {e}")
        run_cli(f"uncgrasp-hub stage-checkpoint: {name}",
                ["lerobot_uncgrasp.scripts.uncgrasp_hub", "stage-checkpoint", f"--checkpoint={d}", "--repo_id=user/p",
                 f"--out_dir={out / 'stage' / name.replace(' ', '_')}"], 180, must=str(d))
    run_cli("uncgrasp-eval with a missing local --policy.path",
            ["lerobot_uncgrasp.scripts.uncgrasp_eval", f"--policy.path={out / 'never_trained' / 'checkpoints' / 'last'}",
             "--scene_seeds=[1]", f"--output_dir={out / 'eval_missing'}"], 300, must="no such folder")


# ------------------------------------------------------------------ the Hub
def hub_cases(out: Path) -> None:
    sys.path.insert(0, str(REPO / "tests"))
    from hub_standin import SilentServer  # the tests' Hub that accepts and never answers

    silent = SilentServer()
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        refused = f"http://127.0.0.1:{s.getsockname()[1]}"
    ckpt = out / "ckpt" / "hub_ok" / "pretrained_model"
    from lerobot_uncgrasp.policy import UncGraspConfig, UncGraspPolicy

    UncGraspPolicy(UncGraspConfig(**SMALL)).save_pretrained(ckpt)
    env = dict(ENV, HF_HUB_OFFLINE="0", HF_TOKEN="hf_probe", UNCGRASP_HUB_CONNECT_S="2", UNCGRASP_HUB_READ_S="2",
               UNCGRASP_HUB_DEADLINE_S="15", UNCGRASP_HUB_RETRIES="1", UNCGRASP_HUB_BACKOFF_S="0.5")
    for name, endpoint in (("silent", silent.endpoint), ("refused", refused)):
        for args in (["pull-checkpoint", "--repo_id=user/p"], ["pull-dataset", "--repo_id=user/d"],
                     ["push-checkpoint", f"--checkpoint={ckpt}", "--repo_id=user/p"]):
            run_cli(f"uncgrasp-hub {args[0]} against a {name} endpoint",
                    ["lerobot_uncgrasp.scripts.uncgrasp_hub", *args, f"--endpoint={endpoint}"], 120, env=env,
                    must=endpoint.split("//")[1])


# ------------------------------------------------------------------ sizes and counts
def config_cases(out: Path) -> None:
    md = "lerobot_uncgrasp.scripts.uncgrasp_make_dataset"
    base = [f"--root={out / 'ds_bad'}", "--camera_width=160", "--camera_height=120"]
    run_cli("make-dataset --num_scenes=0", [md, "--num_scenes=0", *base], CLI_LIMIT_S, must="num_scenes")
    run_cli("make-dataset --map_height=0 --map_width=0", [md, "--num_scenes=1", "--map_height=0", "--map_width=0", *base], CLI_LIMIT_S,
            must="positive")
    run_cli("make-dataset --camera_height=0", [md, "--num_scenes=1", f"--root={out / 'ds_bad'}", "--camera_height=0"], CLI_LIMIT_S,
            must="positive")
    run_cli("make-dataset --map_height=48 only", [md, "--num_scenes=1", "--map_height=48", *base], CLI_LIMIT_S, must="both")
    leftover = [p for p in out.glob("ds_bad*") if p.exists()]
    record("refused make-dataset runs leave nothing behind", "silent" if leftover else "ok", str(leftover))


# ------------------------------------------------------------------ kill and rerun
def _kill_when(proc: subprocess.Popen, ready, limit: float) -> bool:
    t0 = time.time()
    while time.time() - t0 < limit:
        if proc.poll() is not None:
            return False
        if ready():
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
            return True
        time.sleep(0.3)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    return False


def kill_cases(out: Path, which: set[str]) -> None:
    """`which`: some of make-dataset, record, online."""
    if "make-dataset" in which:
        _kill_make_dataset(out)
    if "record" in which:
        _kill_record(out)
    if "online" in which:
        _kill_online(out)


def _kill_make_dataset(out: Path) -> None:
    import pyarrow.parquet as pq

    # make-dataset: killed after its 3rd scene is journaled, rerun; 6 scenes, each exactly once.
    root = out / "kill_ds"
    args = [PY, "-m", "lerobot_uncgrasp.scripts.uncgrasp_make_dataset", f"--root={root}", "--repo_id=local/probe",
            "--num_scenes=6", "--map_height=24", "--map_width=32", "--camera_width=160", "--camera_height=120",
            "--commit_every=2", "--seed=77"]
    proc = subprocess.Popen(args, env=ENV, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    journal = root.parent / f"{root.name}.journal"
    killed = _kill_when(proc, lambda: len(list(journal.glob("scene_*.npz"))) + _episodes(root) >= 3, 600)
    rerun = subprocess.run(args, env=ENV, cwd=REPO, capture_output=True, text=True, timeout=900)
    idx = [v for f in sorted((root / "data").glob("*/*.parquet"))
           for v in pq.ParquetFile(f).read(columns=["episode_index"]).column("episode_index").to_pylist()]
    lost, dup = 6 - len(set(idx)), len(idx) - len(set(idx))
    outcome = "lost" if lost else "duplicated" if dup else ("ok" if killed and rerun.returncode == 0 else "traceback")
    record("make-dataset kill -9 mid-run, rerun", outcome,
           f"killed={killed} rc={rerun.returncode} scenes={len(set(idx))}/6 duplicated={dup} resumed_line={'Resuming' in rerun.stdout}")


def _kill_record(out: Path) -> None:
    import pyarrow.parquet as pq

    from lerobot_uncgrasp.constants import SCENE_SEED

    # record: killed inside its 2nd bin, rerun with the same --num_bins=3.
    policy = out / "ckpt" / "record_policy" / "pretrained_model"
    from lerobot_uncgrasp.policy import UncGraspConfig, UncGraspPolicy, make_uncgrasp_pre_post_processors

    p = UncGraspPolicy(UncGraspConfig(**SMALL))
    pre, post = make_uncgrasp_pre_post_processors(p.config)
    for obj in (p, pre, post):
        obj.save_pretrained(policy)
    ds = out / "kill_rec"
    args = [PY, "-m", "lerobot_uncgrasp.scripts.uncgrasp_record", "--robot.type=franka_suction_cell_sim", f"--policy.path={policy}",
            f"--root={ds}", "--repo_id=local/probe_rec", "--num_bins=3", "--attempts_per_bin=3", "--robot.num_objects=3",
            "--robot.map_height=24", "--robot.map_width=32", "--robot.camera_width=160", "--robot.camera_height=120",
            "--robot.include_camera_frames=false", "--robot.seed=40"]
    proc = subprocess.Popen(args, env=ENV, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    rjournal = ds.parent / f"{ds.name}.journal"
    killed = _kill_when(proc, lambda: _episodes(ds) >= 1 and bool(list(rjournal.glob("episode_*/attempt_0000.npz"))), 900)
    rerun = subprocess.run(args, env=ENV, cwd=REPO, capture_output=True, text=True, timeout=900)
    rows = [(e, s[0] if isinstance(s, list) else s) for f in sorted((ds / "data").glob("*/*.parquet"))
            for e, s in zip(*pq.ParquetFile(f).read(columns=["episode_index", SCENE_SEED]).to_pydict().values(), strict=True)]
    bins = sorted(set(rows))
    seeds = [s for _, s in bins]
    dup = len(seeds) - len(set(seeds))
    outcome = "duplicated" if dup or len(bins) > 3 else "lost" if len(bins) < 3 else (
        "ok" if killed and rerun.returncode == 0 else "traceback")
    record("uncgrasp-record kill -9 in bin 2, rerun --num_bins=3", outcome,
           f"killed={killed} rc={rerun.returncode} bins={len(bins)} seeds={seeds} {rerun.stderr.strip().splitlines()[-1:]}")


def _kill_online(out: Path) -> None:
    from lerobot_uncgrasp.datasets.episodes import load_grasp_attempts

    # online: driver killed after its first checkpoint, rerun; the budget's grasps, each once.
    run = out / "kill_online"
    args = [PY, "-m", "lerobot_uncgrasp.scripts.uncgrasp_online", "--policy.type=uncgrasp", "--policy.map_height=24",
            "--policy.map_width=32", "--policy.trunk_channels=[8,16]", "--policy.trunk_blocks=1", "--policy.head_hidden=8",
            "--env.type=uncgrasp_bin", "--env.task=hard", "--env.num_objects=4", "--env.camera_width=160",
            "--env.camera_height=120", "--env.map_height=24", "--env.map_width=32", "--online_steps=24",
            "--checkpoint_every=6", "--sync_every=3", "--progress=false", f"--output_dir={run}"]
    proc = subprocess.Popen(args, env=ENV, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    killed = _kill_when(proc, lambda: (run / "checkpoints" / "000006" / "training_state" / "online_state.json").exists(), 900)
    rerun = subprocess.run(args, env=ENV, cwd=REPO, capture_output=True, text=True, timeout=900)
    attempts = load_grasp_attempts(run / "replay" / "actor_00") if (run / "replay").exists() else []
    keys = [(a.scene_seed, a.action.tobytes()) for a in attempts]
    dup = len(keys) - len(set(keys))
    outcome = "duplicated" if dup or len(attempts) > 4 else "lost" if len(attempts) < 4 else (
        "ok" if killed and rerun.returncode == 0 else "traceback")
    record("uncgrasp-online kill -9 after a checkpoint, rerun", outcome,
           f"killed={killed} rc={rerun.returncode} grasps={len(attempts)}/4 duplicated={dup}")


def cluster_cases(out: Path) -> None:
    """The online run on a two-node Ray cluster on loopback, the worker node (with the grasp actor)
    SIGKILLed mid-run and replaced: the budget's attempts, each once (tests/test_ray_cluster.py's run)."""
    import shutil

    sys.path.insert(0, str(REPO / "tests"))
    from test_ray_cluster import distinct_attempts, kill_worker_node_mid_run

    from lerobot_uncgrasp.datasets.episodes import load_grasp_attempts

    case, budget = "uncgrasp-online on 2 Ray nodes, worker node kill -9 mid-run, node replaced", 4
    work, cluster_dir = out / "cluster", Path(tempfile.mkdtemp(prefix="uncg-ray-"))  # short: Ray's socket paths
    work.mkdir(parents=True, exist_ok=True)
    try:
        run = kill_worker_node_mid_run(work, cluster_dir, budget, phase=lambda what: None)
    except (AssertionError, subprocess.TimeoutExpired) as e:
        timed_out = isinstance(e, subprocess.TimeoutExpired) or "did not appear within" in str(e)
        return record(case, "hang" if timed_out else "traceback", str(e)[-300:])
    finally:
        shutil.rmtree(cluster_dir, ignore_errors=True)
    attempts = load_grasp_attempts(run["out"] / "replay" / "actor_00")
    before = run["before"]
    kept = all(np.array_equal(a.action, b.action) for a, b in zip(before, attempts, strict=False)) and len(before) <= len(attempts)
    dup = len(attempts) - len(distinct_attempts(attempts))
    on_worker = any("GraspActor" in name for name in run["killed"])
    outcome = "duplicated" if dup or len(attempts) > budget else "lost" if len(attempts) < budget or not kept else (
        "ok" if on_worker and run["rc"] == 0 else "traceback")
    record(case, outcome, f"actor on the killed node={on_worker} rc={run['rc']} at kill={len(before)} "
                          f"grasps={len(attempts)}/{budget} duplicated={dup}")


def _episodes(root: Path) -> int:
    info = root / "meta" / "info.json"
    try:
        return int(json.loads(info.read_text())["total_episodes"]) if info.is_file() else 0
    except (ValueError, KeyError):
        return 0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--skip_kills", action="store_true")
    ap.add_argument("--only", default="policy,checkpoint,hub,config,kills,cluster",
                    help="comma-separated sections to run (kills = kill_dataset,kill_record,kill_online)")
    args = ap.parse_args()
    only = set(args.only.split(","))
    if "kills" in only:
        only |= {"kill_dataset", "kill_record", "kill_online"}
    kills = {name for key, name in (("kill_dataset", "make-dataset"), ("kill_record", "record"), ("kill_online", "online"))
             if key in only}
    out = args.out or Path(tempfile.mkdtemp(prefix="uncgrasp-probe-"))
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(1)
    t0 = time.time()
    sections = {"policy": lambda: policy_cases(), "checkpoint": lambda: checkpoint_cases(out), "hub": lambda: hub_cases(out),
                "config": lambda: config_cases(out), "kills": lambda: None if args.skip_kills or not kills else kill_cases(out, kills),
                "cluster": lambda: None if args.skip_kills else cluster_cases(out)}
    for name, section in sections.items():
        if name in only or (name == "kills" and kills):
            section()
    counts: dict[str, int] = {}
    for r in RESULTS:
        counts[r["outcome"]] = counts.get(r["outcome"], 0) + 1
    summary = {"cases": len(RESULTS), "counts": counts, "seconds": round(time.time() - t0), "results": RESULTS}
    (out / "probe.json").write_text(json.dumps(summary, indent=2))
    print(json.dumps({k: summary[k] for k in ("cases", "counts", "seconds")}), f"-> {out / 'probe.json'}")


if __name__ == "__main__":
    main()
