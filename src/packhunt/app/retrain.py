"""What ``packhunt reproduce --train`` / ``--train-flagship`` retrain before the report: one seed of each action space
of a preset, each into its run folder, and the report's fields that then name them.

    folders = retrain("results", ["scratch"], echo=print)   # {'bio_scratch': 'results/train/bio-scratch', ...}
    ReportConfig(out="results", **folders)
"""

from __future__ import annotations

from pathlib import Path

from packhunt.train import checkpoint
from packhunt.train.config import make_config
from packhunt.train.runner import train

RETRAINED = {"scratch": {"bio": "bio_scratch", "original": "original_scratch"},
             "flagship": {"bio": "bio", "original": "original"}}
"""the presets that can be retrained: the ReportConfig field of each action space's run."""


def retrain(out, presets, total_steps: int | None = None, echo=print) -> dict[str, str]:
    """Train one seed (seed 0) of each action space of each of ``presets`` (:data:`RETRAINED`), for ``total_steps``
    env-steps (default: the preset's own), into ``OUT/train/SPACE-PRESET``; a second call continues (or reuses) each
    run. ``echo(line)`` says what each run trains before it starts. Returns ``{ReportConfig field: run folder}``."""
    folders = {}
    for preset in presets:
        for space, field in RETRAINED[preset].items():
            folder = Path(out) / "train" / f"{space}-{preset}"
            steps = {} if total_steps is None else dict(total_steps=total_steps)
            config = make_config(preset, action_space=space, num_seeds=1, seed=0, **steps)
            echo(f"training {space} (the {preset} preset, seed 0, {config.run.total_steps} env-steps) into {folder}")
            train(config, folder, resume=bool(checkpoint.list_checkpoints(folder)), progress=False)
            folders[field] = str(folder)
    return folders
