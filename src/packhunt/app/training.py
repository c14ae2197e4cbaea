"""What ``packhunt train`` trains (:func:`run_config`: a new run's config, or a resumed run's own) and what it says
when a run ends: its interruption and how to resume it, that it had finished already, or each seed's last chunk and
the best policies kept.

    result = train(config, "runs/bio")
    for line in end_lines(result, config, "runs/bio", resume_command="packhunt train ... --resume"):
        print(line)
"""

from __future__ import annotations

from typing import Any

from packhunt.params import ConfigError
from packhunt.train import checkpoint
from packhunt.train.config import TrainConfig, current_name, flat_table, make_config

NEW_RUN_PRESET = "fast"
"""the preset of a new run that names none."""


def run_config(out, preset: str | None, overrides: dict[str, Any], resume: bool, warn=None) -> TrainConfig:
    """The config ``packhunt train`` trains in run folder ``out``: a new run's, ``preset`` (default
    :data:`NEW_RUN_PRESET`) with ``overrides`` (the options given); a resume's, the config stored in the folder's
    newest valid checkpoint with the options given on top (the runner refuses one that differs, but a larger
    ``total_steps``). A resume of a folder without a checkpoint is refused."""
    if not resume:
        return make_config(preset or NEW_RUN_PRESET, **overrides)
    if not checkpoint.list_checkpoints(out):
        raise ConfigError(checkpoint.nothing_to_resume(out))
    stored = checkpoint.read_config(checkpoint.latest_valid(out, warn), warn)
    values = {name: value for name, value in flat_table(stored).items() if name != "preset"}
    given = {current_name(name): value for name, value in overrides.items()}
    if "env" in given:  # the world's fields given are set over the stored world's
        given["env"] = {**dict(stored.env), **dict(given["env"])}
    return make_config(preset or stored.preset, **{**values, **given})


def end_lines(result: dict, config: TrainConfig, out, resume_command: str) -> list[str]:
    """The lines of a run's end, from :func:`packhunt.train.runner.train`'s ``result`` for ``config`` in the run
    folder ``out``; an interrupted run's say how to go on (``resume_command``)."""
    status = result["result"]
    if status.status == "interrupted":
        if status.phase == "warm start":
            return [f"interrupted during the warm start after {status.env_steps:,} env-steps: no checkpoint written "
                    f"(the warm start restarts on resume); resume with: {resume_command}"]
        return [f"interrupted after PPO chunk {status.chunk} of {config.num_chunks} ({status.env_steps:,} env-steps): "
                f"saved {result['checkpoint']}; resume with: {resume_command}"]
    if status.status == "already finished":
        return [f"already finished: {config.num_chunks} of {config.num_chunks} PPO chunks ({status.env_steps:,} "
                f"env-steps); its final checkpoint is {result['checkpoint']}; a larger --total-steps with --resume "
                "extends it"]
    rows = result["rows"]
    last = [r for r in rows if int(r["chunk"]) == int(rows[-1]["chunk"])] if rows else []
    lines = []
    for row in last:
        rate = float(row["success_rate"])
        success = f"success {rate:.1%} over the last {row['episodes']} training episodes" if rate == rate else \
            "no training episode ended in the last chunk"
        lines.append(f"seed {row['seed']}: {int(float(row['env_steps'])):,} env-steps, {success}; checkpoint "
                     f"{result['checkpoint']}")
    if result.get("best"):
        scores = ", ".join(f"{s:.1%}" for s in result["best_eval_success"])
        lines.append(f"best {config.evaluation.mode} policy per seed: {result['best']} (held-out success {scores}); "
                     f"packhunt eval --checkpoint {out} reads it")
    return lines
