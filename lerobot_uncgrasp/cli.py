"""What every uncgrasp command line shares with LeRobot's: `--policy.path` loading and start-up.

The commands themselves are in `lerobot_uncgrasp.scripts` (one module per `uncgrasp-*` command, each
an `@parser.wrap()` entry and a `main()`, as LeRobot's `lerobot.scripts`).
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from lerobot.configs import parser
from lerobot.configs.policies import PreTrainedConfig

BAD_INPUT_EXIT_CODE = 2  # as argparse: the command line (or a config file) was wrong


def policy_config_from_path(path: str) -> PreTrainedConfig:
    """The policy config saved at `--policy.path`, with the `--policy.*` flags (and the config
    file's policy values) on top, as `lerobot-train` and `lerobot-eval` read it. A Hub repo id is
    downloaded first (a shipped one falls back to its shipped copy when the Hub cannot serve it), and
    `pretrained_path` is the local folder, so everything downstream loads from disk."""
    from lerobot_uncgrasp.hub.transfer import resolve_pretrained
    from lerobot_uncgrasp.hub.verify import check_local_path

    check_local_path(path)  # a missing local folder, reported as such (not as a bad Hub repo id)
    folder = resolve_pretrained(path, revision=parser.get_pretrained_revision("policy"))
    overrides = parser.get_yaml_overrides("policy") + (parser.get_cli_overrides("policy") or [])
    cfg = PreTrainedConfig.from_pretrained(folder, cli_overrides=overrides)
    cfg.pretrained_path = Path(folder)
    return cfg


def _refuse(error: BaseException) -> None:
    print(f"error: {error}", file=sys.stderr)
    raise SystemExit(BAD_INPUT_EXIT_CODE) from None


def _first_value_error(error: BaseException) -> BaseException:
    """What a config's own check raised, under draccus's "Couldn't instantiate" wrappers."""
    seen = error
    while seen is not None:
        if isinstance(seen, ValueError):
            return seen
        seen = seen.__cause__ or seen.__context__
    return error


@contextmanager
def bad_input() -> Iterator[None]:
    """A ValueError inside (a config's check, before any work starts) ends the command with its message
    and exit code 2, without a traceback: the input was wrong, not the code."""
    try:
        yield
    except ValueError as e:
        _refuse(e)


def run_command(entry: Callable[[], object], bare_flags: tuple[str, ...] = (), subcommands: bool = False) -> None:
    """LeRobot's logging, then the `@parser.wrap()` entry; each of `bare_flags` (e.g. `--quick`) may
    be typed without `=true`; with `subcommands`, a first word that is not a flag is the `--command=`
    choice (`uncgrasp-hub pull-checkpoint ...` is `uncgrasp-hub --command=pull-checkpoint ...`).
    Exits 0 when the entry returns; 2 (with the message) when the flags or the config file do not
    parse or a config refuses them; 1 with the traceback when the run fails."""
    import draccus
    from lerobot.utils.utils import init_logging

    init_logging()
    args = [f"{a}=true" if a in bare_flags else a for a in sys.argv[1:]]
    if subcommands and args and not args[0].startswith("-"):
        args[0] = f"--command={args[0]}"
    sys.argv = [sys.argv[0], *args]
    try:
        entry()
    except draccus.utils.ParsingError as e:
        _refuse(_first_value_error(e))
