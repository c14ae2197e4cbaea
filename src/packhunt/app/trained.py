"""Trained policies: a checkpoint loaded into an actor, the actor's spec, and its evaluation grids.

The application layer under the front-ends: ``cli``, ``report``, ``sweep``, ``export`` and the benchmarks
load a learned policy with :func:`load` (every seed: :func:`load_seeds`; or :func:`load_actor`) and evaluate it with
:meth:`TrainedPolicy.grid` (:meth:`TrainedPolicy.cells`: the cells labelled as ``packhunt eval`` labels them, for
:func:`packhunt.app.results.write_cells`); none of them builds an actor on its own.

    learned = packhunt.load("checkpoints/bio", seed_index=0)   # this module's load: packhunt.app.trained.load
    actions = learned.act(obs)                                   # obs [k, 12 obs_stack] -> int32 [k], greedy
    cells = learned.grid(env, params, "greedy", seed=0, n_episodes=1000, enemy_max_accels=[0.45, 0.6])

A policy trained on ``obs_stack`` stacked observations, deciding every ``decision_period`` steps, plays in
``learned.wrap(env)`` (``packhunt.core.env.actor_env``: the plain env for 1 and 1): :meth:`TrainedPolicy.grid` and
:func:`actor_episode_grid` wrap the plain env they are given themselves; the policy of
:meth:`TrainedPolicy.policy` takes the wrapped env's states, so run its episodes in ``learned.wrap(env)``.
``learned.play_env("swarm", world="paper")`` gives that env and its params in one call, in the world it was trained
in (``world="own"``) or the paper's (:mod:`packhunt.train.play`); ``learned.plain_env(...)`` the plain env for a grid.
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import serialization

from packhunt.app.results import labelled
from packhunt.sim.actions import ACTION_NAMES
from packhunt.core.env import actor_env
from packhunt.core.evaluate import (EpisodeResults, actor_policy, check_mode, choose_actions, grid_cells,
                                    run_episodes_grid, run_seeds_grid)
from packhunt.sim.observe import OBS_SIZE
from packhunt.params import ConfigError, scenario_of
from packhunt.train import checkpoint, play
from packhunt.train.config import TrainConfig, from_dict
from packhunt.train.networks import Actor


class ActorSpec(NamedTuple):
    """What fixes an actor's architecture (and so its compiled programs)."""

    n_actions: int
    hidden: int
    layers: int
    obs_stack: int = 1
    """observations of eq. (40) in its input, newest first: 12 obs_stack values."""
    motion: bool = False
    """the older frames enter as rates (``actor_input='motion'``, :func:`packhunt.train.networks.input_map`)."""
    decision_period: int = 1
    """steps of dt between its decisions: it plays in :func:`packhunt.core.env.hold` of its env (decision T19)."""

    def network(self) -> Actor:
        return Actor(self.n_actions, self.hidden, self.layers, self.obs_stack, self.motion)


def actor_spec(config: TrainConfig) -> ActorSpec:
    """The actor of a training configuration: one logit per action of its space, 12 obs_stack inputs."""
    return ActorSpec(len(ACTION_NAMES[config.action_space]), config.ppo.hidden, config.ppo.layers, config.actor.obs_stack,
                     config.actor.input == "motion", config.actor.decision_period)


def best_seed_index(path, warn=None) -> int:
    """The seed whose greedy policy did best on its run's own held-out episodes (0 if none was scored)."""
    meta, _ = checkpoint.read_header(checkpoint.resolve(path, warn))
    return int(np.argmax(meta.get("best_eval_success", [0.0])))


@dataclasses.dataclass(frozen=True)
class TrainedPolicy:
    """One seed of a checkpoint: its training configuration and its actor's parameters."""

    source: Path
    """the checkpoint file read (a run folder resolves to its best.ckpt, else its latest valid checkpoint)."""
    seed_index: int
    """which of the run's vmapped seeds (its training seed is ``config.run.seed + seed_index``)."""
    config: TrainConfig
    actor_params: Any = dataclasses.field(repr=False)

    @property
    def spec(self) -> ActorSpec:
        return actor_spec(self.config)

    @property
    def obs_stack(self) -> int:
        """observations of eq. (40) the actor sees, stacked (1: eq. 40 alone; a checkpoint older than the field: 1)."""
        return self.config.actor.obs_stack

    @property
    def logits_fn(self):
        """``logits_fn(actor_params, obs [k, 12 obs_stack]) -> [k, n_actions]``."""
        return self.spec.network().apply

    @property
    def action_space(self) -> str:
        """the action space it was trained in: ``'bio'`` (the 9 bio-inspired actions) or ``'original'`` (the 5)."""
        return self.config.action_space

    @property
    def action_names(self) -> tuple[str, ...]:
        """the names of its actions, by id (:data:`packhunt.sim.actions.ACTION_NAMES` of :attr:`action_space`)."""
        return ACTION_NAMES[self.config.action_space]

    def act(self, obs, mode: str = "greedy", key=None):
        """Its actions for ``obs [k, 12 obs_stack]`` (each row one UAV's observation in :meth:`wrap`'s env, e.g. the
        attack group's): int32 ``[k]``, the argmax of its logits (``"greedy"``) or a draw from them (``"sampled"``,
        with ``key``); jitted, one compilation per ``k``."""
        if check_mode(mode) == "sampled" and key is None:
            raise ConfigError("mode = 'sampled' needs a key: act(obs, 'sampled', key)")
        return _act(self.actor_params, jnp.asarray(obs, jnp.float32), key, spec=self.spec, mode=mode)

    def wrap(self, env):
        """The env this policy plays in: :func:`packhunt.core.env.actor_env` of its ``obs_stack`` and ``decision_period``
        (``env``'s core itself for 1 and 1)."""
        return play.policy_env(self.config, env)

    def play_env(self, scenario: str, groups: int | None = None, world: str = "own", warn=None, **overrides):
        """``(env, params)``: the env this policy plays in (:meth:`wrap` of the plain env of its action space) for
        ``scenario`` and ``groups``, in ``world`` ('own': the world it was trained in, a swarm keeping its own
        field_length, ``warn`` says so; 'paper': Table 1's), with EnvParams ``overrides`` on top
        (:func:`packhunt.train.play.play_env`). Run :meth:`policy`'s episodes in it."""
        return play.play_env(self.config, scenario, groups, world, warn, **overrides)

    def plain_env(self, scenario: str, groups: int | None = None, world: str = "own", warn=None, **overrides):
        """``(env, params)`` as :meth:`play_env` gives them, but the plain env, not wrapped: what :meth:`grid`,
        :meth:`cells` and :func:`actor_episode_grid` take (they wrap it themselves)."""
        return play.plain_env(self.config, scenario, groups, world, warn, **overrides)

    def policy(self, env, mode: str = "greedy"):
        """The actor as a policy of ``wrap(env)`` (see :func:`packhunt.core.evaluate.actor_policy`): it takes that
        env's states, so run its episodes in ``wrap(env)`` (for ``obs_stack`` 1, ``env`` itself)."""
        return actor_policy(self.logits_fn, self.actor_params, self.wrap(env), mode)

    @property
    def world(self) -> dict:
        """The EnvParams overrides of the world it was trained in ({}: the paper's world, and every checkpoint
        written before worlds were stored)."""
        return self.config.env_overrides

    def world_for(self, scenario: str, warn=None) -> dict:
        """:attr:`world` as it applies to ``scenario``: a swarm keeps its own field_length (``warn`` says so)."""
        return play.play_overrides(self.config, scenario, "own", warn)

    def grid(self, env, params, mode: str, seed: int, n_episodes: int, enemy_max_accels, lanes: int | None = None):
        """:func:`evaluate_actor_grid` of this policy: one result cell per enemy a_max."""
        return evaluate_actor_grid(env, params, self.spec, self.actor_params, mode, seed, n_episodes, enemy_max_accels,
                                   lanes)

    @property
    def train_seed(self) -> int:
        """the seed this policy was trained with: the run's seed plus :attr:`seed_index`."""
        return self.config.run.seed + self.seed_index

    def cells(self, env, params, mode: str, seed: int, n_episodes: int, enemy_max_accels, scenario: str | None = None,
              policy: str | None = None, lanes: int | None = None) -> list[dict]:
        """:meth:`grid`'s cells labelled as ``packhunt eval`` labels a checkpoint's (:func:`packhunt.app.results.labelled`):
        ``policy`` (default: the checkpoint file read), the mode, the scenario (default: 'group' for one group, else
        'swarm'), the action space and the checkpoint file, and also the seed index and :attr:`train_seed`."""
        scenario = scenario or scenario_of(env.n_groups)
        return labelled(self.grid(env, params, mode, seed, n_episodes, enemy_max_accels, lanes),
                        policy=str(self.source) if policy is None else policy, mode=mode, scenario=scenario,
                        action_space=self.config.action_space, checkpoint=str(self.source), seed_index=self.seed_index,
                        train_seed=self.train_seed)


@functools.partial(jax.jit, static_argnames=("spec", "mode"))
def _act(actor_params, obs, key, *, spec: ActorSpec, mode: str):
    return choose_actions(spec.network().apply(actor_params, obs), mode, key)


def load(path, seed_index: int | None = 0, warn=None) -> TrainedPolicy:
    """Seed ``seed_index`` of a checkpoint file or run folder (``None``: :func:`best_seed_index`), as a
    :class:`TrainedPolicy`: its actions (:meth:`~TrainedPolicy.act`), its action space and the env it plays in
    (:meth:`~TrainedPolicy.play_env`). ``packhunt.load`` is this function.

    A checkpoint written before a field of :class:`TrainConfig` was added or renamed loads with that
    field at its default or under its new name. An out-of-range index raises :class:`ConfigError`.
    """
    source = checkpoint.resolve(path, warn)
    meta, payload = checkpoint.read_header(source)
    config = from_dict(meta["config"])
    if seed_index is None:
        seed_index = best_seed_index(source)
    if not 0 <= seed_index < config.run.num_seeds:
        raise ConfigError(f"--seed-index {seed_index} is out of range; allowed: 0 to {config.run.num_seeds - 1}")
    raw = serialization.msgpack_restore(payload)
    actor_params = jax.tree_util.tree_map(lambda x: x[seed_index], raw["params"]["actor"])
    inputs = np.shape(actor_params["params"]["Dense_0"]["kernel"])[0]
    if inputs != OBS_SIZE * config.actor.obs_stack:
        raise ConfigError(f"checkpoint {source}: its actor takes {inputs} inputs, but obs_stack = {config.actor.obs_stack} "
                          f"means {OBS_SIZE * config.actor.obs_stack}")
    return TrainedPolicy(source, seed_index, config, actor_params)


def load_seeds(path, warn=None) -> list[TrainedPolicy]:
    """Every seed of a checkpoint file or run folder, in order, all from the one file it resolves to."""
    first = load(path, 0, warn)
    return [first] + [load(first.source, i) for i in range(1, first.config.run.num_seeds)]


def load_actor(path, seed_index: int = 0, warn=None):
    """``(logits_fn, actor_params, train_config)`` of seed ``seed_index`` of a checkpoint file or run folder."""
    learned = load(path, seed_index, warn)
    return learned.logits_fn, learned.actor_params, learned.config


@functools.partial(jax.jit, static_argnames=("env", "actor_spec", "mode", "n_episodes", "lanes"))
def actor_episode_grid(params, key, actor_params, enemy_max_accels, *, env, actor_spec, mode, n_episodes,
                       lanes) -> EpisodeResults:
    """``n_episodes`` fresh episodes of an actor at each enemy a_max, one compiled program whose actor
    parameters and accelerations are arguments: results ``[len(enemy_max_accels), n_episodes]``. ``env`` is the
    plain env: the episodes run in ``packhunt.core.env.actor_env`` of the spec's obs_stack and decision_period."""
    env = actor_env(env, actor_spec.obs_stack, actor_spec.decision_period)
    policy = actor_policy(actor_spec.network().apply, actor_params, env, mode)
    return run_episodes_grid(env, params, policy, key, n_episodes, "enemy_max_accel", enemy_max_accels, lanes)


def evaluate_actor_grid(env, params, spec, actor_params, mode: str, seed: int, n_episodes: int, enemy_max_accels,
                        lanes: int | None = None) -> list[dict]:
    """:func:`packhunt.core.evaluate.evaluate_grid` for an actor ``ActorSpec(*spec).network()`` whose parameters are an argument of
    the compiled program, so every checkpoint of one architecture (seeds, runs) shares one compilation."""
    accels = [float(a) for a in enemy_max_accels]
    result = actor_episode_grid(params, jax.random.PRNGKey(seed), actor_params, jnp.asarray(accels, jnp.float32),
                                env=env, actor_spec=ActorSpec(*spec), mode=mode, n_episodes=n_episodes, lanes=lanes)
    return grid_cells(env, params, result, accels, seed)


@functools.partial(jax.jit, static_argnames=("env", "actor_spec", "n_episodes", "lanes"))
def actor_seeds_grid(params, key, seed_params, greedy, enemy_max_accels, *, env, actor_spec, n_episodes,
                     lanes) -> EpisodeResults:
    """:func:`actor_episode_grid` of ``P`` actors of one spec in one compiled program (``seed_params``' leaves
    ``[P, ...]``), each in its own mode (``greedy [P]`` bool: True greedy, False sampled): results ``[P,
    len(enemy_max_accels), n_episodes]``, each policy's those of :func:`actor_episode_grid` of its parameters and
    mode (:func:`packhunt.core.evaluate.run_seeds_grid`; ``lanes`` a policy). One compile serves both modes. Measured
    against the policies one by one (``benchmarks/eval_throughput.py --seeds``), not used by the report: on the
    2-core CPU it ran no faster in the group and about 2x slower in the swarm (docs/performance.md)."""
    env = actor_env(env, actor_spec.obs_stack, actor_spec.decision_period)
    apply = actor_spec.network().apply
    return run_seeds_grid(env, params, lambda p: actor_policy(apply, p[0], env, p[1]), (seed_params, greedy), key,
                          n_episodes, "enemy_max_accel", enemy_max_accels, lanes)


@functools.partial(jax.jit, static_argnames=("env", "actor_spec", "n_episodes", "lanes"))
def actor_either_grid(params, key, actor_params, greedy, enemy_max_accels, *, env, actor_spec, n_episodes,
                      lanes) -> EpisodeResults:
    """:func:`actor_episode_grid` with its mode an argument (``greedy``: a bool, True greedy, False sampled), so one
    compiled program plays either mode of every actor of the spec: each step's ``lax.cond`` takes its mode's branch
    (:func:`packhunt.core.evaluate.choose_actions`), and each mode's outcomes and steps are those of
    :func:`actor_episode_grid` in that mode (bit for bit under FMA off, ``tests/test_evaluate.py``)."""
    env = actor_env(env, actor_spec.obs_stack, actor_spec.decision_period)
    policy = actor_policy(actor_spec.network().apply, actor_params, env, greedy)
    return run_episodes_grid(env, params, policy, key, n_episodes, "enemy_max_accel", enemy_max_accels, lanes)


def modes_grid(learned: TrainedPolicy, env, params, modes, seed: int, n_episodes: int, enemy_max_accels,
               lanes: int | None = None) -> dict[str, list[dict]]:
    """``{mode: learned.grid(env, params, mode, ...)}`` for each of ``modes``, one compiled program for every mode and
    every policy of the spec (:func:`actor_either_grid`)."""
    accels = [float(a) for a in enemy_max_accels]
    out = {}
    for mode in modes:
        greedy = jnp.asarray(check_mode(mode) == "greedy")
        result = actor_either_grid(params, jax.random.PRNGKey(seed), learned.actor_params, greedy,
                                   jnp.asarray(accels, jnp.float32), env=env, actor_spec=learned.spec,
                                   n_episodes=n_episodes, lanes=lanes)
        out[mode] = grid_cells(env, params, result, accels, seed)
    return out
