"""Every env the trainer plays in, built from its config in one place (:func:`trainer_envs`): the rollout's groups
(or swarm, for the ablation of grouping), the held-out evaluation's sets, the scripted teacher, the DAgger swarms and
the PPO swarms, each in the config's world (:func:`world`) and with the enemy's a_max spread as the config says
(:func:`spread_enemy`)."""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from packhunt.core.env import AutoResetWrapper, actor_env, hold, stack
from packhunt.core.factory import make
from packhunt.core.scripted import get_policy
from packhunt.params import batch_axes, world_for_scenario
from packhunt.train.config import MIXED_LAYOUT, SPARSE_REWARD, TrainConfig


def on_world(policy, env):
    """A scripted ``policy`` of world states (:class:`~packhunt.sim.state.EnvState`) as a policy of ``env``'s states:
    it reads ``env.core_state(state)`` (the state itself, or a stacked env's world)."""

    def of_env(key, state, params):
        return policy(key, env.core_state(state), params)

    return of_env


def spread_enemy(params, config: TrainConfig, n_envs: int):
    """``(params, vmap axes)`` of ``n_envs`` rollout envs without a curriculum: with ``enemy_max_accel_spread =
    (below, above)``, the enemy's a_max spreads evenly over [a - below, a + above] across the envs (domain
    randomisation); else one row for all (axes None)."""
    if config.enemy_max_accel_spread is None:
        return params, None
    below, above = config.enemy_max_accel_spread
    a = config.enemy_max_accel
    spread = jnp.linspace(a - below, a + above, n_envs, dtype=jnp.float32)
    return params.replace(enemy_max_accel=spread), batch_axes(params, "enemy_max_accel")


def world(config: TrainConfig, scenario: str) -> dict:
    """The EnvParams overrides of every env the trainer builds in ``scenario`` ('group' or 'swarm'): the user's
    world (``config.env``; a swarm keeps its own field_length) and what the layout and the reward set. The one
    place the trainer's envs get their world: the rollout, the held-out evaluation, the curriculum check and the
    DAgger and PPO swarms."""
    out = world_for_scenario(config.env_overrides, scenario)
    if config.layout == "mixed" and scenario == "group":
        out.update(MIXED_LAYOUT)
    if config.reward == "sparse":
        out.update(SPARSE_REWARD)
    return out


def _eval_sets(config: TrainConfig):
    """The held-out evaluation's ``[(env, params)]``: one per scenario of ``eval_scenario`` ('both': group, swarm),
    the params at every ``evaluation.enemy_max_accels``, in the user's world (not the layout's or the reward's)."""
    accels = jnp.asarray(config.eval_enemy_max_accel_values, jnp.float32)
    if config.groups > 1:
        sets = [make("swarm", groups=config.groups, grouping=False, action_space=config.action_space,
                     **world_for_scenario(config.env_overrides, "swarm"))]
    else:
        scenarios = ("group", "swarm") if config.evaluation.scenario == "both" else (config.evaluation.scenario,)
        sets = [make(s, groups=config.evaluation.groups if s == "swarm" else 1, action_space=config.action_space,
                     **world_for_scenario(config.env_overrides, s)) for s in scenarios]
    return [(actor_env(env, config.actor.obs_stack, config.actor.decision_period), params.replace(enemy_max_accel=accels))
            for env, params in sets]


class CloneSwarm(NamedTuple):
    """The swarms of the DAgger rounds (``clone_swarm_envs``): an auto-resetting stacked swarm env, its rollout params
    and their vmap axes, and the teacher on its states."""

    env: object
    params: object
    axes: object
    teacher: object


def _stacked_swarm(config: TrainConfig, groups: int):
    """``(env, params)`` of a swarm of ``groups`` groups at the training a_max, every UAV seeing its own
    ``obs_stack`` frames (a group that takes over attacks with its own past)."""
    env, params = make("swarm", groups=groups, action_space=config.action_space, enemy_max_accel=config.enemy_max_accel,
                       **world(config, "swarm"))
    return stack(env, config.actor.obs_stack), params


def _clone_swarm(config: TrainConfig) -> CloneSwarm:
    env, params = _stacked_swarm(config, config.warm_start.swarm_groups)
    params, axes = spread_enemy(params, config, config.warm_start.swarm_envs)
    teacher = get_policy(config.warm_start.swarm_teacher or config.warm_start.teacher, env)
    return CloneSwarm(AutoResetWrapper(hold(env, config.actor.decision_period)), params, axes, on_world(teacher, env))


class RolloutSwarm(NamedTuple):
    """The swarms of PPO's rollout (``swarm_envs``): an auto-resetting held, stacked swarm env, its params, the
    teacher on its states (None without), and its number of groups."""

    env: object
    params: object
    teacher: object
    groups: int


def _rollout_swarm(config: TrainConfig) -> RolloutSwarm:
    env, params = _stacked_swarm(config, config.ppo.swarm_groups)
    teacher = None if config.warm_start.teacher == "none" else on_world(get_policy(config.warm_start.teacher, env), env)
    return RolloutSwarm(AutoResetWrapper(hold(env, config.actor.decision_period)), params, teacher, config.ppo.swarm_groups)


class TrainerEnvs(NamedTuple):
    """What :func:`trainer_envs` builds."""

    env: object  # the rollout env: auto-resetting, held (actor.decision_period), stacked (actor.obs_stack)
    params: object  # its params at the training a_max
    rollout_params: object  # one row per rollout env where the a_max spreads (rollout_axes), else params
    rollout_axes: object
    eval_sets: list  # [(env, params)] of the held-out evaluation
    teacher: object  # the scripted teacher on the rollout env's states; None from scratch
    clone_swarm: CloneSwarm | None
    ppo_swarm: RolloutSwarm | None
    swarm_rollout_params: object = None
    swarm_axes: object = None
    curriculum_envs: dict | None = None  # {scenario: (actor env, params)} of the curriculum's checks; None without


def _curriculum_envs(config: TrainConfig) -> dict | None:
    """The envs of the curriculum's checks, as the held-out evaluation's (the user's world, not the layout's or
    the reward's): the group, and with ``curriculum.scenario`` 'both' a swarm of ``ppo.swarm_groups`` groups."""
    if config.curriculum.start is None:
        return None
    scenarios = ("group", "swarm") if config.curriculum.scenario == "both" else ("group",)
    out = {}
    for scenario in scenarios:
        env, params = make(scenario, groups=config.ppo.swarm_groups if scenario == "swarm" else 1,
                           action_space=config.action_space, **world_for_scenario(config.env_overrides, scenario))
        out[scenario] = (actor_env(env, config.actor.obs_stack, config.actor.decision_period), params)
    return out


def trainer_envs(config: TrainConfig) -> TrainerEnvs:
    """Every env the trainer of ``config`` plays in (the curriculum checks play the rollout's and the evaluation's
    envs at their level)."""
    if config.groups > 1:  # the ablation of grouping: one policy on the whole swarm
        env, params = make("swarm", groups=config.groups, grouping=False, action_space=config.action_space,
                           enemy_max_accel=config.enemy_max_accel, **world(config, "swarm"))
    else:
        env, params = make("group", action_space=config.action_space, enemy_max_accel=config.enemy_max_accel,
                           **world(config, "group"))
    env = stack(env, config.actor.obs_stack)  # the actor's frames live in the env state (the env itself for 1)
    teacher = None if config.warm_start.teacher == "none" else on_world(get_policy(config.warm_start.teacher, env), env)
    ppo_swarm = _rollout_swarm(config) if config.ppo.swarm_envs else None
    swarm_params, swarm_axes = (None, None) if ppo_swarm is None else spread_enemy(ppo_swarm.params, config,
                                                                                 config.ppo.swarm_envs)
    return TrainerEnvs(
        AutoResetWrapper(hold(env, config.actor.decision_period)), params,
        *spread_enemy(params, config, config.ppo.num_envs), _eval_sets(config), teacher,
        _clone_swarm(config) if config.warm_start.swarm_envs and teacher is not None else None,
        ppo_swarm, swarm_params, swarm_axes, _curriculum_envs(config))
