"""Hugging Face Hub sync of uncgrasp checkpoints and grasp-episode datasets (push, pull, cards, background sync)."""

from lerobot_uncgrasp.hub.cards import render_dataset_card, render_model_card
from lerobot_uncgrasp.hub.sync import HubSync, SyncJob
from lerobot_uncgrasp.hub.transfer import (
    HubLayoutError,
    find_pretrained_model,
    pull_checkpoint,
    pull_dataset,
    push_checkpoint,
    push_dataset,
    stage_checkpoint,
    stage_dataset,
)

__all__ = [
    "HubLayoutError",
    "HubSync",
    "SyncJob",
    "find_pretrained_model",
    "pull_checkpoint",
    "pull_dataset",
    "push_checkpoint",
    "push_dataset",
    "render_dataset_card",
    "render_model_card",
    "stage_checkpoint",
    "stage_dataset",
]
