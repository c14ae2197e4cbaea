"""A run that starts from a trained run's policies (``warm_start.checkpoint``, decision W13): each seed takes the
actor, the critic and the curriculum level of the same seed of that checkpoint, with a fresh optimiser and fresh
episodes at that level. Learning goes on from the reward alone: no teacher, no pull. E.g. the robust policies go on
from the from-scratch seeds into worlds the scratch runs never saw.

:func:`check_start` refuses, before anything compiles, a checkpoint whose networks or return differ from the run's
or that lacks one of its seeds; :func:`started_from` builds the runner.
"""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from flax import serialization

from packhunt.params import ConfigError
from packhunt.train import checkpoint
from packhunt.train.config import TrainConfig, flat_table, from_dict
from packhunt.train.mappo import RunnerState, Trainer

MATCHING = ("action_space", "groups", "reward", "ppo.hidden", "ppo.layers", "ppo.gamma", "ppo.reward_scale",
            "actor.obs_stack", "actor.input", "actor.decision_period")
"""what the checkpoint's run must share with this one: the networks' shapes and inputs, and the return the critic
values (its reward, discount, scale and decision period)."""

FIELD = "warm_start.checkpoint"


def check_start(config: TrainConfig) -> Path:
    """The checkpoint file ``config`` starts from, checked: readable, the :data:`MATCHING` fields equal, and the
    run's seeds ``run.seed .. run.seed + num_seeds - 1`` among its seeds. Raises :class:`ConfigError` naming the
    field and both values."""
    given = config.warm_start.checkpoint
    try:
        path = checkpoint.resolve(given)
        meta = checkpoint.read_header(path)[0]
    except ConfigError as err:
        raise ConfigError(f"{FIELD} = {given!r}: {err}") from None
    source = from_dict(meta["config"])
    theirs, ours = flat_table(source), flat_table(config)
    differ = [f"\n  {k} = {theirs[k]!r} there, {ours[k]!r} here" for k in MATCHING if theirs[k] != ours[k]]
    if differ:
        raise ConfigError(f"{FIELD} = {given!r}: its run differs from this one in what the networks are or what the "
                          f"critic values; allowed: a checkpoint with this run's values, or none:{''.join(differ)}")
    first, count = source.run.seed, source.run.num_seeds
    if not (first <= config.run.seed and config.run.seed + config.run.num_seeds <= first + count):
        raise ConfigError(f"{FIELD} = {given!r} holds seeds {first}..{first + count - 1}; run.seed = "
                          f"{config.run.seed} with num_seeds = {config.run.num_seeds} is out of range; allowed: seeds "
                          "among the checkpoint's")
    return path


def started_from(trainer: Trainer, path: Path) -> RunnerState:
    """A fresh runner whose seeds hold the actor, critic and curriculum level of ``path``'s same seeds (the level
    kept within the run's curriculum; without one, the run's a_max), each with a fresh Adam state."""
    config = trainer.config
    meta, payload = checkpoint.read_header(path)
    raw = serialization.msgpack_restore(payload)
    index = np.arange(config.run.num_seeds) + config.run.seed - from_dict(meta["config"]).run.seed

    def take(x):
        return jnp.asarray(np.asarray(x)[index])

    levels = np.full(config.run.num_seeds, config.enemy_max_accel, np.float32)
    if config.curriculum.start is not None:
        levels = np.clip(np.asarray(raw["level"], np.float32)[index], config.curriculum.start, config.enemy_max_accel)
    runner = trainer.init(trainer.seed_keys(), jnp.asarray(levels))
    params = {part: jax.tree_util.tree_map(take, raw["params"][part]) for part in ("actor", "critic")}
    shapes = jax.tree_util.tree_map(jnp.shape, (runner.params, params))
    if jax.tree_util.tree_structure(runner.params) != jax.tree_util.tree_structure(params) or shapes[0] != shapes[1]:
        raise ConfigError(f"{FIELD} = {config.warm_start.checkpoint!r}: its networks' shapes differ from this run's")
    return runner._replace(params=params, opt_state=jax.vmap(trainer.optimizer.init)(params))
