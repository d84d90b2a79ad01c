"""A policy checkpoint folder for the tests that load one through `--policy.path`."""

from pathlib import Path


def save_untrained_checkpoint(config, directory: Path) -> Path:
    """An untrained UncGraspPolicy of `config` with its pre/post-processors, saved as a LeRobot
    `pretrained_model` folder at `directory` (returned)."""
    from lerobot_uncgrasp.policy import UncGraspPolicy, make_uncgrasp_pre_post_processors

    policy = UncGraspPolicy(config)
    policy.save_pretrained(directory)
    for processor in make_uncgrasp_pre_post_processors(policy.config):
        processor.save_pretrained(directory)
    return directory
