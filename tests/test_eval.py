"""The evaluation protocol: metrics by hand, the references and a checkpoint on the same tiny scene,
files written (metrics.json, CSV, PNG, map figures), learning curves, the CLI."""

import csv
import json
import os
import platform
import subprocess
import sys

import numpy as np
import pytest
import torch

from lerobot_uncgrasp.eval.metrics import EpisodeResult, aggregate
from lerobot_uncgrasp.eval.plots import normalise
from lerobot_uncgrasp.reproducibility import CPU_KERNEL_CAPS, CPU_KERNELS_ENV, X86_64

TINY_ENV = dict(task="hard", num_objects=4, max_attempts=3, camera_width=160, camera_height=120, map_height=24, map_width=32)


def test_aggregate_by_hand():
    a = EpisodeResult(scene_seed=1, repeat=0, attempts=4, successes=3, objects_total=4, objects_remaining=1)
    b = EpisodeResult(scene_seed=2, repeat=0, attempts=2, successes=1, objects_total=5, objects_remaining=4)
    m = aggregate([a, b])
    assert m["grasp_success_rate"] == pytest.approx((0.75 + 0.5) / 2)
    assert m["grasp_success_rate_std"] == pytest.approx(0.125)
    assert m["clearing_rate"] == pytest.approx((3 / 4 + 1 / 5) / 2)
    assert m["pooled_grasp_success_rate"] == pytest.approx(4 / 6)
    assert (m["attempts"], m["successes"], m["objects_total"], m["objects_removed"], m["episodes"]) == (6, 4, 9, 4, 2)
    with pytest.raises(ValueError):
        aggregate([])


def test_a_paired_difference_takes_the_same_scenes_and_only_those():
    from lerobot_uncgrasp.eval.metrics import ci95, paired_difference

    def run(rates: dict[int, tuple[int, int]]) -> dict:
        return aggregate([EpisodeResult(scene_seed=s, repeat=0, attempts=a, successes=k, objects_total=4, objects_remaining=4 - k)
                          for s, (a, k) in rates.items()])

    before = run({1: (4, 1), 2: (4, 2), 3: (4, 4)})
    after = run({2: (4, 3), 1: (4, 4), 9: (4, 0)})  # scene 3 not run, scene 9 not run before: neither pairs
    mean, half, pairs = paired_difference(before, after)
    assert pairs == 2 and mean == pytest.approx((0.75 + 0.25) / 2) and half == pytest.approx(ci95([0.75, 0.25]))
    assert paired_difference(before, run({5: (4, 1)}))[2] == 0
    # Repeats of a scene (other camera noise) are averaged before pairing: one difference per scene.
    repeated = aggregate([EpisodeResult(scene_seed=s, repeat=r, attempts=4, successes=k, objects_total=4, objects_remaining=4 - k)
                          for s, r, k in ((1, 0, 4), (1, 1, 2), (2, 0, 3), (2, 1, 3))])
    assert repeated["scenes"] == 2 and repeated["episodes"] == 4
    mean, half, pairs = paired_difference(before, repeated)
    assert pairs == 2 and mean == pytest.approx((0.5 + 0.25) / 2) and half == pytest.approx(ci95([0.5, 0.25]))


def test_saved_episodes_come_from_the_pickles_or_else_from_the_rows_a_report_keeps(tmp_path):
    import pickle

    from lerobot_uncgrasp.eval.metrics import saved_episodes

    episodes = [EpisodeResult(scene_seed=s, repeat=0, attempts=4, successes=k, objects_total=4, objects_remaining=4 - k)
                for s, k in ((7, 1), (3, 4))]
    full, kept = tmp_path / "full", tmp_path / "kept"
    (full / "episodes").mkdir(parents=True)
    kept.mkdir()
    for e in episodes:
        (full / "episodes" / f"{e.scene_seed}.pkl").write_bytes(pickle.dumps(e))
    (kept / "metrics.json").write_text(json.dumps(aggregate(episodes)))
    from_pickles, from_rows = saved_episodes(full), saved_episodes(kept)
    assert sorted(from_pickles) == sorted(from_rows) == [3, 7]
    assert isinstance(from_pickles[7], EpisodeResult) and not hasattr(from_rows[7], "attempt_classes")
    assert [from_rows[s].grasp_success_rate for s in (3, 7)] == [from_pickles[s].grasp_success_rate for s in (3, 7)] == [1.0, 0.25]
    assert saved_episodes(tmp_path / "absent") == {}


def test_per_class_and_calibration_by_hand():
    from lerobot_uncgrasp.eval.metrics import ci95

    a = EpisodeResult(scene_seed=1, repeat=0, attempts=3, successes=2, objects_total=3, objects_remaining=1, objects_picked=2,
                      outcomes=[1, 0, 1], attempt_classes=["curved", "transparent", ""],
                      objects_total_by_class={"curved": 2, "transparent": 1}, objects_picked_by_class={"curved": 2},
                      predicted_load=[0.2, float("inf"), 0.6], predicted_hold=[True, False, True])
    b = EpisodeResult(scene_seed=2, repeat=0, attempts=2, successes=1, objects_total=2, objects_remaining=0, objects_picked=1,
                      outcomes=[0, 1], attempt_classes=["curved", "curved"], objects_total_by_class={"curved": 2},
                      objects_picked_by_class={"curved": 1}, predicted_load=[0.8, 0.1], predicted_hold=[True, True])
    m = aggregate([a, b])
    assert b.objects_removed == 1  # picked, not total - remaining: one object left the bin otherwise
    curved, clear, none = m["per_class"]["curved"], m["per_class"]["transparent"], m["per_class"]["none"]
    assert (curved["attempts"], curved["successes"], curved["objects_total"], curved["objects_removed"]) == (3, 2, 4, 3)
    assert curved["grasp_success_rate"] == pytest.approx((1.0 + 0.5) / 2) and curved["clearing_rate"] == pytest.approx(0.75)
    assert (clear["attempts"], clear["successes"], clear["clearing_rate"]) == (1, 0, 0.0)
    assert none["attempts"] == 1 and none["successes"] == 1
    assert curved["grasp_success_rate_ci95"] == pytest.approx(ci95([1.0, 0.5]))
    assert ci95([1.0, 0.5]) == pytest.approx(12.706 * 0.25 / 1.0, rel=1e-3)  # t(0.975, 1) * s / sqrt(n)
    cal = m["calibration"]
    assert cal["predicted_hold"] == {"attempts": 4, "successes": 3, "success_rate": 0.75}
    assert cal["no_seal_predicted"]["attempts"] == 1 and cal["no_seal_predicted"]["successes"] == 0
    assert [b["attempts"] for b in cal["by_predicted_load"]] == [2, 0, 1, 1, 0]  # no seal (inf) is its own row
    assert "per_class" not in aggregate([EpisodeResult(scene_seed=3, repeat=0, attempts=1, outcomes=[0], attempt_classes=[""])])


def test_failure_verdicts_count_by_kind_per_class():
    from lerobot_uncgrasp.eval.metrics import failure_verdict

    assert failure_verdict(True, "whatever") == "held"
    assert failure_verdict(False, "tore off during the lift (peak load 1.31 of the vacuum's hold)") == "tore off during the lift"
    assert failure_verdict(False, "approach 36 deg off the surface normal") == failure_verdict(False, "approach 41 deg off the surface normal")
    assert failure_verdict(False, None) == ""
    assert failure_verdict(False, "rim overhangs the surface (an edge or a gap under the lip)") == (
        "rim overhangs the surface (an edge or a gap under the lip)")
    a = EpisodeResult(scene_seed=1, repeat=0, attempts=4, successes=1, outcomes=[1, 0, 0, 0],
                      attempt_classes=["curved", "curved", "", "curved"],
                      attempt_verdicts=["held", "rim overhangs the surface", "lip lands on the bin", "rim overhangs the surface"])
    b = EpisodeResult(scene_seed=2, repeat=0, attempts=1, outcomes=[0], attempt_classes=["irregular"], attempt_verdicts=[""])
    m = aggregate([a, b])
    assert m["verdicts_by_class"] == {"curved": {"rim overhangs the surface": 2, "held": 1}, "none": {"lip lands on the bin": 1}}
    assert list(m["verdicts_by_class"]["curved"]) == ["rim overhangs the surface", "held"]  # most frequent first
    assert "attempt_verdicts" not in a.row()
    assert "verdicts_by_class" not in aggregate([b])


def test_normalise_ignores_invalid_pixels():
    m = np.array([[1.0, 3.0], [100.0, 2.0]])
    mask = np.array([[True, True], [False, True]])
    n = normalise(m, mask)
    assert n[0, 0] == 0.0 and n[0, 1] == 1.0 and n[1, 0] == 0.0 and n[1, 1] == pytest.approx(0.5)


@pytest.fixture(scope="module")
def tiny_checkpoint(tmp_path_factory):
    from lerobot_uncgrasp.policy.configuration_uncgrasp import UncGraspConfig
    from lerobot_uncgrasp.policy.modeling_uncgrasp import UncGraspPolicy
    from lerobot_uncgrasp.policy.processor_uncgrasp import make_uncgrasp_pre_post_processors

    path = tmp_path_factory.mktemp("ckpt") / "checkpoints" / "000012" / "pretrained_model"
    cfg = UncGraspConfig(map_height=24, map_width=32, trunk_channels=[8, 16], trunk_blocks=1, head_hidden=8)
    UncGraspPolicy(cfg).save_pretrained(path)
    for p in make_uncgrasp_pre_post_processors(cfg):
        p.save_pretrained(path)
    return path


def test_methods_face_the_same_scene_and_write_their_files(tmp_path, tiny_checkpoint):
    from lerobot_uncgrasp.envs.configs import UncGraspBinEnvConfig
    from lerobot_uncgrasp.eval.run import evaluate, evaluate_curve

    env = UncGraspBinEnvConfig(**TINY_ENV)
    results = {}
    for method in ("oracle", "random", "labels", str(tiny_checkpoint)):
        out = tmp_path / os.path.basename(method)
        results[method] = m = evaluate(method, env, [900_001], out, map_scenes=1, progress=False)
        assert 0.0 <= m["grasp_success_rate"] <= 1.0 and 0.0 <= m["clearing_rate"] <= 1.0
        assert 1 <= m["attempts"] <= 3 and m["objects_total"] == m["per_episode"][0]["objects_total"]
        # Per object class: every attempt and every object of the bin is counted once.
        per_class = m["per_class"]
        assert sum(c["objects_total"] for c in per_class.values()) == m["objects_total"]
        assert sum(c["attempts"] for c in per_class.values()) == m["attempts"]  # "none": aimed at no object
        assert sum(c["successes"] for c in per_class.values()) == m["successes"]
        assert (out / "per_class.png").stat().st_size > 0
        # Every attempt has the twin's verdict: held exactly as often as the grasps succeeded.
        verdicts = m["verdicts_by_class"]
        assert sum(sum(v.values()) for v in verdicts.values()) == m["attempts"]
        assert sum(v.get("held", 0) for v in verdicts.values()) == m["successes"]
        written = json.loads((out / "metrics.json").read_text())
        assert written["attempts"] == m["attempts"]
        # What the episodes of a learned policy depend on besides the code (torch's CPU kernels).
        assert written["environment"]["torch"] == torch.__version__
        assert written["environment"]["torch_cpu_capability"] == torch.backends.cpu.get_cpu_capability()
        with open(out / "episodes.csv") as f:
            assert len(list(csv.DictReader(f))) == 1
        assert (out / "episodes.png").stat().st_size > 0
    assert len({m["objects_total"] for m in results.values()}) == 1  # the same arrangement for everyone
    assert "calibration" in results["oracle"] and "calibration" not in results["labels"]
    assert results["oracle"]["calibration"]["predicted_hold"]["attempts"] + results["oracle"]["calibration"][
        "predicted_no_hold"]["attempts"] == results["oracle"]["attempts"]
    assert results[str(tiny_checkpoint)]["method"] == "step 12"
    assert list((tmp_path / "pretrained_model" / "maps").glob("*.png"))  # reward + uncertainty maps
    rows = evaluate_curve([(12, str(tiny_checkpoint))], env, [900_001], tmp_path / "curve", progress=False)
    assert rows[0]["step"] == 12 and (tmp_path / "curve" / "curve.png").exists() and (tmp_path / "curve" / "curve.csv").exists()
    # Side by side in worker processes (the demo's evaluation pool): the same episodes, the same rows.
    from lerobot_uncgrasp.eval.pipeline import evaluation_pool

    with evaluation_pool(2) as pool:
        side_by_side = evaluate_curve([(6, str(tiny_checkpoint)), (12, str(tiny_checkpoint))], env, [900_001],
                                      tmp_path / "curve_pool", progress=False, executor=pool)
    assert [r["step"] for r in side_by_side] == [6, 12]
    for row in side_by_side:
        assert {k: row[k] for k in ("attempts", "successes", "objects_removed")} == {
            k: rows[0][k] for k in ("attempts", "successes", "objects_removed")}


def test_a_greedy_policys_repeats_are_the_same_bins_under_other_camera_noise(tiny_checkpoint):
    from lerobot_uncgrasp.envs.configs import UncGraspBinEnvConfig
    from lerobot_uncgrasp.eval.run import make_grasper, run_episodes

    env = UncGraspBinEnvConfig(**TINY_ENV)
    grasper = make_grasper(str(tiny_checkpoint))
    episodes = run_episodes(grasper, env, [900_001, 900_002], repeats=3, progress=False)
    assert [(e.scene_seed, e.repeat) for e in episodes] == [(s, r) for s in (900_001, 900_002) for r in range(3)]
    assert len({e.objects_total for e in episodes if e.scene_seed == 900_001}) == 1  # the same bin each time
    # A split evaluation (one repeat per job) gives the same episodes as the whole one.
    again = run_episodes(grasper, env, [900_001], repeats=1, progress=False, first_repeat=2)[0]
    assert (again.repeat, again.attempts, again.outcomes, again.attempt_classes) == (
        2, episodes[2].attempts, episodes[2].outcomes, episodes[2].attempt_classes)
    # Repeat 0 sees the scene's own noise stream: what a one-repeat evaluation saw before repeats had their own.
    first = run_episodes(grasper, env, [900_001], progress=False)[0]
    assert (first.attempts, first.outcomes) == (episodes[0].attempts, episodes[0].outcomes)


def test_cli_evaluates_the_oracle(tmp_path):
    out = tmp_path / "oracle"
    cmd = [sys.executable, "-m", "lerobot_uncgrasp.scripts.uncgrasp_eval", "--policy.path=oracle", "--scene_seeds=[900002]",
           *[f"--env.{k}={v}" for k, v in TINY_ENV.items()], f"--output_dir={out}", "--progress=false"]
    done = subprocess.run(cmd, env=dict(os.environ, HF_HUB_OFFLINE="1", MUJOCO_GL="egl"), capture_output=True,
                          text=True, timeout=240)
    assert done.returncode == 0, done.stderr[-3000:]
    m = json.loads((out / "metrics.json").read_text())
    assert m["method"] == "oracle" and m["scene_seeds"] == [900002] and m["task"] == "hard"
    assert {"grasp_success_rate", "clearing_rate", "attempts", "objects_total", "grasp_success_rate_std"} <= set(m)


def test_overriding_one_env_flag_keeps_the_protocols_hard_scenes():
    """draccus builds `env` from the class defaults once any --env.* flag is given: those defaults
    must be the protocol's (17 hard objects, 25 attempts), not a training bin."""
    import draccus

    from lerobot_uncgrasp.eval.run import UncGraspEvalConfig

    cfg = draccus.parse(UncGraspEvalConfig, args=["--env.camera_width=320", "--policy_path=oracle", "--output_dir=/tmp/x"])
    assert (cfg.env.task, cfg.env.num_objects, cfg.env.max_attempts, cfg.env.camera_width) == ("hard", 17, 25, 320)


def test_ablation_online_runs_learn_at_the_papers_lr_over_the_checkpoints(tiny_checkpoint):
    """The offline recipe trains at 1e-3; the ablation's online runs at the paper's 1e-4 (docs/results/online_lr),
    applied over the checkpoint's config as run_online_strategy applies its policy overrides."""
    from lerobot.configs.policies import PreTrainedConfig

    from lerobot_uncgrasp.eval.ablate import AblateConfig

    loaded = PreTrainedConfig.from_pretrained(str(tiny_checkpoint))
    online = PreTrainedConfig.from_pretrained(str(tiny_checkpoint), cli_overrides=AblateConfig().online_policy_overrides)
    assert (loaded.actor_lr, loaded.critic_lr) == (1e-3, 1e-3)
    assert (online.actor_lr, online.critic_lr) == (1e-4, 1e-4) and online.temperature_lr == loaded.temperature_lr
    assert AblateConfig(online_lr=None).online_policy_overrides == []  # the checkpoint's own


def test_ablation_quick_keeps_what_the_user_set_and_tables_report_percent(tmp_path):
    from lerobot_uncgrasp.eval.ablate import UNCERTAINTY_METHODS, AblateConfig
    from lerobot_uncgrasp.eval.pipeline import evaluated_with, method_name, write_comparison
    from lerobot_uncgrasp.eval.run import default_eval_env

    quick = AblateConfig(experiment="data", quick=True, online_steps=96)
    assert quick.online_steps == 96 and quick.offline_steps == 60 and quick.map_height == 48  # user's value kept
    assert AblateConfig(quick=True, online_steps=3000).online_steps == 3000  # even one equal to the paper's
    assert AblateConfig().online_steps == 3000 and AblateConfig().offline_steps == 4000  # the paper's scale
    assert method_name(*UNCERTAINTY_METHODS[0]) == "epistemic adaptive"  # the paper's method runs first
    with pytest.raises(ValueError, match="experiment"):
        AblateConfig(experiment="everything")
    stored = {"scene_seeds": [900001, 900002], "repeats": 1, "num_objects": 17, "max_attempts": 25}
    assert evaluated_with(stored, default_eval_env(), AblateConfig().eval_scene_seeds, AblateConfig().eval_repeats)
    assert not evaluated_with(stored, default_eval_env(), [900001, 900002, 900003], 1)  # evaluated again
    finals = {"offline": {"grasp_success_rate": 0.25, "clearing_rate": 0.5, "attempts": 40},
              "epistemic adaptive": {"grasp_success_rate": 0.5, "clearing_rate": 0.75, "attempts": 30}}
    curves = {"epistemic adaptive": [{"step": 0, "grasp_success_rate": 0.25, "clearing_rate": 0.5},
                                     {"step": 500, "grasp_success_rate": 0.5, "clearing_rate": 0.75}]}
    table = write_comparison(tmp_path, finals, curves, "t")
    lines = table.splitlines()
    assert lines[2].startswith("| offline | 25.0 |") and lines[3].startswith("| epistemic adaptive | 50.0 |")
    assert (tmp_path / "final.png").stat().st_size > 0 and (tmp_path / "curves.png").stat().st_size > 0
    assert json.loads((tmp_path / "results.json").read_text())["final"]["offline"]["attempts"] == 40


def test_oracle_stops_after_two_blind_presses_in_a_row(monkeypatch):
    """When nothing is predicted to seal the oracle presses a screened point; a third such press in a
    row is refused (no grasp), and a predicted seal in between starts the count again. The oracle's
    search is replaced by a scripted sequence of its own candidate type (only the counting is tested
    here; the search itself runs on real scenes in test_sim and test_twin_objects)."""
    from lerobot_uncgrasp.eval import run
    from lerobot_uncgrasp.sim import oracle as oracle_module
    from lerobot_uncgrasp.sim.suction import SealResult

    def candidate(sealed: bool):
        seal = SealResult(True, "") if sealed else SealResult(False, "rim overhangs the surface")
        return oracle_module.OracleCandidate(np.zeros(5, np.float32), "obj", seal, 0.1 if sealed else float("inf"), 0, 0.05)

    script = iter([False, False, True, False, False, False])
    monkeypatch.setattr("lerobot_uncgrasp.sim.oracle_action",
                        lambda scene, return_all=False: (np.zeros(5, np.float32), (c := candidate(next(script))), [c]))
    grasper = run.OracleGrasper()
    grasper.new_episode()
    env = type("Env", (), {"unwrapped": type("U", (), {"scene": None})()})()
    acted = [grasper.act(env) is not None for _ in range(6)]
    assert acted == [True, True, True, True, True, False]


def test_an_online_run_gets_the_method_and_the_policy_overrides_over_the_checkpoints_config(tmp_path, tiny_checkpoint, monkeypatch):
    """`run_online_strategy(policy_overrides=...)` reaches the learners' policy config (it once was dropped, so a
    run asked for lr 1e-4 trained at the checkpoint's lr); the online loop itself is tested in test_online_run.py."""
    import lerobot_uncgrasp.online.run as online_run
    from lerobot_uncgrasp.envs.configs import UncGraspBinEnvConfig
    from lerobot_uncgrasp.eval.pipeline import run_online_strategy

    seen = {}
    monkeypatch.setattr(online_run, "run_online", lambda cfg: seen.setdefault("cfg", cfg) and {})
    run_online_strategy(tmp_path / "run", tiny_checkpoint, UncGraspBinEnvConfig(**TINY_ENV), "ucb", "aleatoric", "cosine",
                        online_steps=30, checkpoint_every=10, policy_overrides=["--actor_lr=0.0001", "--critic_lr=0.0002"])
    policy = seen["cfg"].policy
    assert (policy.actor_lr, policy.critic_lr) == (1e-4, 2e-4)
    assert (policy.exploration, policy.uncertainty, policy.ucb_schedule, policy.ucb_schedule_steps) == ("ucb", "aleatoric", "cosine", 30)
    assert (policy.trunk_channels, policy.trunk_blocks) == ([8, 16], 1)  # the rest is the checkpoint's


@pytest.mark.skipif(platform.machine() not in X86_64, reason="the kernel caps are x86-64 instruction sets")
def test_uncgrasp_caps_torchs_cpu_kernels_at_avx2_unless_the_user_chose_them():
    """An AVX-512 machine's kernels round differently from an AVX2 one's and the episodes part ways
    (docs/results/cpu_kernels): LeRobot's plugin discovery imports uncgrasp before any forward pass, and
    that caps them; variables the user set stay."""
    probe = ("import os, torch; from lerobot.utils.import_utils import register_third_party_plugins; "
             "register_third_party_plugins(); "
             "print(torch.backends.cpu.get_cpu_capability(), os.environ.get('ONEDNN_MAX_CPU_ISA'))")
    unset = {k: v for k, v in os.environ.items() if k not in CPU_KERNEL_CAPS and k != CPU_KERNELS_ENV}

    def kernels(env: dict) -> list[str]:
        done = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr[-2000:]
        return done.stdout.split()[-2:]

    native = subprocess.run([sys.executable, "-c", "import torch; print(torch.backends.cpu.get_cpu_capability())"],
                            env=unset, capture_output=True, text=True, timeout=120).stdout.split()[-1]
    assert kernels(unset) == ["AVX2", "AVX2"]
    assert kernels(dict(unset, **{CPU_KERNELS_ENV: "native"})) == [native, "None"]
    assert kernels(dict(unset, ONEDNN_MAX_CPU_ISA="ALL"))[1] == "ALL"  # what the user set stays
