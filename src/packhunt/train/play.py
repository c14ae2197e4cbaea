"""The env a trained policy plays in: the one place a checkpoint's world and its actor's env are worked out.

From a checkpoint's :class:`~packhunt.train.config.TrainConfig`, as gymnax's ``make()`` gives ``(env, params)``:

    env, params = play_env(config, "swarm", world="paper", enemy_max_accel=0.75)

``env`` is :func:`packhunt.core.env.actor_env` of the policy's ``obs_stack`` and ``decision_period`` over the plain env
of its action space (:func:`plain_env`, for the evaluations that wrap the plain env themselves). ``world`` is ``'own'``
(the world it was trained in: its stored EnvParams overrides, a swarm keeping its own field_length, ``warn`` says so)
or ``'paper'`` (Table 1's world: no overrides); the ``overrides`` given go on top of either. ``app.trained``, the
report, and the wrappers' ``checkpoint=`` path all build their env here.
"""

from __future__ import annotations

from typing import Any

from packhunt.core.env import actor_env
from packhunt.core.factory import make
from packhunt.params import ConfigError, world_for_scenario
from packhunt.train.config import TrainConfig

WORLDS = ("own", "paper")
"""the worlds a trained policy plays in: the one it was trained in, or the paper's (Table 1)."""


def play_overrides(config: TrainConfig, scenario: str, /, world: str = "own", warn=None,
                   **overrides) -> dict[str, Any]:
    """The EnvParams overrides of an env of ``scenario`` in ``world`` for the policy of ``config``: ``'own'``, its
    stored world (a swarm keeps its own field_length, ``warn(message)`` says so), or ``'paper'``, none; with
    ``overrides`` on top."""
    if world not in WORLDS:
        raise ConfigError(f"world = {world!r} is not known; allowed: 'own' or 'paper'")
    stored = world_for_scenario(config.env_overrides, scenario, warn) if world == "own" else {}
    return {**stored, **overrides}


def plain_env(config: TrainConfig, scenario: str, /, groups: int | None = None, world: str = "own", warn=None,
              **overrides):
    """``(env, params)``: the plain env of ``scenario`` and ``groups`` in the policy's action space and in ``world``
    (:func:`play_overrides`), for the evaluations that wrap it in the policy's env themselves
    (:meth:`packhunt.app.trained.TrainedPolicy.grid`)."""
    return make(scenario, groups=groups, action_space=config.action_space,
                **play_overrides(config, scenario, world, warn, **overrides))


def policy_env(config: TrainConfig, env):
    """The env the policy of ``config`` plays in over a plain ``env``: :func:`packhunt.core.env.actor_env` of its
    ``obs_stack`` and ``decision_period`` (``env`` itself for 1 and 1)."""
    return actor_env(env, config.actor.obs_stack, config.actor.decision_period)


def play_env(config: TrainConfig, scenario: str, /, groups: int | None = None, world: str = "own", warn=None,
             **overrides):
    """``(env, params)``: the env the policy of ``config`` plays in (:func:`policy_env` of :func:`plain_env`) and its
    params, for ``scenario`` and ``groups`` in ``world`` with ``overrides`` on top."""
    env, params = plain_env(config, scenario, groups, world, warn, **overrides)
    return policy_env(config, env), params
