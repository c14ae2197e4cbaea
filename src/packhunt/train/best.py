"""Each seed's best policy so far on the held-out episodes, kept in the run's ``best.ckpt``."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import jax
import numpy as np

from packhunt.train import checkpoint

BEST = checkpoint.BEST


class BestTracker:
    """Each seed's best policy so far on the held-out episodes (in the config's ``eval_mode``), kept in ``path``
    (``best.ckpt``).

    The best is the highest success rate, ties broken by the shorter mean interception time. The
    runner state holds each seed's slice from the chunk where that seed did best.
    """

    def __init__(self, path: Path, num_seeds: int, eval_episodes: int):
        self.path, self.eval_episodes = path, eval_episodes
        self.runner = None
        self.score = np.full(num_seeds, -1.0)
        self.time = np.full(num_seeds, np.inf)
        self.chunk: list = [None] * num_seeds

    @property
    def saved(self) -> Path | None:
        """``path`` once a best policy has been written (or restored), else None."""
        return self.path if self.runner is not None else None

    def restore(self, template, warn: Callable[[str], None]) -> None:
        """Go on from an existing ``path`` (shaped like ``template``); an unreadable one is tracked afresh."""
        if not self.path.exists():
            return
        try:
            self.runner, meta = checkpoint.restore(self.path, template)
            self.score = np.asarray(meta["best_eval_success"], float)
            self.time = np.asarray(meta["best_eval_time_s"], float)
            self.chunk = list(meta["best_chunk"])
        except (checkpoint.CheckpointError, KeyError):
            warn(f"{self.path}: unreadable; the best policy is tracked afresh")

    def update(self, runner, evaluation, chunk: int, header: dict) -> None:
        """Take each seed of ``runner`` that beats its best (``evaluation``: ``(success [S], time [S], ...)``)
        and write ``path`` if any did; ``chunk`` is recorded as the seed's best chunk."""
        scores, times = evaluation[:2]
        better = (scores > self.score) | ((scores == self.score) & (times < self.time))
        if not np.any(better):
            return
        self.runner = _merge_seeds(self.runner, runner, better)
        self.score = np.where(better, scores, self.score)
        self.time = np.where(better, times, self.time)
        self.chunk = [chunk if b else c for b, c in zip(better, self.chunk)]
        checkpoint.save(self.path, self.runner, dict(
            header, best_eval_success=self.score.tolist(), best_eval_time_s=self.time.tolist(),
            best_chunk=self.chunk, eval_episodes=self.eval_episodes))


def _merge_seeds(best, runner, take):
    """``runner``'s slice of each seed where ``take [num_seeds]`` is true, ``best``'s elsewhere (host arrays)."""
    if best is None:
        return jax.tree_util.tree_map(np.asarray, runner)

    def pick(b, r):
        r = np.asarray(r)
        return np.where(take.reshape((-1,) + (1,) * (r.ndim - 1)), r, b)

    return jax.tree_util.tree_map(pick, best, runner)
