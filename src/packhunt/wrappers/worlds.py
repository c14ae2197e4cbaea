"""The batched env's device side (:mod:`packhunt.wrappers.vector`): N worlds of the vmapped core, their state
(:class:`Worlds`), the jitted programs that start, step, refill and describe them (:func:`compiled_programs`), and
the packed float32 output those programs return and :func:`unpack` reads on the host.

One step is ONE jitted, vmapped call: the core's step of every world, the autoreset of the worlds that ended, the
gather of the acting UAVs' observations and rewards, packed into one array ``[num_envs, packed_width(12 k)]``
(observation, final observation, reward and the integer columns of :data:`INT_FIELDS`, exact as floats below 2^24).
The worlds' next episodes are laid out ahead, :data:`QUEUED_STARTS` per world, by another program.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from packhunt.core.env import PackHuntEnv, hold
from packhunt.params import UAVS_PER_GROUP, EnvParams, param_names
from packhunt.sim import reward, swarm
from packhunt.sim.state import EnvState

# Columns of the packed step output: the observation, the final observation, the reward, then integers.
INT_FIELDS = ("terminated", "truncated", "outcome", "handover", "final_uav", "final_attack_group", "final_steps",
              "uav", "attack_group", "steps")


def packed_width(obs_size: int) -> int:
    """Columns of the packed output for observations of ``obs_size`` (12 k with ``obs_stack`` k)."""
    return 2 * obs_size + 1 + len(INT_FIELDS)



class Worlds(NamedTuple):
    """The device state of N worlds: the core's states ``[N, ...]``, each world's key ``[N, 2]``, the starts of
    its next :data:`QUEUED_STARTS` episodes ``[N, Q, ...]``, the episode index of the first of them ``[N]``
    and how many of them it has used ``[N]``."""

    state: EnvState
    key: jax.Array
    starts: EnvState
    first: jax.Array
    used: jax.Array


# Each world's next episodes are laid out ahead, Q at a time, by a program of their own: the step then holds no
# reset, so it compiles to the core's vmapped step and costs no layout draw per world and step.
QUEUED_STARTS = 4
# Every EnvParams field but enemy_max_accel travels as one float32 vector (one argument of the program, not 29).
SHARED_FIELDS = tuple(f for f in param_names() if f != "enemy_max_accel")


def all_act(core: PackHuntEnv) -> bool:
    """Whether every UAV acts on its policy (the group, or a swarm without grouping)."""
    return core.n_groups == 1 or not core.config.grouping


def agents_per_world(core: PackHuntEnv) -> int:
    return core.n_uavs if all_act(core) else UAVS_PER_GROUP


def first_acting(core: PackHuntEnv, state: EnvState, params: EnvParams):
    """The swarm index of the first UAV whose action counts in ``state``'s next step (the attack group's first
    UAV; 0 where every UAV acts), ``[]`` int32; the acting UAVs are ``first .. first + A - 1``."""
    if all_act(core):
        return jnp.zeros((), jnp.int32)
    return swarm.attack_first(core.core_state(state).enemy_pos[0], params.field_length, core.n_groups)


def acting_uavs(core: PackHuntEnv, state: EnvState, params: EnvParams):
    """The swarm indices of the UAVs whose actions count in ``state``'s next step: ``[A]`` int32."""
    return first_acting(core, state, params) + jnp.arange(agents_per_world(core), dtype=jnp.int32)


def acting_terms(core: PackHuntEnv, state: EnvState, first, params: EnvParams) -> dict:
    """The terms of eq. (48) of the UAVs ``first .. first + A - 1`` in ``state`` (:func:`packhunt.sim.reward.reward_terms`),
    each ``[A]``."""
    world, cfg = core.core_state(state), core.config
    pos = jax.lax.dynamic_slice_in_dim(world.uav_pos, first, agents_per_world(core))
    return reward.reward_terms(pos, world.enemy_pos, world.base, world.step, world.outcome, params, cfg.dt, cfg.t_max)


def acting_view(core: PackHuntEnv, state: EnvState, first, params: EnvParams):
    """``(obs [A, 12 k], reward [A])`` of the UAVs ``first .. first + A - 1`` after a step to ``state``: eq. (40)
    (stacked, for a :class:`~packhunt.core.env.StackedEnv`) and eq. (48) as the core's step computes them
    (``core.observe_group``, :mod:`packhunt.sim.reward`), for these UAVs only, so that a swarm's step costs no
    reward of its backups (and, for k = 1, no observation of them)."""
    return core.observe_group(state, first), reward.total_reward(acting_terms(core, state, first, params), params)


def world_params(shared, enemy_max_accel) -> EnvParams:
    """One world's :class:`EnvParams` from the shared vector of :data:`SHARED_FIELDS` and its enemy a_max."""
    return EnvParams(**{name: shared[i] for i, name in enumerate(SHARED_FIELDS)}, enemy_max_accel=enemy_max_accel)


def _pack(obs, final_obs, reward, ints):
    """``[A, packed_width(12 k)]`` float32: ``obs [A, 12 k]``, ``final_obs [A, 12 k]``, ``reward [A]``, then the
    integer columns of :data:`INT_FIELDS` (each ``[]`` or ``[A]``) as floats."""
    n = obs.shape[0]
    # Materialise the pieces first: fused into the concatenation, XLA recomputed the observations per output element
    # (a 154 us concatenate fusion of 256 worlds' step in a jax.profiler trace; the group step went 450 -> 360 us).
    obs, final_obs, reward = jax.lax.optimization_barrier((obs, final_obs, reward))
    columns = jnp.stack([jnp.broadcast_to(jnp.asarray(v, jnp.int32), (n,)) for v in ints], axis=1)
    return jnp.concatenate([obs, final_obs, reward[:, None], columns.astype(jnp.float32)], axis=1).astype(jnp.float32)


def _describe(core: PackHuntEnv, state: EnvState, params: EnvParams):
    """The packed view of ``state`` as it is (no step: zero rewards, no flags)."""
    uavs = acting_uavs(core, state, params)
    obs = core.observe(state)[uavs]
    world = core.core_state(state)
    attacker = swarm.attack_group(world.enemy_pos[0], params.field_length, core.n_groups)
    none = jnp.zeros((), jnp.int32)
    ints = (none, none, world.outcome, none, uavs, attacker, world.step, uavs, attacker, world.step)
    return _pack(obs, obs, jnp.zeros(uavs.shape[0], jnp.float32), ints)


def _starts(core: PackHuntEnv, key, first, params: EnvParams) -> EnvState:
    """Episodes ``first .. first + Q - 1`` of world ``key``: ``core.reset(fold_in(key, j))``, ``[Q, ...]``."""
    episodes = first + jnp.arange(QUEUED_STARTS, dtype=jnp.int32)
    return jax.vmap(lambda j: core.reset(jax.random.fold_in(key, j), params)[1])(episodes)


def episode_step_key(core: PackHuntEnv, key, episode):
    """The key of the steps of a world's episode ``episode`` (the world's ``key``): None for an env that does not
    sense (its step draws nothing), else ``fold_in(fold_in(key, episode), 1)``, the reset's key folded as PettingZoo's
    wrapper folds it; the sensing folds in the step count itself (decision W11)."""
    if not core.config.sensing:
        return None
    return jax.random.fold_in(jax.random.fold_in(key, episode), 1)


def _world_step(core: PackHuntEnv, decision_period: int, potential_gamma: float | None, state: EnvState,
                starts: EnvState, used, key, first_episode, actions, params: EnvParams):
    """One world's step with autoreset: ``(state, used, packed [A, packed_width(12 k)])``.

    ``actions [A]`` go to the acting UAVs of ``state``; the others take 0 (ignored by the core). With a
    ``decision_period`` p > 1 they hold for up to p steps of dt (:func:`packhunt.core.env.hold`, as ``packhunt eval``
    plays: a group that takes over the attack inside them flies action 0, under its PD controller before), the
    acting UAVs' rewards summed. With ``potential_gamma`` the acting UAVs are paid eq. (48)'s potential form
    instead, ``omega_s suc(s') + gamma Phi(s') - Phi(s)`` over the (held) step (:func:`packhunt.sim.reward.potential_reward`,
    as the trainer's ``reward='potential'``). A world whose episode ends takes its next queued start.
    """
    first = first_acting(core, state, params)
    actions = actions.astype(jnp.int32)
    full = actions if all_act(core) else jax.lax.dynamic_update_slice_in_dim(
        jnp.zeros(core.n_uavs, jnp.int32), actions, first, 0)
    step_key = episode_step_key(core, key, first_episode + used - 1)  # the episode now played: its queue's used-th
    obs, after, rew, terminated, truncated, _ = hold(core, decision_period).step(step_key, state, full, params)
    ended = terminated | truncated
    fresh = jax.tree_util.tree_map(lambda x: x[jnp.minimum(used, QUEUED_STARTS - 1)], starts)
    nxt = jax.tree_util.tree_map(lambda f, a: jnp.where(ended, f, a), fresh, after)
    next_first = first_acting(core, nxt, params)
    if all_act(core):
        final_obs, final_reward = obs, rew
        next_obs = jnp.where(ended, core.observe(fresh), obs)
    elif decision_period == 1:  # the core's observation and reward of all 4G UAVs go unused, and XLA drops them
        final_obs, final_reward = acting_view(core, after, first, params)
        next_obs = acting_view(core, nxt, next_first, params)[0]
    else:  # the held steps' rewards of the UAVs that acted, summed (each UAV's reward is its own)
        final_obs = core.observe_group(after, first)
        final_reward = jax.lax.dynamic_slice_in_dim(rew, first, UAVS_PER_GROUP)
        next_obs = acting_view(core, nxt, next_first, params)[0]
    if potential_gamma is not None:  # the same UAVs' terms before and after: their own potential, never another's
        phi_now = reward.potential(acting_terms(core, state, first, params), params)
        final_reward = reward.potential_reward(acting_terms(core, after, first, params), phi_now, terminated,
                                               potential_gamma, params)
    handover = first_acting(core, after, params) != first
    world_after, world_next = core.core_state(after), core.core_state(nxt)
    final_attacker = swarm.attack_group(world_after.enemy_pos[0], params.field_length, core.n_groups)
    attacker = swarm.attack_group(world_next.enemy_pos[0], params.field_length, core.n_groups)
    slots = jnp.arange(agents_per_world(core), dtype=jnp.int32)
    ints = (terminated, truncated | (handover & ~terminated), world_after.outcome, handover, first + slots,
            final_attacker, world_after.step, next_first + slots, attacker, world_next.step)
    return nxt, used + ended.astype(jnp.int32), _pack(next_obs, final_obs, final_reward, ints)


@functools.lru_cache(maxsize=None)
def compiled_programs(core: PackHuntEnv, decision_period: int = 1, potential_gamma: float | None = None):
    """``(begin, step, refill, describe)`` jitted over a batch of worlds for ``core``'s config and a policy deciding
    every ``decision_period`` steps, paid eq. (48) or its potential form (``potential_gamma``; equal ones share them).
    ``shared`` is the float32 vector of :data:`SHARED_FIELDS`, ``accels`` the worlds' enemy a_max
    ``[N]``.

    * ``begin(worlds, shared, accels) -> (worlds, packed [N A, packed_width(12 k)])``: after a refill from episode 0 (a
      reset), each world starts its first queued episode (the layouts compile once, in ``refill``);
    * ``step(states, starts, used, keys, first, actions [N, A], shared, accels) -> (states, used, packed)`` (``keys``
      and ``first`` the worlds', for the step keys of an env that senses);
    * ``refill(worlds, shared, accels) -> worlds``: each world's queue from its next unused episode on;
    * ``describe(states, shared, accels) -> packed``: the view of given states.
    """
    width = packed_width(core.obs_size)

    def batched(fn):
        def run(*args):
            *leading, shared, accels = args
            return jax.vmap(lambda *a: fn(*a[:-1], world_params(shared, a[-1])))(*leading, accels)
        return run

    def refill(worlds, shared, accels):
        first = worlds.first + worlds.used
        starts = batched(functools.partial(_starts, core))(worlds.key, first, shared, accels)
        return worlds._replace(starts=starts, first=first, used=jnp.zeros_like(worlds.used))

    def begin(worlds, shared, accels):
        states = jax.tree_util.tree_map(lambda x: x[:, 0], worlds.starts)
        return worlds._replace(state=states, used=jnp.ones_like(worlds.used)), describe(states, shared, accels)

    def step(states, starts, used, keys, first, actions, shared, accels):
        states, used, packed = batched(functools.partial(_world_step, core, decision_period, potential_gamma))(
            states, starts, used, keys, first, actions, shared, accels)
        return states, used, packed.reshape(-1, width)

    def describe(states, shared, accels):
        return batched(functools.partial(_describe, core))(states, shared, accels).reshape(-1, width)

    return jax.jit(begin), jax.jit(step), jax.jit(refill), jax.jit(describe)


def unpack(packed) -> dict[str, np.ndarray]:
    """The packed output on the host: ``obs``, ``final_obs``, ``reward`` and every :data:`INT_FIELDS` column."""
    host = np.array(packed)  # one transfer, a writable copy
    n = (host.shape[1] - 1 - len(INT_FIELDS)) // 2  # the observation's size, 12 k
    out = {"obs": host[:, :n], "final_obs": host[:, n:2 * n], "reward": host[:, 2 * n]}
    ints = host[:, 2 * n + 1:].astype(np.int32)
    for i, name in enumerate(INT_FIELDS):
        out[name] = ints[:, i]
    out["terminated"], out["truncated"], out["handover"] = (out[k].astype(bool) for k in
                                                            ("terminated", "truncated", "handover"))
    return out
