"""What ``packhunt train`` says when a run ends: its interruption and how to resume it, that it had finished already,
or each seed's last chunk and the best policies kept.

    result = train(config, "runs/bio")
    for line in end_lines(result, config, "runs/bio", resume_command="packhunt train ... --resume"):
        print(line)
"""

from __future__ import annotations

from packhunt.train.config import TrainConfig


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
