"""The environment as a PettingZoo ``ParallelEnv``: one episode at a time, numpy in and out.

``env = packhunt.pettingzoo.parallel_env("group" | "swarm", groups=G, action_space="bio" | "original", obs_stack=1)``;
``observations, infos = env.reset(seed=0)``;
``observations, rewards, terminations, truncations, infos = env.step({"uav_0": 3, ...})``.

Agents are ``uav_0 .. uav_{k-1}`` (``k = 4 G``; UAVs ``4g .. 4g+3`` form group ``g``, both counted from 0:
``uav_0 .. uav_3`` are group 0, whose zone starts at x = 0, the base's end). Each observation
is eq. (40) as ``np.float32 [obs_size]`` (12 values) in raw metres and m/s, or with ``obs_stack = n`` the
last ``n`` of them, newest first (``12 n`` values, :func:`packhunt.env.stack`), each action an id of the env's action space
(9 bio-inspired or 5 original actions), each reward a Python float. With ``decision_period=k`` a step holds the
actions for ``k`` steps of dt (:func:`packhunt.env.hold`); ``checkpoint=path`` sets the space, the stack and the
period as that checkpoint's policy was trained. Every UAV ends together, so at the
end of an episode every agent is terminated (success or exposure) or truncated (timeout) and
``agents`` becomes empty.

The JAX core (:class:`~packhunt.env.PackHuntEnv`) does the work; its ``reset`` and ``step`` are
compiled once per configuration and shared by every wrapper of that configuration.
"""

from __future__ import annotations

import functools
import warnings
from typing import Any

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
from gymnasium import spaces
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from pettingzoo import ParallelEnv

from packhunt import swarm
from packhunt.actions import ACTION_NAMES
from packhunt.env import PackHuntEnv, StackedState, actor_env, check_decision_period, check_obs_stack, make, stack
from packhunt.params import UAVS_PER_GROUP, ConfigError, EnvConfig, EnvParams
from packhunt.sim.outcome import Outcome, outcome_name
from packhunt.sim.state import EnvState
from packhunt.train.checkpoint import play_settings, play_world
from packhunt.viz import plots

# Float32 rounding (of L and W, of differences, of clip_norm's rescale) moves values by a few ulps,
# ~1e-7 relative; the spaces are widened by far more than that.
RELATIVE_MARGIN = 1e-4
RENDER_DPI = 80
# The head of _pack's int array: terminated, truncated, the outcome, the attack group, the steps of dt so far.
_N_FLAGS = 5


# -- spaces -----------------------------------------------------------------------------------
def position_box(params: EnvParams, scenario: str, groups: int) -> tuple[np.ndarray, np.ndarray]:
    """``(low [2], high [2])``: a box holding every body (UAVs, enemy, base) in every reachable state.

    After each step :func:`~packhunt.sim.dynamics.clamp_to_field` clips every position into
    ``[0, L] x [0, W]``, so only the starting layout can lie outside the field, and the validation
    of the params does not rule that out everywhere (e.g. ``base_y - enemy_y_noise < 0``, or
    ``uav_line_offset > L``). The box is the field joined with the ranges the layouts draw from:

    * paper layout (:func:`~packhunt.sim.layout.random_layout`): UAV x in
      ``[offset - noise, (G - 1) L / G + offset + noise]``, UAV y in ``base_y +- (1.5 spacing + noise)``,
      enemy x in ``L - enemy_offset +- enemy_x_noise``, enemy y in ``base_y +- enemy_y_noise``;
    * pursuit layout (group only, ``pursuit_prob > 0``): the UAVs are clipped into the field, the
      enemy's x lies in ``[min(base_x + 20, L - 5), L - 5]`` and its y is clipped to ``[5, W - 5]``,
      so it is in ``[min(0, L - 5), L] x [min(0, W - 5), W]``.

    The base is inside the field (``validate_params``). Layouts given through
    ``reset(options={"layout": ...})`` are checked to lie inside the field.
    """
    p = {name: float(np.asarray(getattr(params, name))) for name in (
        "field_length", "field_width", "base_y", "uav_line_offset", "uav_spacing", "uav_noise",
        "enemy_offset", "enemy_x_noise", "enemy_y_noise", "pursuit_prob")}
    length, width = p["field_length"], p["field_width"]
    half_line = 1.5 * p["uav_spacing"] + p["uav_noise"]
    last_line_x = (groups - 1) * length / groups + p["uav_line_offset"]
    enemy_x = length - p["enemy_offset"]
    low = [0.0, 0.0,
           p["uav_line_offset"] - p["uav_noise"], p["base_y"] - half_line,
           enemy_x - p["enemy_x_noise"], p["base_y"] - p["enemy_y_noise"]]
    high = [length, width,
            last_line_x + p["uav_noise"], p["base_y"] + half_line,
            enemy_x + p["enemy_x_noise"], p["base_y"] + p["enemy_y_noise"]]
    if scenario == "group" and p["pursuit_prob"] > 0:
        low += [min(0.0, length - 5.0), min(0.0, width - 5.0)]
    low, high = np.asarray(low).reshape(-1, 2), np.asarray(high).reshape(-1, 2)
    return low.min(axis=0), high.max(axis=0)


def speed_limits(params: EnvParams) -> tuple[float, float]:
    """``(v_max, v_max^enemy)``: bounds on ``|v|`` of our UAVs and of the enemy in every reachable state.

    :func:`~packhunt.sim.dynamics.integrate` clips ``|v|`` to ``max_accel / drag`` after each update
    (eqs 6, 9), and ``clamp_to_field`` only zeroes components. The starting layouts are at rest or,
    for the pursuit layout and ``reset_to``, within the same limits.
    """
    return float(np.asarray(params.max_speed)), float(np.asarray(params.enemy_max_speed))


def observation_bounds(params: EnvParams, scenario: str, groups: int) -> np.ndarray:
    """``[obs_size]`` float32, the largest ``|value|`` of each observation component (margin included).

    Eq. (40) holds differences only: the enemy's, the base's and the three mates' positions
    relative to the UAV, and the enemy's velocity relative to the UAV's. A difference of two points
    of the box of :func:`position_box` is at most the box's extent on that axis (at most ``L`` and
    ``W`` when the start lies in the field, i.e. the sides of the field's diagonal); a difference of
    two velocities is at most ``v_max + v_max^enemy`` per component (``|v_x| <= |v|``).
    """
    low, high = position_box(params, scenario, groups)
    extent = high - low  # [2]: x, y
    v_max, v_max_enemy = speed_limits(params)
    relative_speed = v_max + v_max_enemy
    # [enemy_rel (2), enemy_vel_rel (2), base_rel (2), mates (2 each)], each pair (x, y).
    bounds = np.concatenate([extent, [relative_speed, relative_speed], extent, np.tile(extent, UAVS_PER_GROUP - 1)])
    return (bounds * (1.0 + RELATIVE_MARGIN)).astype(np.float32)


def state_bounds(params: EnvParams, scenario: str, groups: int, max_steps: int, dt: float,
                 t_max: float) -> tuple[np.ndarray, np.ndarray]:
    """``(low, high)`` of the critic's global state flattened, ``[G * global_state_size]`` float32 each.

    Per group (see :func:`~packhunt.observe.global_state`): four positions and four velocities, the
    enemy's position and velocity, the base, and ``t / t_max = step dt / t_max`` with
    ``step <= max_steps``.
    """
    pos_low, pos_high = position_box(params, scenario, groups)
    v_max, v_max_enemy = speed_limits(params)
    pos_margin = RELATIVE_MARGIN * (pos_high - pos_low)
    pos_low, pos_high = pos_low - pos_margin, pos_high + pos_margin
    uav_v, enemy_v = v_max * (1 + RELATIVE_MARGIN), v_max_enemy * (1 + RELATIVE_MARGIN)
    time_high = max_steps * dt / t_max * (1 + RELATIVE_MARGIN)
    low = np.concatenate([np.tile(pos_low, UAVS_PER_GROUP), np.full(2 * UAVS_PER_GROUP, -uav_v), pos_low,
                          [-enemy_v, -enemy_v], pos_low, [0.0]])
    high = np.concatenate([np.tile(pos_high, UAVS_PER_GROUP), np.full(2 * UAVS_PER_GROUP, uav_v), pos_high,
                           [enemy_v, enemy_v], pos_high, [time_high]])
    return np.tile(low, groups).astype(np.float32), np.tile(high, groups).astype(np.float32)


# -- the compiled core ------------------------------------------------------------------------
def _pack(core, state, params: EnvParams, obs, reward, terminated, truncated):
    """What the wrapper hands out, in two arrays (one transfer each, not seven).

    ``floats [k, obs_size + 1]``: the observation and the reward of each UAV. ``ints [_N_FLAGS + k]``:
    terminated, truncated, the outcome, the attack group, the steps of dt so far, then whether each UAV is a
    backup. The roles
    are those the next step gives, from the enemy's x in ``state``.
    """
    attacker, _, is_backup = swarm.roles(state.enemy_pos[0], params.field_length, core.n_groups, core.config.grouping)
    floats = jnp.concatenate([obs, jnp.reshape(reward, (-1, 1))], axis=1).astype(jnp.float32)
    flags = jnp.stack([terminated, truncated, state.outcome, attacker, state.step]).astype(jnp.int32)
    return floats, jnp.concatenate([flags, is_backup.astype(jnp.int32)])


def _unpack(packed) -> dict:
    floats, ints = jax.device_get(packed)
    return {"obs": np.array(floats[:, :-1]), "reward": floats[:, -1], "terminated": bool(ints[0]),
            "truncated": bool(ints[1]), "outcome": int(ints[2]), "attack_group": int(ints[3]),
            "steps": int(ints[4]), "is_backup": ints[_N_FLAGS:].astype(bool)}


# Layouts depend only on the scenario and the number of groups, so the action spaces, dt and t_max
# of one scenario share a compiled reset (compiling the group's reset is the slowest part).
@functools.lru_cache(maxsize=None)
def _compiled_reset(scenario: str, groups: int, grouping: bool = True, obs_stack: int = 1):
    """``(reset, describe)`` jitted for the layouts of ``scenario`` with ``groups`` groups (and ``obs_stack``
    stacked observations).

    * ``reset(key, params) -> (state, step_key)``;
    * ``describe(state, params) ->`` :func:`_pack` of the state's observation (zero rewards).
    """
    core = stack(PackHuntEnv(EnvConfig(scenario=scenario, groups=groups, grouping=grouping)), obs_stack)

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
        return core.global_state(state).reshape(-1)

    return jax.jit(step), jax.jit(global_state)


def actor_settings(action_space: str | None, obs_stack: int | None, decision_period: int | None,
                   checkpoint=None) -> tuple[str, int, int]:
    """``(action_space, obs_stack, decision_period)`` of a wrapper: a checkpoint's own (``checkpoint``, a file or run
    folder; a value also given must agree, else :class:`ConfigError` naming it), else those given, else ``'bio'``,
    1 and 1. Checked before anything is compiled."""
    given = dict(action_space=action_space, obs_stack=obs_stack, decision_period=decision_period)
    if checkpoint is not None:
        given = play_settings(checkpoint, given)
    action_space = "bio" if given["action_space"] is None else given["action_space"]
    obs_stack = check_obs_stack(1 if given["obs_stack"] is None else given["obs_stack"])
    return action_space, obs_stack, check_decision_period(1 if given["decision_period"] is None else given["decision_period"])


def checkpoint_world(checkpoint, scenario: str, params: dict) -> dict:
    """A wrapper's EnvParams overrides: with ``checkpoint``, the world its policy was trained in (its stored
    overrides; a swarm keeps its own field_length, with a warning) and ``params`` on top; else ``params``."""
    if checkpoint is None:
        return params
    return play_world(checkpoint, scenario, params, lambda message: warnings.warn(f"checkpoint {checkpoint}: {message}"))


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
    (:func:`packhunt.env.hold`, as training and ``packhunt eval`` play such a policy); the observation stack
    (``obs_stack``) still shifts every ``dt``. A group that takes over the attack inside a held step flies the
    actions its agents were given (a backup's action is ignored only while it is a backup), by default id 0, as
    ``packhunt eval`` and the trainer fly it. ``checkpoint=path`` takes the action space, the stack and the
    period from a checkpoint, so that its policy plays here as the report measured it, and the world it was
    trained in (its EnvParams overrides; ``params`` given here go on top).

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
        self.core, env_params = make(scenario, groups=groups, action_space=action_space, **checkpoint_world(checkpoint, scenario, params))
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
        self._reset_fn, self._describe_fn = _compiled_reset(config.scenario, config.groups, config.grouping,
                                                            self.obs_stack)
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
        self._history = [(state.uav_pos, state.enemy_pos)] if self.render_mode else []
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
            self._history.append((self._state.uav_pos, self._state.enemy_pos))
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
        geo = plots.field_geometry(self.params, np.asarray(self._state.base))
        status = outcome_name(Outcome.RUNNING if self._outcome is None else self._outcome)
        figure.clear()
        plots.draw_trajectory(figure.add_subplot(1, 1, 1), uav, enemy, geo, self.core.n_groups,
                              f"{status}, t = {int(self._state.step) * self.core.config.dt:.1f} s")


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


__all__ = ["PackHuntParallelEnv", "actor_settings", "observation_bounds", "parallel_env", "position_box", "speed_limits",
           "state_bounds"]
