"""The environment as a JaxMARL ``MultiAgentEnv`` (jaxmarl 0.2.0): pure functions of keys and states, dicts of agents,
``jit``- and ``vmap``-able as JaxMARL's own environments are.

    from packhunt.wrappers.jaxmarl import jaxmarl_env
    env = jaxmarl_env("swarm", groups=3)          # or PackHuntJaxMARLEnv(*packhunt.make("group")), any actor env
    obs, state = env.reset(key)                   # {"uav_0": float32 [12], ..., "uav_11": ..., "world_state": [69]}
    obs, state, rewards, dones, infos = env.step(key, state, {"uav_0": 3, ..., "uav_11": 0})
    avail = env.get_avail_actions(state)          # {"uav_0": bool [9], ...}

It wraps the functional env (:class:`packhunt.core.env.PackHuntEnv`, or its :func:`~packhunt.core.env.actor_env`
of ``obs_stack`` frames deciding every ``decision_period`` steps) and its ``EnvParams``; its ``step_env`` is that env's
``step``, and JaxMARL's ``MultiAgentEnv.step`` adds the auto-reset (a new episode when ``dones["__all__"]``, its key
split off as :class:`packhunt.AutoResetWrapper` splits it, so the two step alike). ``jaxmarl`` is optional: only this
module imports it (``pip install 'packhunt[jaxmarl]'``).

Agents: ``uav_0 .. uav_{k-1}`` (``k = 4 G``; UAVs ``4g .. 4g+3`` are group ``g``), every UAV, as in PettingZoo; the
set never changes, so every array keeps its shape under ``vmap``. ``obs[agent]`` is eq. (40) (``12 obs_stack`` values,
newest frame first), ``obs["world_state"]`` the centralised critic's input, every group's global state flattened
(``[23 G]``, what the trainer's critic and PettingZoo's ``state()`` take: :func:`packhunt.wrappers.spaces.world_state`),
``rewards[agent]`` eq. (48), float32 ``[]``.

Decisions (docs/decisions.md, E8):

* **A backup UAV is an agent whose actions are ignored and whose available actions are masked.** While its group is
  a backup group (the enemy outside its zone) the PD controller of §3.2 flies it, whatever it is given, as in the
  PettingZoo wrapper; ``get_avail_actions(state)`` allows it id 0 alone (the id ``packhunt eval`` and the trainer give
  a backup: it flies it only if its group takes over the attack inside a held step), every action to the attack
  group. It is not done (``dones[agent]`` is the episode's end for every agent, as all UAVs end together): its group
  may take over. It is not left out: a changing agent set would change the arrays' shapes at every handover.
* **One step is one decision of the env it wraps, as in PettingZoo**: one step of dt by default; with
  ``decision_period = k`` (or a checkpoint's) the actions are held for up to ``k`` steps of dt and the rewards summed
  (:func:`packhunt.core.env.hold`), the observation stack still shifting every dt.

``dones`` holds ``done = terminated | truncated`` for every agent and ``"__all__"``. ``infos`` holds per-agent arrays
``[k]``, as JaxMARL's ``LogWrapper`` and baselines expect them (these reshape every info to the actors' batch):
``"outcome"`` (the code of :class:`packhunt.Outcome` of the state ``step_env`` reached, 0 while running),
``"terminated"``, ``"truncated"``, ``"attack_group"`` and ``"is_backup"`` (the roles of that state: whose actions the
next step ignores, decision E2) and ``"steps"`` (its steps of dt: at an episode's end the episode's length). After an
auto-reset the next step's roles are those of the new episode: take the mask from ``get_avail_actions(state)``.

Spaces (:mod:`jaxmarl.environments.spaces`): ``observation_space(agent)`` a ``Box`` of PettingZoo's bounds
(:func:`~packhunt.wrappers.spaces.observation_bounds`), ``action_space(agent)`` a ``Discrete(9)`` (bio) or
``Discrete(5)`` (original), ``world_state_space`` a ``Box`` of :func:`~packhunt.wrappers.spaces.state_bounds`.
``observation_spaces`` holds the agents alone, as ``CTRolloutManager`` sizes its padding from it. The params are
fixed when the env is made (JaxMARL's ``reset`` and ``step`` take none): an env a world.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

try:
    from jaxmarl.environments.multi_agent_env import MultiAgentEnv
    from jaxmarl.environments.spaces import Box, Discrete
except ImportError as err:  # pragma: no cover (the tests skip without jaxmarl)
    raise ImportError("packhunt.wrappers.jaxmarl needs jaxmarl: pip install 'packhunt[jaxmarl]' "
                      f"(jaxmarl==0.2.0) ({err})") from err

from packhunt.core.env import ACTOR_ENVS, actor_env
from packhunt.params import ConfigError, EnvParams
from packhunt.wrappers.spaces import (actor_settings, core_env, next_roles, observation_bounds, state_bounds,
                                      world_state)

BACKUP_ACTION = 0
"""the one action a backup UAV is allowed: the id ``packhunt eval`` and the trainer give it."""


class PackHuntJaxMARLEnv(MultiAgentEnv):
    """``env`` (a :data:`packhunt.core.env.ACTOR_ENVS`: ``packhunt.make``'s env, or its ``stack``, ``hold`` or
    ``actor_env``) with ``params`` as a JaxMARL ``MultiAgentEnv``; see the module's docstring."""

    def __init__(self, env, params: EnvParams):
        if not isinstance(env, ACTOR_ENVS):
            raise ConfigError(f"env is a {type(env).__name__}; allowed: an env of packhunt.make, stack, hold or "
                              "actor_env (JaxMARL's step resets finished episodes itself: not an AutoResetWrapper)")
        super().__init__(num_agents=env.n_uavs)
        self.env, self.params = env, params
        self.decision_period = getattr(env, "decision_period", 1)
        config = env.config
        self.agents = [f"uav_{i}" for i in range(env.n_uavs)]
        bounds = np.tile(observation_bounds(params, config.scenario, config.groups), env.obs_stack)
        self.observation_spaces = {a: Box(-bounds, bounds, (env.obs_size,)) for a in self.agents}
        self.action_spaces = {a: Discrete(env.n_actions) for a in self.agents}
        low, high = state_bounds(params, config.scenario, config.groups, config.max_steps, config.dt, config.t_max)
        self.world_state_space = Box(low, high, low.shape)
        self.world_state_size = int(low.shape[0])

    @property
    def agent_classes(self) -> dict:
        """One class: every UAV plays the one shared policy (the attack group's role moves between groups)."""
        return {"uav": list(self.agents)}

    @partial(jax.jit, static_argnums=(0,))
    def reset(self, key):
        """A new episode (the env's ``reset(key, params)``): ``(obs, state)``."""
        obs, state = self.env.reset(key, self.params)
        return self._observations(obs, state), state

    def step_env(self, key, state, actions: dict):
        """One decision of the env (no reset: ``step`` adds it): ``(obs, state, rewards, dones, infos)``."""
        ids = jnp.stack([jnp.asarray(actions[agent]) for agent in self.agents]).astype(jnp.int32)
        obs, state, reward, terminated, truncated, _ = self.env.step(key, state, ids, self.params)
        done = terminated | truncated
        world = self.env.core_state(state)
        attack_group, is_backup = next_roles(self.env, state, self.params)
        per_agent = lambda x: jnp.broadcast_to(x, (self.num_agents,))  # noqa: E731
        infos = {"outcome": per_agent(world.outcome), "terminated": per_agent(terminated),
                 "truncated": per_agent(truncated), "attack_group": per_agent(attack_group), "is_backup": is_backup,
                 "steps": per_agent(world.step)}
        rewards = {agent: reward[i] for i, agent in enumerate(self.agents)}
        dones = {**dict.fromkeys(self.agents, done), "__all__": done}
        return self._observations(obs, state), state, rewards, dones, infos

    def get_obs(self, state) -> dict:
        """Every agent's observation of ``state`` and its ``"world_state"``."""
        return self._observations(self.env.observe(state), state)

    @partial(jax.jit, static_argnums=(0,))
    def get_avail_actions(self, state) -> dict:
        """``{agent: bool [n_actions]}``: every action for the attack group, id 0 alone for a backup UAV."""
        _, is_backup = next_roles(self.env, state, self.params)
        only_backup_action = jnp.arange(self.env.n_actions) == BACKUP_ACTION
        mask = ~is_backup[:, None] | only_backup_action[None, :]
        return {agent: mask[i] for i, agent in enumerate(self.agents)}

    def _observations(self, obs, state) -> dict:
        return {**{agent: obs[i] for i, agent in enumerate(self.agents)}, "world_state": world_state(self.env, state)}


def jaxmarl_env(scenario: str = "group", groups: int | None = None, action_space: str | None = None,
                obs_stack: int | None = None, decision_period: int | None = None, checkpoint=None,
                **params) -> PackHuntJaxMARLEnv:
    """A :class:`PackHuntJaxMARLEnv` made as :func:`packhunt.wrappers.parallel_env` makes PettingZoo's: ``action_space``
    'bio' (default) or 'original', ``obs_stack`` frames of eq. (40), one decision every ``decision_period`` steps of dt
    (default 1 and 1), or those of ``checkpoint`` (a file or run folder; its world too); ``params`` set EnvParams
    fields (or ``dt``, ``t_max``) by name. Checked before anything is compiled (``ConfigError``)."""
    action_space, obs_stack, decision_period = actor_settings(action_space, obs_stack, decision_period, checkpoint)
    env, env_params = core_env(scenario, groups, action_space, checkpoint, params)
    return PackHuntJaxMARLEnv(actor_env(env, obs_stack, decision_period), env_params)


__all__ = ["BACKUP_ACTION", "PackHuntJaxMARLEnv", "jaxmarl_env"]
