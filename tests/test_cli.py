"""Every `uncgrasp-*` command: one style (a `@parser.wrap()` entry and `main()` in
`lerobot_uncgrasp.scripts`), `--help` and exit codes (0 on success, non-zero on bad input), and a
flag the user typed is what the command uses, never silently replaced by another setting."""

from __future__ import annotations

import importlib
import json
import sys
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
H, W = 24, 32
TINY_POLICY = dict(map_height=H, map_width=W, device="cpu", trunk_channels=[8, 16], trunk_blocks=1, head_hidden=8)
SCRIPTS = ["uncgrasp_make_dataset", "uncgrasp_online", "uncgrasp_eval", "uncgrasp_ablate", "uncgrasp_record",
           "uncgrasp_calibrate", "uncgrasp_hub", "uncgrasp_demo"]


def exit_code(main, args: list[str]) -> int:
    """Run a console script's `main()` with `args` as the command line; its exit status as the shell sees it."""
    import logging

    argv, handlers = sys.argv, list(logging.getLogger().handlers)
    sys.argv = ["uncgrasp-test", *args]
    try:
        result = main()
    except SystemExit as e:
        return e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    finally:
        sys.argv = argv
        logging.getLogger().handlers = handlers  # main() set up LeRobot's logging on this test's stderr
        forget_config_file_paths()
    assert result is None, "a console script's main() must return None (sys.exit(main()) turns anything else into a failure)"
    return 0


def parsed(config_class, args: list[str]):
    """The config `@parser.wrap()` gives the command for `args` (what its entry would receive)."""
    from lerobot.configs import parser

    seen = []

    def capture(cfg):
        seen.append(cfg)

    capture.__annotations__["cfg"] = config_class
    argv = sys.argv
    sys.argv = ["uncgrasp-test", *args]
    try:
        parser.wrap()(capture)()
    finally:
        sys.argv = argv
        forget_config_file_paths()
    return seen[0]


def forget_config_file_paths() -> None:
    """LeRobot's parser keeps a config file's `policy.path` in module state for `get_path_arg`; one
    process parses once, this test process many times: a later parse must not see this one's path."""
    from lerobot_uncgrasp.datasets.lerobot_adapter import reset_lerobot_parser_state

    reset_lerobot_parser_state()


@pytest.fixture(scope="module")
def tiny_checkpoint(tmp_path_factory):
    from checkpoints import save_untrained_checkpoint

    from lerobot_uncgrasp.policy import UncGraspConfig

    return save_untrained_checkpoint(UncGraspConfig(**TINY_POLICY), tmp_path_factory.mktemp("ckpt") / "pretrained_model")


def test_every_console_script_is_a_scripts_main():
    scripts = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["scripts"]
    assert sorted(scripts) == sorted(m.replace("_", "-") for m in SCRIPTS)
    for name, target in scripts.items():
        module, func = target.split(":")
        assert module == f"lerobot_uncgrasp.scripts.{name.replace('-', '_')}" and func == "main", target
        assert callable(importlib.import_module(module).main)
    on_disk = {p.stem for p in (REPO / "lerobot_uncgrasp" / "scripts").glob("uncgrasp_*.py")}
    assert on_disk == set(SCRIPTS)


@pytest.mark.parametrize("script", SCRIPTS)
def test_help_exits_zero(script, capsys):
    main = importlib.import_module(f"lerobot_uncgrasp.scripts.{script}").main
    assert exit_code(main, ["--help"]) == 0
    assert "usage" in capsys.readouterr().out.lower()


def test_the_policys_help_lists_its_fields():
    """draccus puts each config field's comment through argparse's %-formatting: a stray "% of" there breaks --help."""
    from lerobot_uncgrasp.scripts.uncgrasp_online import main

    assert exit_code(main, ["--policy.type=uncgrasp", "--help"]) == 0


# -- uncgrasp-online --------------------------------------------------------------------------------


def test_online_typed_policy_flags_win_over_the_config_file_and_the_checkpoint(tiny_checkpoint):
    from lerobot_uncgrasp.online.config import OnlineConfig

    config = REPO / "configs" / "online_ucb_epistemic_cosine.json"
    env = [f"--env.map_height={H}", f"--env.map_width={W}"]
    cfg = parsed(OnlineConfig, [f"--config_path={config}", f"--policy.path={tiny_checkpoint}", "--policy.ucb_ratio=2.0",
                                "--policy.uncertainty=total", "--output_dir=/tmp/unused", *env])
    p = cfg.policy
    assert (p.exploration, p.uncertainty, p.ucb_ratio, p.ucb_schedule) == ("ucb", "total", 2.0, "cosine")  # cosine: the file's
    assert cfg.strategy_name == "ucb/total/cosine" and (p.map_height, p.map_width) == (H, W)
    cfg.validate()
    plain = parsed(OnlineConfig, [f"--config_path={config}", f"--policy.path={tiny_checkpoint}", "--output_dir=/tmp/unused", *env])
    assert (plain.policy.uncertainty, plain.policy.ucb_ratio, plain.policy.ucb_schedule) == ("epistemic", 1.0, "cosine")
    assert (plain.policy.actor_lr, plain.policy.critic_lr) == (1e-4, 1e-4)  # the paper's online lr over the checkpoint's 1e-3
    assert cfg.policy.critic_lr == 1e-4
    offline = parsed(OnlineConfig, [f"--config_path={REPO / 'configs' / 'online_offline.json'}",
                                    f"--policy.path={tiny_checkpoint}", "--output_dir=/tmp/unused", *env])
    assert (offline.learn, offline.explore, offline.strategy_name) == (False, False, "greedy")


def test_online_refuses_bad_input_with_exit_code_2(tiny_checkpoint, capsys):
    from lerobot_uncgrasp.scripts.uncgrasp_online import main

    # the env's default maps (96 x 128) are not the policy's: said, not silently changed
    assert exit_code(main, [f"--policy.path={tiny_checkpoint}", "--env.type=uncgrasp_bin", "--output_dir=/tmp/unused"]) == 2
    assert f"--env.map_height={H}" in capsys.readouterr().err
    assert exit_code(main, [f"--policy.path={tiny_checkpoint}", "--policy.uncertainty=both", "--env.type=uncgrasp_bin"]) == 2
    assert "uncertainty must be one of" in capsys.readouterr().err


# -- uncgrasp-eval ----------------------------------------------------------------------------------


def test_eval_keeps_typed_env_and_policy_flags(tiny_checkpoint, capsys):
    from lerobot_uncgrasp.eval.run import UncGraspEvalConfig
    from lerobot_uncgrasp.scripts.uncgrasp_eval import main

    cfg = parsed(UncGraspEvalConfig, [f"--config_path={REPO / 'configs' / 'eval_hard.json'}", f"--policy.path={tiny_checkpoint}",
                                      f"--env.map_height={H}", f"--env.map_width={W}", "--env.num_objects=5",
                                      "--scene_seeds=[900003]", "--output_dir=/tmp/unused"])
    assert (cfg.env.map_height, cfg.env.map_width, cfg.env.num_objects, cfg.scene_seeds) == (H, W, 5, [900003])
    cfg.validate()
    assert exit_code(main, [f"--policy.path={tiny_checkpoint}", "--output_dir=/tmp/unused"]) == 2  # 96 x 128 env
    assert f"--env.map_height={H} --env.map_width={W}" in capsys.readouterr().err
    assert exit_code(main, ["--policy.path=oracle", "--repeats=0", "--output_dir=/tmp/unused"]) == 2


# -- uncgrasp-ablate and the demo -------------------------------------------------------------------


def test_ablate_and_demo_keep_typed_flags_at_either_scale(capsys):
    from lerobot_uncgrasp.demo import DemoConfig
    from lerobot_uncgrasp.eval.ablate import AblateConfig
    from lerobot_uncgrasp.scripts.uncgrasp_ablate import main as ablate_main
    from lerobot_uncgrasp.scripts.uncgrasp_demo import main as demo_main

    quick = parsed(AblateConfig, ["--quick=true", "--online_steps=3000", "--map_height=24", "--map_width=32"])
    assert (quick.online_steps, quick.offline_steps, quick.map_height, quick.map_width) == (3000, 60, 24, 32)
    paper = parsed(AblateConfig, ["--online_steps=48"])
    assert (paper.online_steps, paper.offline_steps, paper.map_height) == (48, 4000, None)
    demo = parsed(DemoConfig, ["--quick=true", "--online_steps=48", "--eval_max_attempts=15"])
    assert (demo.online_steps, demo.eval_max_attempts, demo.checkpoint_every) == (48, 15, 6)
    assert exit_code(ablate_main, ["--experiment=everything"]) == 2
    assert "experiment must be one of" in capsys.readouterr().err
    assert exit_code(ablate_main, ["--map_height=48"]) == 2  # no width
    assert exit_code(demo_main, ["--online_steps=many"]) != 0
    assert exit_code(demo_main, ["--eval_scene_seeds=[]"]) == 2
    assert "eval_scene_seeds is empty" in capsys.readouterr().err


# -- uncgrasp-make-dataset --------------------------------------------------------------------------


def test_make_dataset_keeps_typed_map_size_and_refuses_bad_input(tmp_path, capsys):
    from lerobot_uncgrasp.datasets.make_dataset import MakeDatasetConfig
    from lerobot_uncgrasp.scripts.uncgrasp_make_dataset import main

    cfg = parsed(MakeDatasetConfig, [f"--config_path={REPO / 'configs' / 'make_dataset.json'}", "--map_height=24",
                                     "--map_width=32", f"--root={tmp_path}"])
    assert (cfg.map_height, cfg.map_width, cfg.root) == (24, 32, str(tmp_path))
    assert exit_code(main, ["--num_scenes=-1", f"--root={tmp_path}"]) == 2
    assert "num_scenes must be at least 1" in capsys.readouterr().err
    assert exit_code(main, ["--grid_height=24"]) == 2  # the old name is gone, not silently ignored


# -- uncgrasp-record --------------------------------------------------------------------------------


def _twin_flags(tmp_path) -> list[str]:
    import shutil

    from lerobot_uncgrasp.cell.spec import load_cell

    cell = tmp_path / "cell"
    shutil.copytree(load_cell().directory, cell)
    return ["--robot.type=franka_suction_cell_sim", f"--robot.cell={cell}", f"--robot.map_height={H}", f"--robot.map_width={W}",
            "--robot.num_objects=2", "--robot.camera_width=160", "--robot.camera_height=120",
            "--robot.include_camera_frames=false", f"--robot.calibration_dir={tmp_path / 'calib'}"]


def test_record_on_the_twin_with_typed_policy_flags_exits_zero(tiny_checkpoint, tmp_path, capsys):
    from lerobot.datasets import LeRobotDataset

    from lerobot_uncgrasp.robot.record import RecordGraspsConfig
    from lerobot_uncgrasp.scripts.uncgrasp_record import main

    flags = [*_twin_flags(tmp_path), f"--policy.path={tiny_checkpoint}", "--policy.exploration=ucb",
             "--policy.uncertainty=aleatoric", "--policy.ucb_ratio=2.0", "--repo_id=local/test",
             f"--root={tmp_path / 'ds'}", "--attempts_per_bin=1"]
    cfg = parsed(RecordGraspsConfig, flags)
    assert (cfg.policy.uncertainty, cfg.policy.ucb_ratio, cfg.policy_path) == ("aleatoric", 2.0, str(tiny_checkpoint))
    assert exit_code(main, flags) == 0  # it used to exit 1 after a successful recording
    ds = LeRobotDataset("local/test", root=tmp_path / "ds")
    assert ds.num_episodes == 1 and ds[0]["task"] == "ucb/aleatoric/fixed"
    assert float(ds[0]["grasp.ucb_ratio"]) == pytest.approx(2.0)  # the typed delta, fixed schedule
    assert exit_code(main, [*_twin_flags(tmp_path / "b"), f"--policy.path={tiny_checkpoint}", "--num_bins=0"]) == 2
    assert "num_bins" in capsys.readouterr().err


# -- uncgrasp-calibrate -----------------------------------------------------------------------------


def test_calibrate_takes_its_command_first_or_as_a_flag(tmp_path, capsys):
    from lerobot_uncgrasp.scripts.uncgrasp_calibrate import CalibrateConfig, main

    cfg = parsed(CalibrateConfig, ["--command=empty-bin", "--frames=3", "--cell=franka_suction_cell"])
    assert (cfg.command, cfg.frames, cfg.sim) == ("empty-bin", 3, False)
    out = tmp_path / "typed_name.png"
    assert exit_code(main, ["board", f"--out={out}"]) == 0 and out.is_file()
    assert exit_code(main, ["--command=board", f"--out={tmp_path / 'b.png'}"]) == 0
    assert exit_code(main, ["tune"]) == 2
    assert "board, hand-eye, empty-bin" in capsys.readouterr().err
    assert exit_code(main, ["hand-eye", "--sim"]) == 2


# -- uncgrasp-hub -----------------------------------------------------------------------------------


def test_hub_stages_a_checkpoint_under_the_typed_repo_id(tiny_checkpoint, tmp_path, capsys):
    from lerobot_uncgrasp.scripts.uncgrasp_hub import HubConfig, main

    cfg = parsed(HubConfig, ["--command=sync", "--datasets={/data/a: user/a}", "--every_min=0.5"])
    assert cfg.datasets == {"/data/a": "user/a"} and cfg.every_min == 0.5
    out = tmp_path / "stage"
    assert exit_code(main, ["stage-checkpoint", f"--checkpoint={tiny_checkpoint}", "--repo_id=user/typed", f"--out_dir={out}"]) == 0
    assert "user/typed" in (out / "README.md").read_text()
    assert exit_code(main, ["sync"]) == 2
    assert "needs --datasets" in capsys.readouterr().err
    assert exit_code(main, ["stage-dataset", f"--root={tmp_path / 'none'}", "--repo_id=u/d", f"--out_dir={tmp_path / 'o'}"]) == 1


def test_a_config_file_policy_section_without_path_is_not_dropped_silently(tiny_checkpoint, tmp_path, capsys):
    """--policy.path would replace the section's policy (its ucb_ratio=3 with it): refused instead."""
    from lerobot_uncgrasp.scripts.uncgrasp_online import main

    config = tmp_path / "online.json"
    config.write_text(json.dumps({"policy": {"type": "uncgrasp", "ucb_ratio": 3.0}}))
    assert exit_code(main, [f"--config_path={config}", f"--policy.path={tiny_checkpoint}"]) == 2
    assert "put the path into that section" in capsys.readouterr().err
