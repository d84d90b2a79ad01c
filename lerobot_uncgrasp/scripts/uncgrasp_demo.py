"""`uncgrasp-demo` (`make demo`): the whole loop at small scale on the twin (`lerobot_uncgrasp.demo`).

    uncgrasp-demo --output_dir=outputs/demo [--quick]
"""

from pathlib import Path

from lerobot.configs import parser

from lerobot_uncgrasp.cli import run_command
from lerobot_uncgrasp.demo import DemoConfig, run_demo


@parser.wrap()
def demo(cfg: DemoConfig) -> Path:
    return run_demo(cfg)


def main() -> None:
    run_command(demo, bare_flags=("--quick",))


if __name__ == "__main__":
    main()
