"""What every uncgrasp command line shares with LeRobot's: `--policy.path` loading and start-up."""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

from lerobot.configs import parser
from lerobot.configs.policies import PreTrainedConfig


def policy_config_from_path(path: str) -> PreTrainedConfig:
    """The policy config saved at `--policy.path`, with the `--policy.*` flags (and the config
    file's policy values) on top, as `lerobot-train` and `lerobot-eval` read it."""
    overrides = parser.get_yaml_overrides("policy") + (parser.get_cli_overrides("policy") or [])
    cfg = PreTrainedConfig.from_pretrained(path, cli_overrides=overrides)
    cfg.pretrained_path = Path(path)
    return cfg


def run_command(main: Callable[[], object], bare_flags: tuple[str, ...] = ()) -> None:
    """LeRobot's logging, then `main()`; each of `bare_flags` (e.g. `--quick`) may be typed without `=true`."""
    from lerobot.utils.utils import init_logging

    init_logging()
    sys.argv = [f"{a}=true" if a in bare_flags else a for a in sys.argv]
    main()
