"""The environment as a PettingZoo ``ParallelEnv``: one episode at a time, numpy in and out.

``env = packhunt.wrappers.pettingzoo.parallel_env("group" | "swarm", groups=G, action_space="bio" | "original", obs_stack=1)``;
``observations, infos = env.reset(seed=0)``;
``observations, rewards, terminations, truncations, infos = env.step({"uav_0": 3, ...})``.

Agents are ``uav_0 .. uav_{k-1}`` (``k = 4 G``; UAVs ``4g .. 4g+3`` form group ``g``, both counted from 0:
``uav_0 .. uav_3`` are group 0, whose zone starts at x = 0, the base's end). Each observation
is eq. (40) as ``np.float32 [obs_size]`` (12 values) in raw metres and m/s, or with ``obs_stack = n`` the
last ``n`` of them, newest first (``12 n`` values, :func:`packhunt.core.env.stack`), each action an id of the env's action space
(9 bio-inspired or 5 original actions), each reward a Python float. With ``decision_period=k`` a step holds the
actions for ``k`` steps of dt (:func:`packhunt.core.env.hold`); ``checkpoint=path`` sets the space, the stack and the
period as that checkpoint's policy was trained. Every UAV ends together, so at the
end of an episode every agent is terminated (success or exposure) or truncated (timeout) and
``agents`` becomes empty.

The JAX core (:class:`~packhunt.core.env.PackHuntEnv`) does the work; its ``reset`` and ``step`` are
compiled once per configuration and shared by every wrapper of that configuration.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
from gymnasium import spaces
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from pettingzoo import ParallelEnv

from packhunt.sim.actions import ACTION_NAMES
from packhunt.core.env import PackHuntEnv, StackedState, actor_env, stack
from packhunt.params import ConfigError, EnvConfig, EnvParams
from packhunt.sim.outcome import Outcome, outcome_name
from packhunt.sim.state import EnvState
from packhunt.viz import plots
from packhunt.wrappers.spaces import (actor_settings, core_env, next_roles, observation_bounds, state_bounds,
                                      world_state)

RENDER_DPI = 80
# The head of _pack's int array: terminated, truncated, the outcome, the attack group, the steps of dt so far.
_N_FLAGS = 5


# -- spaces -----------------------------------------------------------------------------------


# -- the compiled core ------------------------------------------------------------------------
def _pack(core, state, params: EnvParams, obs, reward, terminated, truncated):
    """What the wrapper hands out, in two arrays (one transfer each, not seven).

    ``floats [k, obs_size + 1]``: the observation and the reward of each UAV. ``ints [_N_FLAGS + k]``:
    terminated, truncated, the outcome, the attack group, the steps of dt so far, then whether each UAV is a
    backup. The roles
    are those the next step gives, from the enemy's x in ``state``.
    """
    world = core.core_state(state)
    attacker, is_backup = next_roles(core, state, params)
    floats = jnp.concatenate([obs, jnp.reshape(reward, (-1, 1))], axis=1).astype(jnp.float32)
    flags = jnp.stack([terminated, truncated, world.outcome, attacker, world.step]).astype(jnp.int32)
    return floats, jnp.concatenate([flags, is_backup.astype(jnp.int32)])


def _unpack(packed) -> dict:
    floats, ints = jax.device_get(packed)
    return {"obs": np.array(floats[:, :-1]), "reward": floats[:, -1], "terminated": bool(ints[0]),
            "truncated": bool(ints[1]), "outcome": int(ints[2]), "attack_group": int(ints[3]),
            "steps": int(ints[4]), "is_backup": ints[_N_FLAGS:].astype(bool)}


def _reset_config(config: EnvConfig) -> EnvConfig:
    """The config a compiled reset is made for: the layouts' own (scenario, groups, grouping), and for an env that
    senses what its start reads (the ring, the ranges and dt); the action space and t_max are not in it."""
    plain = EnvConfig(scenario=config.scenario, groups=config.groups, grouping=config.grouping)
    if not config.sensing:
        return plain
    return dataclasses.replace(plain, dt=config.dt, sensing=True, max_sensing_delay=config.max_sensing_delay,
                               sensing_ranges=config.sensing_ranges)


# Layouts depend only on the scenario and the number of groups, so the action spaces, dt and t_max
# of one scenario share a compiled reset (compiling the group's reset is the slowest part); an env that senses
# shares it with those of the same sensing config (:func:`_reset_config`).
@functools.lru_cache(maxsize=None)
def _compiled_reset(config: EnvConfig, obs_stack: int = 1):
    """``(reset, describe)`` jitted for the layouts of ``config`` (a :func:`_reset_config`) and ``obs_stack``
    stacked observations.

    * ``reset(key, params) -> (state, step_key)``;
    * ``describe(state, params) ->`` :func:`_pack` of the state's observation (zero rewards).
    """
    core = stack(PackHuntEnv(config), obs_stack)

    def reset(key, params):
        state = core.reset(key, params)[1]
        return state, jax.random.fold_in(key, 1)

    def describe(state, params):
        no_reward, running = jnp.zeros(core.n_uavs), jnp.zeros((), bool)
        return _pack(core, state, params, core.observe(state), no_reward, running, running)

    return jax.jit(reset), jax.jit(describe)


@functools.lru_cache(maxsize=None)
def _compiled_step(core):
    """``(step, global_state)`` jitted for ``core``'s config, stack and period (a PackHuntEnv, a StackedEnv or a
    HeldEnv of either; equal ones share them).

    * ``step(key, state, actions [k], params) -> (key, state, packed)`` with ``packed`` from :func:`_pack`;
    * ``global_state(state) -> [G * global_state_size]``.
    """

    def step(key, state, actions, params):
        key, step_key = jax.random.split(key)
        obs, state, reward, terminated, truncated, _ = core.step(step_key, state, actions, params)
        return key, state, _pack(core, state, params, obs, reward, terminated, truncated)

    def global_state(state):
        return world_state(core, state)

    return jax.jit(step), jax.jit(global_state)


# -- the environment --------------------------------------------------------------------------
class PackHuntParallelEnv(ParallelEnv):
    """The attack-defense world for PettingZoo; every UAV is an agent.

    Spaces: ``observation_space(agent)`` is a ``Box`` of shape ``(obs_size,)`` float32 (``obs_size = 12
    obs_stack``) with finite bounds that hold in every reachable state (:func:`observation_bounds`, tiled
    ``obs_stack`` times), ``action_space(agent)`` a
    ``Discrete(9)`` (bio) or ``Discrete(5)`` (original); ``state()`` is the critic's input of every
    group flattened, ``[G * global_state_size]``, in ``state_space``.

    Actions: an agent missing from the dict of :meth:`step` takes the ``void`` action (no thrust), or id 0
    while it is a backup (see Decisions); an unknown agent or an id outside the action space raises ``ValueError``.

    Decisions: with ``decision_period = k`` one :meth:`step` holds every agent's action for up to ``k`` steps of
    ``dt`` and returns each agent's reward summed over them, ending early where the episode ends
    (:func:`packhunt.core.env.hold`, as training and ``packhunt eval`` play such a policy); the observation stack
    (``obs_stack``) still shifts every ``dt``. A group that takes over the attack inside a held step flies the
    actions its agents were given (a backup's action is ignored only while it is a backup), by default id 0, as
    ``packhunt eval`` and the trainer fly it. ``checkpoint=path`` takes the action space, the stack and the
    period from a checkpoint, so that its policy plays here as the report measured it, and the world it was
    trained in (its EnvParams overrides; ``params`` given here go on top). ``params`` are EnvParams fields by name as
    ``packhunt.make`` takes them, the four sensing fields too, each a value or a range drawn per episode
    (``position_noise="0:2"``; decision W11).

    Backup groups (swarm): every UAV is an agent and gets its observation, but while its group is a
    backup group (the enemy is outside its zone) the PD controller of §3.2 drives it and its action
    is ignored. ``infos[agent]`` of :meth:`reset` and of every :meth:`step` holds ``"is_backup"``
    (bool) and ``"attack_group"`` (int, groups counted from 0): the roles of the state just observed, i.e. whether
    the action chosen from that observation will be ignored, and ``"steps"`` (int): the steps of dt of the episode
    so far. Once the episode ends each info also holds ``"outcome"``, the code as :class:`packhunt.Outcome`
    (``Outcome.SUCCESS``, ``EXPOSED`` or ``TIMEOUT``: it equals its int, 1, 2 or 3, and its old string, ``"success"``
    ...), and ``"outcome_name"``, that string (:func:`packhunt.sim.outcome.outcome_name`; decision E7).
    """

    metadata = {"name": "packhunt_v0", "render_modes": ["rgb_array", "human"], "is_parallelizable": True,
                "render_fps": 5.0}

    def __init__(self, scenario: str = "group", groups: int | None = None, action_space: str | None = None,
                 render_mode: str | None = None, obs_stack: int | None = None, decision_period: int | None = None,
                 checkpoint=None, **params):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(f"render_mode = {render_mode!r} is not known; allowed: None, 'rgb_array' or 'human'")
        action_space, self.obs_stack, self.decision_period = actor_settings(action_space, obs_stack, decision_period,
                                                                            checkpoint)
        self.core, env_params = core_env(scenario, groups, action_space, checkpoint, params)
        # what reset and step run: the core, or its stack, held for the period
        self._env = actor_env(self.core, self.obs_stack, self.decision_period)
        # float32 leaves: every wrapper of a config calls one compiled program, whatever the values;
        # on the device once, rather than copied there at every step.
        self.params = jax.device_put(jax.tree_util.tree_map(np.float32, env_params))
        self.render_mode = render_mode
        config = self.core.config
        self.metadata = dict(self.metadata, render_fps=1.0 / (config.dt * self.decision_period))
        self.possible_agents = [f"uav_{i}" for i in range(self.core.n_uavs)]
        self.agents: list[str] = []
        bounds = np.tile(observation_bounds(env_params, config.scenario, config.groups), self.obs_stack)
        self.observation_spaces = {a: spaces.Box(-bounds, bounds, dtype=np.float32) for a in self.possible_agents}
        self.action_spaces = {a: spaces.Discrete(self.core.n_actions) for a in self.possible_agents}
        low, high = state_bounds(env_params, config.scenario, config.groups, config.max_steps, config.dt, config.t_max)
        self.state_space = spaces.Box(low, high, dtype=np.float32)
        self._void_action = ACTION_NAMES[config.action_space].index("void")
        self._is_backup = np.zeros(self.core.n_uavs, bool)  # the roles of the state observed last
        self._compile()
        self._rng = np.random.default_rng()
        self._state: EnvState | StackedState | None = None
        self._key = None
        self._outcome: Outcome | None = None
        self._history: list[tuple[Any, Any]] = []  # (uav_pos [k, 2], enemy_pos [2]) per step, for render
        self._figure = None

    def __getstate__(self):
        # A copy (pickle, deepcopy: SuperSuit's vector envs copy an env this way) must not replay this env's
        # generator, or every copy draws the same layouts: the copy gets fresh entropy (see __setstate__).
        # The compiled programs are not pickled: the copy takes them from the same caches.
        return {k: v for k, v in self.__dict__.items()
                if k not in ("_rng", "_figure", "_reset_fn", "_describe_fn", "_step_fn", "_global_state_fn")}

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._figure = None
        self._rng = np.random.default_rng()  # fresh entropy for unseeded resets; reset(seed=s) stays deterministic
        self._compile()

    def _compile(self) -> None:
        config = self.core.config
        self._reset_fn, self._describe_fn = _compiled_reset(_reset_config(config), self.obs_stack)
        self._step_fn, self._global_state_fn = _compiled_step(self._env)

    def observation_space(self, agent: str) -> spaces.Box:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Discrete:
        return self.action_spaces[agent]

    # -- episode ------------------------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict | None = None):
        """A new episode: ``(observations, infos)``.

        ``seed`` seeds the layout (``jax.random.PRNGKey(seed)``, the key the core's ``reset`` would
        take) and the generator that draws the keys of later unseeded resets. ``options={"layout":
        {...}}`` starts from given bodies instead (keys base, uav_pos, uav_vel, enemy_pos, enemy_vel,
        as for ``--init``); other options are ignored.
        """
        if seed is not None:
            self._rng = np.random.default_rng(seed)
            key = jax.random.PRNGKey(seed)
        else:
            key = jax.random.PRNGKey(int(self._rng.integers(0, 2**31 - 1)))
        layout = (options or {}).get("layout")
        state, step_key = self._reset_fn(key, self.params)
        if layout is not None:
            state = self._env.reset_to(layout, self.params)[1]  # ConfigError on a bad layout
        self._state, self._key, self._outcome = state, step_key, None
        self.agents = list(self.possible_agents)
        world = self._env.core_state(state)
        self._history = [(world.uav_pos, world.enemy_pos)] if self.render_mode else []
        host = _unpack(self._describe_fn(state, self.params))
        self._is_backup = host["is_backup"]
        return self._per_agent_obs(host["obs"]), self._infos(host)

    def step(self, actions: dict):
        """Advance every UAV by ``dt`` (``decision_period`` times, or to the episode's end):
        ``(observations, rewards, terminations, truncations, infos)``.

        ``actions``: ``{agent: action id}``; missing agents take ``void``; backup UAVs' actions are
        ignored (see the class docstring).
        """
        if self._state is None or not self.agents:
            raise RuntimeError("the episode has ended or not begun; call reset() first")
        action_array = self._action_array(actions)
        self._key, self._state, packed = self._step_fn(self._key, self._state, action_array, self.params)
        host = _unpack(packed)
        self._is_backup = host["is_backup"]
        if self.render_mode:
            world = self._env.core_state(self._state)
            self._history.append((world.uav_pos, world.enemy_pos))
        terminated, truncated = host["terminated"], host["truncated"]
        agents = self.agents
        observations = self._per_agent_obs(host["obs"])
        rewards = {a: float(host["reward"][i]) for i, a in enumerate(agents)}
        terminations = dict.fromkeys(agents, terminated)
        truncations = dict.fromkeys(agents, truncated)
        if terminated or truncated:
            self._outcome = Outcome(host["outcome"])
            self.agents = []
        infos = self._infos(host)
        return observations, rewards, terminations, truncations, infos

    def state(self) -> np.ndarray:
        """The critic's global state of every group, flattened: ``[G * global_state_size]`` float32."""
        if self._state is None:
            raise RuntimeError("call reset() first")
        return np.array(self._global_state_fn(self._state), dtype=np.float32)

    def _action_array(self, actions: dict) -> np.ndarray:
        """``[k]`` int32 action ids in agent order; an agent without one takes ``void``, or id 0 while it is a backup
        (the id ``packhunt eval`` and the trainer give a backup: it flies it only if its group takes over the attack
        inside a held step)."""
        unknown = set(actions) - set(self.agents)
        if unknown:
            raise ValueError(f"actions for agents that are not live: {sorted(unknown)}; live: {self.agents}")
        ids = np.where(self._is_backup, 0, self._void_action).astype(np.int32)
        for i, agent in enumerate(self.possible_agents):
            if agent in actions:
                action = actions[agent]
                if not self.action_spaces[agent].contains(action):
                    raise ValueError(f"action {action!r} of {agent} is outside {self.action_spaces[agent]}")
                ids[i] = int(action)
        return ids

    def _per_agent_obs(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        """``obs [k, obs_size]`` (a writable copy) as one row per agent."""
        return {agent: obs[i] for i, agent in enumerate(self.possible_agents)}

    def _infos(self, host: dict) -> dict[str, dict]:
        attack_group = host["attack_group"]
        extra = {} if self._outcome is None else {"outcome": self._outcome, "outcome_name": outcome_name(self._outcome)}
        return {agent: {"is_backup": bool(host["is_backup"][i]), "attack_group": attack_group, "steps": host["steps"],
                        **extra}
                for i, agent in enumerate(self.possible_agents)}

    # -- rendering ----------------------------------------------------------------------------
    def render(self, mode: str | None = None):
        """``rgb_array``: the field as the CLI's ``--plot`` draws it, ``uint8 [H, W, 3]``; ``human``:
        the same frame in a matplotlib window (non-blocking), returns None.

        ``mode`` is accepted and ignored (the env's ``render_mode`` decides), because RLlib's
        ``ParallelPettingZooEnv`` calls ``render(mode)``."""
        del mode
        if self.render_mode is None:
            gymnasium.logger.warn("You are calling render method without specifying any render mode.")
            return None
        if self._state is None:
            raise RuntimeError("call reset() before render()")
        figure = self._render_figure()
        self._draw(figure)
        if self.render_mode == "human":
            _pyplot().pause(1e-3)
            return None
        figure.canvas.draw()
        return np.array(figure.canvas.buffer_rgba())[..., :3]

    def close(self):
        if self._figure is not None and self.render_mode == "human":
            _pyplot().close(self._figure)
        self._figure = None

    def _render_figure(self):
        if self._figure is None:
            geo = plots.field_geometry(self.params)
            size = plots.figure_size(geo["length"], geo["width"])
            if self.render_mode == "human":
                self._figure = _pyplot().figure(figsize=size, dpi=RENDER_DPI)
            else:
                self._figure = Figure(figsize=size, dpi=RENDER_DPI)
                FigureCanvasAgg(self._figure)
        return self._figure

    def _draw(self, figure) -> None:
        """The episode so far on ``figure``, by :func:`packhunt.viz.plots.draw_trajectory`."""
        uav = np.stack([np.asarray(u) for u, _ in self._history]).astype(float)  # [T+1, k, 2]
        enemy = np.stack([np.asarray(e) for _, e in self._history]).astype(float)  # [T+1, 2]
        world = self._env.core_state(self._state)
        geo = plots.field_geometry(self.params, np.asarray(world.base))
        status = outcome_name(Outcome.RUNNING if self._outcome is None else self._outcome)
        figure.clear()
        plots.draw_trajectory(figure.add_subplot(1, 1, 1), uav, enemy, geo, self.core.n_groups,
                              f"{status}, t = {int(world.step) * self.core.config.dt:.1f} s")


def _pyplot():
    """matplotlib's pyplot, for ``render_mode="human"`` only."""
    # Imported here on purpose: pyplot is optional (the window of the human mode) and importing it sets up
    # pyplot's global state (backend, figure registry), which every other use of the package avoids.
    import matplotlib.pyplot as plt

    return plt


def parallel_env(scenario: str = "group", groups: int | None = None, action_space: str | None = None,
                 render_mode: str | None = None, obs_stack: int | None = None, decision_period: int | None = None,
                 checkpoint=None, **params) -> PackHuntParallelEnv:
    """A :class:`PackHuntParallelEnv`; ``action_space`` 'bio' (default) or 'original'; ``obs_stack`` observations of
    eq. (40) per observation (newest first, ``12 obs_stack`` values; default 1); one decision every
    ``decision_period`` steps of dt (default 1); ``checkpoint`` (a file or run folder) sets those three as its
    policy was trained (``parallel_env("swarm", checkpoint="checkpoints/bio-scratch")``); ``params`` set
    :class:`~packhunt.params.EnvParams` fields (or ``dt``, ``t_max``) by name. All are checked before anything is
    compiled (``ConfigError``)."""
    return PackHuntParallelEnv(scenario, groups=groups, action_space=action_space, render_mode=render_mode,
                               obs_stack=obs_stack, decision_period=decision_period, checkpoint=checkpoint, **params)


__all__ = ["PackHuntParallelEnv", "parallel_env"]
