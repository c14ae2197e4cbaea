"""The thin Python loop around the jitted chunks: progress bar, metrics, TensorBoard, checkpoints, resume."""

from __future__ import annotations

import csv
import io
import shutil
import time
from pathlib import Path
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from packhunt.io import atomic_write_text, cells_text, read_csv_rows
from packhunt.params import ConfigError
from packhunt.sim.reward import TERMS
from packhunt.sim.outcome import OUTCOME_CODES, Outcome
from packhunt.train import checkpoint
from packhunt.train.clone import Cloner
from packhunt.train.config import TrainConfig, config_table, flat_table, from_dict
from packhunt.train.interrupt import Interrupt
from packhunt.train.progress import RunProgress, plan_line, progress_style
from packhunt.train.mappo import Metrics, RunnerState, Trainer

METRIC_FIELDS = (
    ["seed", "phase", "chunk", "updates", "env_steps", "wall_s", "env_steps_per_s", "episodes", "success_rate", "exposed_rate",
     "timeout_rate", "mean_return", "mean_length"]
    + [f"score_{t}" for t in TERMS]
    + ["loss", "policy_loss", "value_loss", "entropy", "approx_kl", "clip_frac", "imitation_loss", "teacher_agreement",
       "eval_success", "eval_greedy", "eval_sampled", "eval_cells", "curriculum_level", "curriculum_success", "curriculum_swarm_success",
       "swarm_episodes", "swarm_success_rate", "handovers"]
)
BEST = checkpoint.BEST
CLONE = "clone.ckpt"
METRICS = "metrics.csv"
# Every finished training episode's outcome, in the order episodes ended (Figure 17 is success per 100 episodes):
# one row per seed and chunk, its outcomes a string of sim.outcome.OUTCOME_CODES (steps in order, envs in order within a step).
EPISODES = "episodes.csv"
EPISODE_FIELDS = ["seed", "chunk", "env_steps", "outcomes"]


def summarize(metrics: Metrics, seed: int, chunk: int, updates: int, env_steps: int, wall_s: float, rate: float) -> dict:
    """One metrics row of one seed for a chunk (``metrics`` leaves ``[updates_per_chunk]``)."""
    episodes = int(np.sum(metrics.episodes))
    per = max(episodes, 1)
    row = dict(
        seed=seed, phase="ppo", chunk=chunk, updates=updates, env_steps=env_steps, wall_s=round(wall_s, 3),
        env_steps_per_s=round(rate, 1), episodes=episodes,
        success_rate=int(np.sum(metrics.successes)) / per if episodes else float("nan"),
        exposed_rate=int(np.sum(metrics.exposed)) / per if episodes else float("nan"),
        timeout_rate=int(np.sum(metrics.timeouts)) / per if episodes else float("nan"),
        mean_return=float(np.sum(metrics.return_sum)) / per if episodes else float("nan"),
        mean_length=float(np.sum(metrics.length_sum)) / per if episodes else float("nan"),
    )
    row.update({f"score_{t}": float(np.mean(metrics.terms[t])) for t in TERMS})
    loss = metrics.loss
    row.update(loss=float(np.mean(loss.total)), policy_loss=float(np.mean(loss.policy)), value_loss=float(np.mean(loss.value)),
               entropy=float(np.mean(loss.entropy)), approx_kl=float(np.mean(loss.approx_kl)),
               clip_frac=float(np.mean(loss.clip_frac)), imitation_loss=float(np.mean(loss.imitation)),
               teacher_agreement=float(np.mean(loss.agreement)), eval_success=float("nan"), eval_greedy=float("nan"),
               eval_sampled=float("nan"), eval_cells="", curriculum_level=float("nan"), curriculum_success=float("nan"),
               curriculum_swarm_success=float("nan"))
    row.update(_swarm_columns(metrics))
    return row


def _swarm_columns(metrics: Metrics) -> dict:
    """The PPO swarms' episodes, success rate and handovers in a chunk (NaN without swarm_envs)."""
    if metrics.swarm_episodes is None:
        return dict(swarm_episodes=float("nan"), swarm_success_rate=float("nan"), handovers=float("nan"))
    episodes = int(np.sum(metrics.swarm_episodes))
    return dict(swarm_episodes=episodes, handovers=int(np.sum(metrics.handovers)),
                swarm_success_rate=int(np.sum(metrics.swarm_successes)) / episodes if episodes else float("nan"))


def _clone_row(metrics, seed: int, round_: int, rounds: int, env_steps: int, wall_s: float, rate: float,
               score: float) -> dict:
    """A metrics row of one DAgger round (``chunk`` counts up to -1 before PPO's chunk 0)."""
    row = {name: float("nan") for name in METRIC_FIELDS}
    row["eval_cells"] = ""
    row.update(seed=seed, phase="clone", chunk=round_ - rounds, updates=0, env_steps=env_steps, wall_s=round(wall_s, 3),
               env_steps_per_s=round(rate, 1), episodes=0, imitation_loss=float(metrics.loss),
               teacher_agreement=float(metrics.accuracy), eval_success=score)
    return row


class _Start(NamedTuple):
    """Where a run starts: its runner, first chunk, wall-clock so far and metrics rows so far."""

    runner: RunnerState
    chunk: int
    elapsed: float
    rows: list[dict]
    resumed: bool  # from a checkpoint of the run folder
    episodes: list[dict]  # the episodes.csv rows so far
    path: Path | None  # the checkpoint it resumes (None: a fresh run)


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


def episode_rows(outcomes, seeds: list[int], chunk: int, env_steps: int) -> list[dict]:
    """One :data:`EPISODES` row per seed from a chunk's ``outcomes`` ``[S, U, T, E]`` (updates, steps, envs)."""
    rows = []
    for seed, per_seed in zip(seeds, np.asarray(outcomes)):
        ended = per_seed.reshape(-1)
        ended = ended[ended != Outcome.RUNNING]
        rows.append({"seed": seed, "chunk": chunk, "env_steps": env_steps,
                     "outcomes": "".join(OUTCOME_CODES[int(o)] for o in ended)})
    return rows


class MetricsCsv:
    """The run's ``metrics.csv`` (or, with ``fields``, another per-chunk CSV): every row so far, rewritten atomically
    as rows come."""

    def __init__(self, path: Path, rows: list[dict], fields: list[str] = METRIC_FIELDS):
        self.path, self.rows, self.fields = path, rows, fields

    def add(self, rows: list[dict]) -> None:
        self.rows += rows
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=self.fields)
        writer.writeheader()
        writer.writerows(self.rows)
        atomic_write_text(self.path, buf.getvalue())


class _TensorBoard:
    """Every metrics row (warm start, warm-up and PPO) as TensorBoard scalars under ``folder/tb``, on one step axis
    (env-steps), if tensorboardX imports (open with ``tensorboard --logdir folder/tb``).

    A run starts its events afresh from the rows it goes on from (none, or a resume's rows before its checkpoint),
    so a resumed run's events hold each step once, in one file, never the chunks a killed run logged past it."""

    def __init__(self, folder: Path, rows: list[dict]):
        try:  # optional at run time, and slow to import: metrics.csv has everything
            from tensorboardX import SummaryWriter
        except ImportError:
            self.writer = None
            return
        shutil.rmtree(folder / "tb", ignore_errors=True)
        self.writer = SummaryWriter(str(folder / "tb"))
        self.log(rows)

    def log(self, rows: list[dict]) -> None:
        if self.writer is None:
            return
        for row in rows:
            for name, value in row.items():
                if name in ("seed", "phase", "chunk", "updates", "env_steps", "eval_cells") or value in ("", None):
                    continue
                value = float(value)
                if value == value:
                    self.writer.add_scalar(f"seed{row['seed']}/{name}", value, int(row["env_steps"]))
        self.writer.flush()

    def close(self):
        if self.writer is not None:
            self.writer.close()


def _header(trainer: Trainer, chunk: int, updates: int, env_steps: int, wall_s: float) -> dict:
    """A checkpoint's header: the config, where the run stands and the learning rate's segments."""
    return dict(config=config_table(trainer.config), chunk=chunk, updates=updates, env_steps=env_steps,
                wall_s=wall_s, lr_segments=[list(s) for s in trainer.lr_segments])


def _seed(tree, i: int):
    """Seed ``i``'s slice of a tree batched over seeds, as host arrays."""
    return jax.tree_util.tree_map(lambda x: np.asarray(x[i]), tree)


def _counts(config: TrainConfig, chunk: int) -> tuple[int, int]:
    """``(updates, env_steps)`` once ``chunk`` is done; the env-steps count the warm start's first."""
    updates = (chunk + 1) * config.run.updates_per_chunk
    return updates, config.clone_env_steps + updates * config.steps_per_update


def _out_of_time(started: float, time_limit_s: float | None) -> bool:
    return time_limit_s is not None and time.perf_counter() - started >= time_limit_s


def _checkpoint_due(config: TrainConfig, chunk: int, last: bool) -> bool:
    """A periodic checkpoint after ``chunk`` every ``checkpoint_every`` chunks; always after the ``last``."""
    return (chunk + 1) % config.run.checkpoint_every == 0 or last


class RunResult(NamedTuple):
    """How :func:`train` ended: ``status`` 'finished' (every chunk done), 'already finished' (a resume of a run with
    nothing left), 'stopped' (``max_chunks`` / ``time_limit_s``) or 'interrupted' (Ctrl-C); ``phase`` 'warm start' or
    'PPO' (where it was)."""

    status: str
    phase: str
    chunk: int  # the PPO chunks done
    env_steps: int


def train(
    config: TrainConfig,
    out: str | Path,
    resume: bool = False,
    progress: bool | str = True,
    warn: Callable[[str], None] = print,
    max_chunks: int | None = None,
    time_limit_s: float | None = None,
) -> dict:
    """Train ``config`` into the run folder ``out``; returns the metrics rows, the final checkpoint, the runner and
    how it ended (``result``, a :class:`RunResult`).

    ``resume`` goes on from the newest valid checkpoint of ``out``; a larger ``total_steps`` than the checkpoint's
    extends the run (with a constant learning rate bit for bit as a run given that total from the start).
    ``max_chunks`` / ``time_limit_s`` stop early (after a whole chunk), with a checkpoint at the stop; so does Ctrl-C
    (in the main thread), whose second press quits at once. ``progress``: bars on a terminal and plain lines
    elsewhere (True), plain lines ('lines') or nothing (False).
    Every ``eval_every`` chunks (and after each DAgger round) each seed's policy plays the same held-out
    episodes (``eval_mode``: greedy, or sampled with greedy beside it); the runner state holding each seed's best
    policy so far (the highest success rate, ties broken by the shorter mean interception time) is written to
    ``best.ckpt``.
    """
    out = Path(out)
    trainer, start = _trainer_and_start(config, out, resume, warn)
    config = trainer.config
    best = BestTracker(out / BEST, config.run.num_seeds, config.evaluation.episodes)
    if start.resumed:
        best.restore(start.runner, warn)
    out.mkdir(parents=True, exist_ok=True)
    run = _Run(trainer, out, start, best, progress_style(progress), max_chunks, time_limit_s)
    with Interrupt(boundary="the current DAgger round" if run.warm_start_due else "the current PPO chunk") as stop:
        stop.last_checkpoint = start.path
        result = run.go(stop)
    return {"rows": run.metrics_csv.rows, "checkpoint": run.last_ckpt, "runner": run.runner, "trainer": trainer,
            "best": best.saved, "best_eval_success": best.score.tolist(), "result": result}


class _Run:
    """One call of :func:`train`: the warm start if due, then the PPO chunks, with their outputs."""

    def __init__(self, trainer, out: Path, start: _Start, best: BestTracker, style: str, max_chunks, time_limit_s):
        config = trainer.config
        self.trainer, self.out, self.start, self.best, self.config = trainer, out, start, best, config
        self.started, self.time_limit_s = time.perf_counter(), time_limit_s
        self.end_chunk = config.num_chunks if max_chunks is None else min(config.num_chunks, start.chunk + max_chunks)
        self.metrics_csv = MetricsCsv(out / METRICS, start.rows)
        self.episodes_csv = MetricsCsv(out / EPISODES, start.episodes, EPISODE_FIELDS)
        self.progress = RunProgress(style)
        self.runner, self.elapsed, self.last_ckpt = start.runner, start.elapsed, start.path
        self.warm_start_due = bool(config.clone_env_steps) and not start.resumed
        self.eval_key = trainer.eval_key()

    def go(self, stop: Interrupt) -> RunResult:
        config = self.config
        if self.start.chunk >= config.num_chunks:
            return RunResult("already finished", "PPO", self.start.chunk, _counts(config, self.start.chunk - 1)[1])
        self.progress.plan(plan_line(config, self.start.chunk, self.warm_start_due))
        tb = _TensorBoard(self.out, self.start.rows)
        try:
            if self.warm_start_due:
                done = _warm_start(self, tb, stop)
                if done < config.warm_start.rounds:
                    return RunResult("interrupted", "warm start", 0, done * config.clone_envs * config.warm_start.rollout)
                header = _header(self.trainer, 0, 0, config.clone_env_steps, self.elapsed)
                self.last_ckpt = stop.last_checkpoint = checkpoint.save(
                    self.out / checkpoint.checkpoint_name(0), self.runner, header)
                checkpoint.save(self.out / CLONE, self.runner, header)  # the warm start alone, kept for comparison
            return self._ppo(tb, stop)
        finally:
            self.progress.stop()
            tb.close()

    def _ppo(self, tb: _TensorBoard, stop: Interrupt) -> RunResult:
        config, done = self.config, self.start.chunk
        self.progress.start_ppo(config.num_chunks, done)
        for chunk in range(self.start.chunk, self.end_chunk):
            self.runner, self.elapsed, new_rows, rate, episodes = _train_chunk(
                self.trainer, self.runner, chunk, self.elapsed, self.eval_key, self.best)
            self.metrics_csv.add(new_rows)
            self.episodes_csv.add(episodes)
            tb.log(new_rows)
            halt = _out_of_time(self.started, self.time_limit_s) or stop.requested
            updates, env_steps = _counts(config, chunk)
            if _checkpoint_due(config, chunk, last=chunk + 1 == self.end_chunk or halt):
                header = _header(self.trainer, chunk + 1, updates, env_steps, self.elapsed)
                self.last_ckpt = stop.last_checkpoint = checkpoint.save(
                    self.out / checkpoint.checkpoint_name(updates), self.runner, header)
                checkpoint.prune(self.out)
            self.progress.ppo_chunk(chunk, env_steps, rate, new_rows)
            done = chunk + 1
            if halt:
                return RunResult("interrupted" if stop.requested else "stopped", "PPO", done, env_steps)
        status = "finished" if done >= config.num_chunks else "stopped"
        return RunResult(status, "PPO", done, _counts(config, done - 1)[1])


def _trainer_and_start(config: TrainConfig, out: Path, resume: bool, warn) -> tuple[Trainer, _Start]:
    """The trainer of ``config`` and where its run starts: with ``resume``, the newest valid checkpoint of ``out``
    (its config checked against ``config``; an extension with ``anneal_restart`` anneals on from its rate)."""
    existing = checkpoint.list_checkpoints(out)
    if existing and not resume:
        raise ConfigError(f"--out {out} already holds checkpoints; pass --resume to continue it, or pick a new folder")
    if resume and not existing:
        raise ConfigError(checkpoint.nothing_to_resume(out))
    path = checkpoint.latest_valid(out, warn) if resume else None
    meta = checkpoint.read_header(path)[0] if path else {}
    if path:
        check_resume(path, meta, config)
    trainer = Trainer(config, lr_segments=lr_segments(config, meta))
    return trainer, _start(trainer, out, path)


def lr_segments(config: TrainConfig, meta: dict) -> tuple:
    """The learning rate's linear segments ``((first optimiser count, rate there, count where it reaches 0), ...)``
    with ``anneal_lr``: one over the whole run, plus one each time ``anneal_restart`` extended it (from the count
    and rate of the checkpoint it resumed, header ``meta``); () without annealing."""
    if not config.ppo.anneal_lr:
        return ()
    per_chunk = config.run.updates_per_chunk * config.ppo.num_epochs * config.ppo.num_minibatches
    total = config.num_chunks * per_chunk
    if not meta:
        return ((0, config.ppo.lr, total),)
    saved = tuple(tuple(s) for s in meta.get("lr_segments", ()))
    if not saved:  # a checkpoint from before segments were stored: one segment over its own total
        saved = ((0, config.ppo.lr, from_dict(meta["config"]).num_chunks * per_chunk),)
    if saved[-1][2] == total:
        return saved
    count = int(meta["chunk"]) * per_chunk
    first, rate, end = saved[-1]
    return saved + ((count, rate * max(0.0, 1.0 - (count - first) / (end - first)), total),)


def _start(trainer: Trainer, out: Path, path: Path | None) -> _Start:
    """A fresh runner, or the runner of checkpoint ``path`` and the metrics rows of the chunks before it.
    Temporary files of a write killed midway are removed."""
    runner = trainer.init(trainer.seed_keys())
    start = _Start(runner, 0, 0.0, [], False, [], None)
    if path is not None:
        runner, meta = checkpoint.restore(path, runner)
        chunk = int(meta["chunk"])
        rows = [r for r in read_csv_rows(out / METRICS, missing_ok=True) if int(r["chunk"]) < chunk]
        episodes = [r for r in read_csv_rows(out / EPISODES, missing_ok=True) if int(r["chunk"]) < chunk]
        start = _Start(runner, chunk, float(meta.get("wall_s", 0.0)), rows, True, episodes, path)
    for stale in out.glob(".ckpt-*"):  # temporary files of a run killed while writing
        stale.unlink(missing_ok=True)
    return start


RESUME_OPTIONS = ("run.anneal_restart",)
"""config fields that say how to resume, not what the run is: never compared with the checkpoint's."""


def check_resume(path: Path, meta: dict, config: TrainConfig) -> None:
    """Resume only with the configuration a checkpoint was made with (its legacy field names mapped, fields added
    to TrainConfig since at their defaults), but for a larger ``total_steps``: an extension (with ``anneal_lr``
    only with ``anneal_restart``). A refusal names every field that differs, with both values."""
    try:
        saved = flat_table(from_dict(meta.get("config", {})))
    except (TypeError, ConfigError) as err:  # a field this version does not know, or one given twice
        raise ConfigError(f"checkpoint {path}: its configuration is not readable by this version ({err})") from None
    given = flat_table(config)
    differ = {k: (saved.get(k), v) for k, v in given.items() if k not in RESUME_OPTIONS and saved.get(k) != v}
    total = differ.pop("run.total_steps", None)
    if differ:
        fields = "".join(f"\n  {k} = {old!r} there, {new!r} here" for k, (old, new) in differ.items())
        raise ConfigError(f"checkpoint {path}: was made with another configuration; resume with its values (or leave "
                          f"the option out):{fields}")
    if total is None:
        return
    old, new = total
    if new < old:
        raise ConfigError(f"total_steps = {new} is below checkpoint {path}'s {old}; allowed: >= {old} (a resume "
                          "extends a run, never shortens it)")
    if config.ppo.anneal_lr and not config.run.anneal_restart:
        raise ConfigError(f"total_steps = {new} differs from checkpoint {path}'s {old} with anneal_lr = True (the "
                          f"rate reaches 0 at {old}); allowed: total_steps {old}, or --param anneal_restart=true to "
                          "anneal the rest linearly from the current rate (then not bit-identical to a run given "
                          f"{new} from the start), or anneal_lr = False")


def _train_chunk(trainer: Trainer, runner, chunk: int, elapsed: float, eval_key, best: BestTracker):
    """One jitted chunk (of the warm-up or of PPO), then the held-out evaluation if due.

    Returns ``(runner, elapsed, rows, rate, episodes)``: the wall-clock so far (evaluation included), one metrics
    row per seed, the env-steps per second of the chunk itself and one :data:`EPISODES` row per seed.
    """
    config = trainer.config
    t0 = time.perf_counter()
    run_chunk = trainer.warmup_chunk if chunk < config.warmup else trainer.chunk
    runner, metrics = run_chunk(runner)
    jax.block_until_ready(runner)
    dt = time.perf_counter() - t0
    elapsed += dt
    updates, env_steps = _counts(config, chunk)
    rate = config.run.updates_per_chunk * config.steps_per_update * config.run.num_seeds / dt
    rows = [summarize(_seed(metrics, i), config.run.seed + i, chunk, updates, env_steps, elapsed, rate)
            for i in range(config.run.num_seeds)]
    if chunk < config.warmup:
        for row in rows:
            row["phase"] = "warmup"
    if config.evaluation.every and (chunk + 1) % config.evaluation.every == 0:
        t_eval = time.perf_counter()
        evaluation = held_out(trainer, runner, eval_key, rows)
        elapsed += time.perf_counter() - t_eval  # wall-clock counts the held-out evaluations too
        for row in rows:
            row["wall_s"] = round(elapsed, 3)
        best.update(runner, evaluation, chunk + 1, _header(trainer, chunk + 1, updates, env_steps, elapsed))
    if config.curriculum.start is not None:
        t_check = time.perf_counter()
        runner = _advance_curriculum(trainer, runner, chunk, rows)
        elapsed += time.perf_counter() - t_check
        for row in rows:
            row["wall_s"] = round(elapsed, 3)
    episodes = episode_rows(metrics.outcomes, [config.run.seed + i for i in range(config.run.num_seeds)], chunk, env_steps)
    return runner, elapsed, rows, rate, episodes


def held_out(trainer: Trainer, runner, eval_key, rows: list[dict]):
    """The held-out evaluation of every seed: ``(success [S], time [S])`` in ``eval_mode``, which chooses best.ckpt.
    Each row gets it as ``eval_success``, and each mode's success as ``eval_greedy`` / ``eval_sampled`` (with
    'sampled' the greedy policy plays the same episodes beside it, unless ``evaluation.greedy`` is false)."""
    evaluation = trainer.config.evaluation
    modes = ("sampled", "greedy") if evaluation.mode == "sampled" and evaluation.greedy else (evaluation.mode,)
    results = {mode: tuple(map(np.asarray, trainer.evaluate(runner, eval_key, mode=mode))) for mode in modes}
    for i, row in enumerate(rows):
        row["eval_success"] = float(results[modes[0]][0][i])
        row.update({f"eval_{mode}": float(result[0][i]) for mode, result in results.items()})
        row["eval_cells"] = eval_cells_text(trainer, results[modes[0]][2][i])
    return results[modes[0]]


def eval_cells_text(trainer: Trainer, cells) -> str:
    """A held-out evaluation's cells ``[eval sets, a_max]`` as :data:`METRICS` holds them (``eval_cells``, in
    ``evaluation.mode``; :func:`packhunt.io.cells_text`)."""
    accels = trainer.config.eval_enemy_max_accel_values
    return cells_text({(name, a): v for name, row in zip(trainer.eval_names, np.asarray(cells)) for a, v in zip(accels, row)})


def _advance_curriculum(trainer: Trainer, runner, chunk: int, rows: list[dict]):
    """The curriculum's check after a chunk (decision T17): each seed whose sampled policy succeeds in at least
    ``curriculum_threshold`` of fresh episodes at its level moves up by ``curriculum_step`` (to ``enemy_max_accel`` at
    most); with ``curriculum.scenario`` 'both' its policy must pass in the swarm as well. Each row gets the level its
    chunk trained at and the checks' success rates."""
    config = trainer.config
    key = jax.random.fold_in(trainer.curriculum_key(), chunk)
    success = np.asarray(trainer.curriculum_check(runner, key))
    level = np.asarray(runner.level, np.float64)
    passed = success >= config.curriculum.threshold
    swarm = np.full_like(success, np.nan)
    if config.curriculum.scenario == "both":
        swarm = np.asarray(trainer.curriculum_swarm_check(runner, key))
        passed &= swarm >= (config.curriculum.swarm_threshold or config.curriculum.threshold)
    raised = np.round(np.where(passed, np.minimum(level + config.curriculum.step, config.enemy_max_accel), level), 6)
    for row, trained_at, score, swarm_score in zip(rows, level, success, swarm):
        row.update(curriculum_level=round(float(trained_at), 6), curriculum_success=float(score),
                   curriculum_swarm_success=float(swarm_score))
    return runner._replace(level=jnp.asarray(raised, jnp.float32))


def _warm_start(run: _Run, tb: _TensorBoard, stop: Interrupt) -> int:
    """DAgger of the teacher into every seed's actor (:mod:`packhunt.train.clone`); returns the rounds done (all of
    them, or fewer after a Ctrl-C: a warm start is not resumable, it restarts). ``run.runner`` and ``run.elapsed``
    go on from it.

    After each round each seed's greedy actor plays the held-out episodes (if ``eval_every``): its
    score goes into the round's metrics row and may become the seed's best policy.
    """
    trainer, config = run.trainer, run.config
    cloner = Cloner(trainer)
    state = cloner.init(run.runner)
    run.progress.start_warm(config.warm_start.rounds)
    steps_per_round = config.clone_envs * config.warm_start.rollout
    for round_ in range(config.warm_start.rounds):
        t0 = time.perf_counter()
        state, metrics = cloner.round(state)
        jax.block_until_ready(state)
        dt = time.perf_counter() - t0
        run.runner = run.runner._replace(params=dict(run.runner.params, actor=state.actor))
        evaluation = (tuple(map(np.asarray, trainer.evaluate(run.runner, run.eval_key, mode=config.evaluation.mode)))
                      if config.evaluation.every else None)
        scores = evaluation[0] if evaluation else np.full(config.run.num_seeds, np.nan)
        run.elapsed += time.perf_counter() - t0  # wall-clock counts the held-out evaluations too
        env_steps = (round_ + 1) * steps_per_round
        rate = steps_per_round * config.run.num_seeds / dt
        rows = [_clone_row(_seed(metrics, i), config.run.seed + i, round_, config.warm_start.rounds, env_steps, run.elapsed,
                           rate, float(scores[i])) for i in range(config.run.num_seeds)]
        run.metrics_csv.add(rows)
        tb.log(rows)
        if config.evaluation.every:
            run.best.update(run.runner, evaluation, round_ - config.warm_start.rounds + 1,
                            _header(trainer, 0, 0, env_steps, run.elapsed))
        run.progress.warm_round(round_ + 1, config.warm_start.rounds, rate, scores, env_steps)
        if stop.requested and round_ + 1 < config.warm_start.rounds:
            return round_ + 1
    # PPO goes on in the cloned rollout's environments
    run.runner = run.runner._replace(env_state=state.env_state, obs=state.obs)
    return config.warm_start.rounds


def _merge_seeds(best, runner, take):
    """``runner``'s slice of each seed where ``take [num_seeds]`` is true, ``best``'s elsewhere (host arrays)."""
    if best is None:
        return jax.tree_util.tree_map(np.asarray, runner)

    def pick(b, r):
        r = np.asarray(r)
        return np.where(take.reshape((-1,) + (1,) * (r.ndim - 1)), r, b)

    return jax.tree_util.tree_map(pick, best, runner)
