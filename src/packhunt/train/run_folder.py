"""A run folder's checkpoint files by name, without reading them (no jax, no flax): what the CLI checks before it
loads anything, and what :mod:`packhunt.train.checkpoint` lists."""

from __future__ import annotations

import re
from pathlib import Path

CHECKPOINT_NAME = re.compile(r"^ckpt-(\d{8})\.ckpt$")
"""a checkpoint file's name: ``ckpt-`` and its update count, 8 digits."""


def checkpoint_name(update: int) -> str:
    return f"ckpt-{update:08d}.ckpt"


def list_checkpoints(folder) -> list[Path]:
    """Checkpoint files of a run folder, newest first."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    found = [p for p in folder.iterdir() if CHECKPOINT_NAME.match(p.name)]
    return sorted(found, key=lambda p: int(CHECKPOINT_NAME.match(p.name).group(1)), reverse=True)


def nothing_to_resume(folder) -> str:
    """What a resume of a run folder that holds no checkpoint is told."""
    return (f"--resume: {folder} holds no checkpoint to resume (no such run, or it never finished a chunk); to start "
            "a new run there, leave out --resume")
