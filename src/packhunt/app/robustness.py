"""A policy against the world the paper assumed away: its cells at every row of a table of sensing settings, one
compiled program per policy and scenario (the a_max an argument), every row the same episodes.

    player = learned_player("checkpoints/bio", mode="sampled")   # or scripted_player("formation")
    cells = player_cells(player, "swarm", (0.45, 0.75), rows, seed=0, episodes=1000)

``rows`` is ``{field: [C] values}`` over the four sensing fields (:func:`sensing_rows`); every env here senses
(``sensing=True``) with the ring held at ``ring`` steps for the whole run, so the row of zeros is the paper's world
in the same program. A learned policy plays in the paper's world plus the non-sensing fields of its own stored world
(its stored sensing fields, or ranges, would override the rows, so they are left out).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from packhunt.app import trained
from packhunt.core.env import actor_env
from packhunt.core.factory import make
from packhunt.core.evaluate import actor_policy, summarize_results
from packhunt.core.scripted import get_policy
from packhunt.core.sweep_eval import run_episodes_cells
from packhunt.params import SENSING_FIELDS, default_groups

RING_S = 1.0
"""the sensing ring of every env here [s]: the longest delay the rows may ask for."""


class Player(NamedTuple):
    """A policy that plays the rows: its label, its mode (None: scripted), its action space, the learned policy
    (None: the scripted one named ``label``)."""

    label: str
    mode: str | None
    action_space: str
    learned: object = None
    world: dict | None = None
    """EnvParams fields a learned player adds to its own stored world (e.g. an estimator's time constants)."""


def learned_player(folder, mode: str, seed_index: int = 0, label: str | None = None,
                   world: dict | None = None) -> Player:
    """Seed ``seed_index`` of the run folder (or checkpoint) ``folder`` playing in ``mode``, ``world``'s EnvParams
    fields (not sensing ones: the rows set those) added to its own stored world."""
    learned = trained.load(folder, seed_index)
    return Player(label or str(folder), mode, learned.action_space, learned, world)


def scripted_player(name: str, action_space: str = "bio") -> Player:
    """The scripted policy ``name`` (:func:`packhunt.core.scripted.get_policy`), deciding on what each UAV senses."""
    return Player(name, None, action_space)


def ring_steps(dt: float) -> int:
    """:data:`RING_S` in steps of ``dt``."""
    return int(round(RING_S / dt))


def sensing_rows(rows: list[dict]) -> dict:
    """``[{field: value}, ...]`` (a field left out is 0) as ``{field: [C] float32}`` over the four sensing fields."""
    return {name: jnp.asarray([float(row.get(name, 0.0)) for row in rows], jnp.float32) for name in SENSING_FIELDS}


def player_env(player: Player, scenario: str, groups: int, dt: float = 0.2):
    """``(env, params)``: the env ``player`` plays in (sensing on, the ring at :data:`RING_S`) and its params; a
    learned player's is the plain env (its episodes run in the actor's env over it, :func:`learned_cells`)."""
    ring = ring_steps(dt)
    if player.learned is None:
        return make(scenario, groups=groups, action_space=player.action_space, dt=dt, sensing=True,
                    max_sensing_delay=ring)
    learned = player.learned
    own = {name: value for name, value in {**learned.world_for(scenario), **(player.world or {})}.items()
           if name not in SENSING_FIELDS}
    return learned.plain_env(scenario, groups, world="paper", sensing=True, max_sensing_delay=ring, **own)


@functools.partial(jax.jit, static_argnames=("env", "actor_spec", "mode", "n_episodes"))
def learned_cells(params, key, table, actor_params, *, env, actor_spec, mode, n_episodes):
    """:func:`~packhunt.core.sweep_eval.run_episodes_cells` of an actor whose parameters are an argument, so every
    seed and run of one architecture shares one compiled program a scenario and table shape: results ``[C, n]``.
    ``env`` is the plain env; the episodes run in its actor env (the spec's obs_stack and decision_period)."""
    env = actor_env(env, actor_spec.obs_stack, actor_spec.decision_period)
    policy = actor_policy(actor_spec.network().apply, actor_params, env, mode)
    return run_episodes_cells(env, params, policy, key, n_episodes, table)


def _player_run(player: Player, env, episodes: int):
    """``run(params, key, rows) -> results [C, n]`` of ``player`` in ``env``."""
    if player.learned is None:
        policy = get_policy(player.label, env)
        return jax.jit(lambda p, k, table: run_episodes_cells(env, p, policy, k, episodes, table))
    learned = player.learned
    return functools.partial(learned_cells, actor_params=learned.actor_params, env=env, actor_spec=learned.spec,
                             mode=player.mode, n_episodes=episodes)


def player_cells(player: Player, scenario: str, enemy_max_accels, rows: dict, seed: int, episodes: int,
                 groups: int | None = None, on_cell=None) -> list[dict]:
    """One summary cell per enemy a_max and row of ``rows`` (:func:`sensing_rows`), each row's cells at one a_max
    one program run (:func:`~packhunt.core.sweep_eval.run_episodes_cells`, compiled once for every a_max), labelled
    with the player, the scenario, the a_max and the row's values; ``on_cell(cells)`` after each a_max."""
    groups = default_groups(scenario) if groups is None else groups
    env, params = player_env(player, scenario, groups)
    run = _player_run(player, env, episodes)
    out = []
    for accel in enemy_max_accels:
        result = run(params.replace(enemy_max_accel=jnp.float32(accel)), jax.random.PRNGKey(seed), rows)
        outcome, steps = np.asarray(result.outcome), np.asarray(result.steps)
        cells = [dict(summarize_results(outcome[i], steps[i], env.config.dt), policy=player.label, mode=player.mode,
                      action_space=player.action_space, scenario=scenario, groups=groups, uavs=env.n_uavs,
                      enemy_max_accel=float(accel), seed=seed,
                      **{name: round(float(rows[name][i]), 6) for name in SENSING_FIELDS})
                 for i in range(outcome.shape[0])]
        if on_cell is not None:
            on_cell(cells)
        out += cells
    return out
