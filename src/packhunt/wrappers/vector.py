"""N worlds of the vmapped core as one Gymnasium ``VectorEnv``: one sub-env per UAV that acts.

``env = packhunt.wrappers.vector.make_vector_env("group" | "swarm", num_worlds=N, groups=G, action_space="bio")``;
``obs, infos = env.reset(seed=0)``; ``obs, rewards, terminations, truncations, infos = env.step(actions)``.

Sub-envs (the paper's shared policy: every acting UAV is one sample of the same policy):

* group: the 4 UAVs of each of the N worlds, ``num_envs = 4 N``;
* swarm (with grouping): the attack group's 4 UAVs of each world, ``num_envs = 4 N``. The backup groups fly
  under the PD controller of §3.2 and the core ignores their actions, so they are not sub-envs and a learner
  is never trained on them. Sub-env ``4 e + k`` is slot ``k`` of world ``e``'s attack group, i.e. UAV
  ``4 a + k`` of the swarm when group ``a`` attacks (``infos["uav"]``, ``infos["attack_group"]``);
* swarm without grouping (``grouping=False``): every UAV of each world, ``num_envs = 4 G N``.

Spaces: ``single_observation_space`` is the 12-d ``Box`` of eq. (40) with the bounds of
:func:`packhunt.wrappers.spaces.observation_bounds` (for the largest enemy a_max this env may be set to,
``enemy_accel_limit``), ``observation_space`` its batch ``[num_envs, 12]`` float32. With ``obs_stack=k`` the
observation is the last k of eq. (40), newest first (``packhunt.stack``, decision O3): a ``12 k`` Box whose bounds
are eq. (40)'s tiled, the frames of every UAV (backups included) kept in the worlds' states, so a group that takes
over the attack sees its own members' past;
``single_action_space`` is ``Discrete(9)`` (bio) or ``Discrete(5)`` (original), ``action_space`` a
``MultiDiscrete``. Rewards are the acting UAVs' own rewards of eq. (48), unscaled, float32;
``reward_form="potential"`` (with the learner's ``gamma`` per step) pays its potential form instead, as the
trainer's ``reward='potential'`` does (decision T24: eq. 48 as printed pays a stand-off round the enemy).

Decisions: with ``decision_period=p`` one step holds the acting UAVs' actions for up to p steps of dt and returns
their rewards summed, ending early where the episode ends (:func:`packhunt.core.env.hold`, as ``packhunt eval`` plays);
``checkpoint=path`` takes the action space, the stack and the period from a checkpoint. A handover inside a held
step ends the old group's sub-envs as below, after the held step; the new attack group flies action 0 until then.

One step is ONE jitted, vmapped call: the core's step of every world, the autoreset of the worlds that
ended, the gather of the acting UAVs' observations and rewards, packed into one float32 array
``[num_envs, 35]`` (observation, final observation, reward and 10 integer columns, exact as floats below
2^24), so a step costs one transfer to the device (the actions) and one back. The worlds' next episodes are laid
out ahead, :data:`QUEUED_STARTS` per world, by another program, called only when a world has used its queue. Those
programs and the packed layout are :mod:`packhunt.wrappers.worlds`; this module is the host side.

Autoreset follows Gymnasium's ``AutoresetMode.SAME_STEP`` (``metadata["autoreset_mode"]``): a sub-env whose
episode ends returns the first observation of its next episode, and, as :class:`gymnasium.vector.SyncVectorEnv`
does in that mode, ``infos["final_obs"]`` (an object array, ``None`` where nothing ended) and
``infos["final_info"]`` (a dict of per-sub-env arrays) hold the ended episode's last observation and info,
each with its ``_``-prefixed mask (``infos["_final_obs"]``, ``infos["_final_info"]``, ``final_info["_outcome"]``...).
The other keys of ``infos``, each ``[num_envs]`` with an all-true mask, describe what ``obs`` shows:
``world`` (e), ``slot`` (k), ``uav`` (the swarm index of the UAV this sub-env is now), ``group`` (its
group), ``attack_group``, ``is_backup`` (its role in the state observed: False for every acting UAV),
``outcome`` (0, running: an ended episode has been reset; its outcome is in ``final_info``), ``handover``
and ``steps`` (steps of dt of the world's episode so far). Every index (world, slot, UAV, group) counts from 0,
as PettingZoo's ``uav_0`` does: UAV u is PettingZoo's ``uav_u`` and flies in group ``u // 4``. ``outcome`` is int32,
the codes of :class:`packhunt.Outcome` (0 running, 1 success, 2 exposed, 3 timeout): compare it with
``Outcome.SUCCESS``, and name a code with :func:`packhunt.sim.outcome.outcome_name`.

The handover (swarm): when the enemy crosses a zone edge, the attack group changes and its 4 sub-envs
would go on as other UAVs. We end those 4 sub-envs' episodes as **truncated** (``handover`` True):
``final_obs`` is the old group's observation after the step, the step's reward is the old group's, and
the next observation is the new group's, in a world that does not reset. So a learner bootstraps the
old UAV's value from that UAV's own last observation (truncation, not termination: the episode of that
UAV did not end by the task's rules), and never from another UAV's. A world that ends (success,
exposure, timeout) on the step of a handover is terminated or truncated by its outcome as usual.

Seeding: ``reset(seed=s)`` gives world ``e`` the key ``fold_in(PRNGKey(s), e)``; its ``j``-th episode (0
at reset, then one more at each autoreset) starts from ``core.reset(fold_in(that key, j), params)``, so
world e's episodes depend on ``s``, ``e`` and ``j`` alone, not on N. ``reset()`` without a seed draws
the base key from :attr:`np_random` (fresh entropy for an env never seeded; after ``reset(seed=s)`` the
unseeded resets follow from ``s``, as in Gymnasium). In an env that senses (a sensing field of ``params`` given, or
a range ``position_noise="0:2"`` drawn per episode, as ``packhunt.make`` takes them), the steps of that episode take
the key ``fold_in(fold_in(that key, j), 1)`` (decision W11); off, the step takes none.

The enemy's a_max can differ per world: :meth:`set_enemy_max_accel` (a curriculum) takes effect at the
next step, without recompiling, up to ``enemy_accel_limit``.
"""

from __future__ import annotations

import functools

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from packhunt.core.env import PackHuntEnv, StackedEnv, StackedState, stack
from packhunt.params import SCENARIOS, UAVS_PER_GROUP, ConfigError, EnvParams, check_positive_int
from packhunt.sim.outcome import Outcome
from packhunt.sim.state import EnvState
from packhunt.viz import plots
from packhunt.wrappers.spaces import actor_settings, core_env, observation_bounds
from packhunt.wrappers.worlds import (QUEUED_STARTS, SHARED_FIELDS, Worlds, acting_uavs, agents_per_world,
                                      compiled_programs, unpack)

RENDER_DPI = 80
REWARD_FORMS = ("dense", "potential")


def check_reward_form(reward_form, gamma) -> float | None:
    """The discount of the potential form (None for eq. 48 as printed, ``reward_form='dense'``); ConfigError naming
    the field otherwise."""
    if reward_form not in REWARD_FORMS:
        raise ConfigError(f"reward_form = {reward_form!r} is not known; allowed: 'dense' (eq. 48 as printed) or "
                          "'potential' (its dense terms as gamma Phi(s') - Phi(s), decision T16)")
    if isinstance(gamma, bool) or not isinstance(gamma, (int, float)) or not 0.0 < gamma <= 1.0:
        raise ConfigError(f"gamma = {gamma!r} is out of range; allowed: 0 < gamma <= 1 (the learner's discount per step)")
    return float(gamma) if reward_form == "potential" else None


def check_worlds(num_worlds) -> int:
    return check_positive_int("num_worlds", num_worlds)


def check_limit(limit) -> float:
    try:
        value = float(limit)
    except (TypeError, ValueError):
        raise ConfigError(f"enemy_accel_limit = {limit!r} is not a number") from None
    if not np.isfinite(value) or value <= 0:
        raise ConfigError(f"enemy_accel_limit = {limit!r} is out of range; allowed: > 0 and finite")
    return value


def check_enemy_accels(values, num_worlds: int, limit: float) -> np.ndarray:
    """``values`` (a number or ``[num_worlds]``) as float32 ``[num_worlds]``, each in ``(0, limit]``."""
    try:
        arr = np.asarray(values, np.float64)
    except (TypeError, ValueError):
        raise ConfigError(f"enemy_max_accel = {values!r} is not a number or an array of numbers") from None
    if arr.ndim > 1 or (arr.ndim == 1 and arr.shape[0] != num_worlds):
        raise ConfigError(f"enemy_max_accel has shape {list(arr.shape)}; allowed: a number or [{num_worlds}] "
                          "(one per world)")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0) or np.any(arr > limit * (1 + 1e-6)):
        shown = arr.item() if arr.ndim == 0 else arr.tolist()
        raise ConfigError(f"enemy_max_accel = {shown} is out of range; allowed: > 0 and <= enemy_accel_limit "
                          f"= {limit:g} (the bound the observation space was made for)")
    return np.broadcast_to(arr, (num_worlds,)).astype(np.float32)


@functools.lru_cache(maxsize=8)
def constant_columns(n: int) -> tuple[np.ndarray, np.ndarray]:
    """``(all true [n] bool, Outcome.RUNNING [n] int32)``, read-only: the masks and outcomes of every step's infos,
    made once per size rather than at every step."""
    columns = (np.ones(n, bool), np.full(n, Outcome.RUNNING, np.int32))
    for column in columns:
        column.flags.writeable = False
    return columns


def step_infos(host: dict, world: np.ndarray, slot: np.ndarray, grouping: bool) -> dict:
    """Gymnasium's ``SAME_STEP`` infos from :func:`unpack`'s arrays (see the module docstring)."""
    n = world.shape[0]
    all_true, running = constant_columns(n)
    group = host["uav"] // UAVS_PER_GROUP
    current = {"world": world, "slot": slot, "uav": host["uav"], "group": group, "attack_group": host["attack_group"],
               "is_backup": (group != host["attack_group"]) & grouping,
               "outcome": running, "handover": host["handover"], "steps": host["steps"]}
    infos = {}
    for key, value in current.items():
        infos[key], infos[f"_{key}"] = value, all_true
    done = host["terminated"] | host["truncated"]
    if not done.any():
        return infos
    final_obs = np.full(n, None, dtype=object)
    index = np.flatnonzero(done)
    final_obs[index] = list(host["final_obs"][index])
    final = {"world": world, "slot": slot, "uav": host["final_uav"], "group": host["final_uav"] // UAVS_PER_GROUP,
             "attack_group": host["final_attack_group"],
             "is_backup": (host["final_uav"] // UAVS_PER_GROUP != host["final_attack_group"]) & grouping,
             "outcome": host["outcome"], "handover": host["handover"], "steps": host["final_steps"]}
    final_info = {}
    for key, value in final.items():
        final_info[key], final_info[f"_{key}"] = value, done
    infos.update(final_obs=final_obs, _final_obs=done, final_info=final_info, _final_info=done)
    return infos


class PackHuntVectorEnv(gymnasium.vector.VectorEnv):
    """N worlds of :class:`~packhunt.core.env.PackHuntEnv` as one Gymnasium vector env (see the module docstring).

    ``num_envs`` is the number of sub-envs, ``agents_per_world * num_worlds``; ``core`` is the functional
    env, ``params`` the worlds' float32 :class:`~packhunt.params.EnvParams` (``enemy_max_accel``
    ``[num_worlds]``), ``states`` the worlds' batched :class:`~packhunt.sim.state.EnvState`.
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": ["rgb_array"], "render_fps": 5.0}

    def __init__(self, scenario: str = "group", num_worlds: int = 1, groups: int | None = None,
                 action_space: str | None = None, render_mode: str | None = None, enemy_accel_limit: float | None = None,
                 obs_stack: int | None = None, decision_period: int | None = None, checkpoint=None,
                 reward_form: str = "dense", gamma: float = 0.99, **params):
        self.num_worlds = check_worlds(num_worlds)
        self.potential_gamma = check_reward_form(reward_form, gamma)
        action_space, self.obs_stack, self.decision_period = actor_settings(action_space, obs_stack, decision_period,
                                                                            checkpoint)
        if scenario not in SCENARIOS:
            raise ConfigError(f"scenario = {scenario!r} is not known; allowed: {' or '.join(map(repr, SCENARIOS))}")
        if render_mode not in (None, "rgb_array"):
            raise ConfigError(f"render_mode = {render_mode!r} is not known; allowed: None or 'rgb_array'")
        core, env_params = core_env(scenario, groups, action_space, checkpoint, params)
        self.core = stack(core, self.obs_stack)  # the frames of every UAV live in the worlds' states (decision O3)
        limit = check_limit(float(env_params.enemy_max_accel) if enemy_accel_limit is None else enemy_accel_limit)
        accels = check_enemy_accels(env_params.enemy_max_accel, self.num_worlds, limit)
        self.enemy_accel_limit = limit
        bounds = observation_bounds(env_params.replace(enemy_max_accel=limit), self.core.config.scenario,
                                    self.core.n_groups)
        self._shared = jax.device_put(np.array([getattr(env_params, f) for f in SHARED_FIELDS], np.float32))
        self._accels = jax.device_put(accels)
        self._host_params = jax.tree_util.tree_map(np.float32, env_params)
        self.agents_per_world = agents_per_world(self.core)
        self.num_envs = self.agents_per_world * self.num_worlds
        bounds = np.tile(bounds, self.obs_stack)  # every frame is an observation of eq. (40)
        self.single_observation_space = spaces.Box(-bounds, bounds, dtype=np.float32)
        self.single_action_space = spaces.Discrete(self.core.n_actions)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = dict(self.metadata, render_fps=1.0 / (self.core.config.dt * self.decision_period))
        self.render_mode = render_mode
        self.world = np.repeat(np.arange(self.num_worlds, dtype=np.int32), self.agents_per_world)
        self.world.flags.writeable = False  # handed out in every infos: read-only
        self.slot = np.tile(np.arange(self.agents_per_world, dtype=np.int32), self.num_worlds)
        self.slot.flags.writeable = False
        self._begin_fn, self._step_fn, self._refill_fn, self._describe_fn = compiled_programs(
            self.core, self.decision_period, self.potential_gamma)
        self._worlds: Worlds | None = None
        self._used = np.zeros(self.num_worlds, np.int64)  # the host's count of Worlds.used, to refill in time
        self._figure = None

    # -- episodes -----------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Every world starts a new episode: ``(obs [num_envs, 12 obs_stack], infos)``; ``options`` are ignored."""
        super().reset(seed=seed)  # seeds np_random, which draws the base key of later unseeded resets
        base = jax.random.PRNGKey(seed if seed is not None else int(self.np_random.integers(0, 2**63 - 1)))
        keys = jax.vmap(lambda e: jax.random.fold_in(base, e))(jnp.arange(self.num_worlds))
        none = jnp.zeros(self.num_worlds, jnp.int32)
        worlds = self._refill_fn(Worlds(None, keys, None, none, none), self._shared, self._accels)  # episodes 0..Q-1
        self._worlds, packed = self._begin_fn(worlds, self._shared, self._accels)
        self._used[:] = 1
        host = unpack(packed)
        return host["obs"], step_infos(host, self.world, self.slot, self.core.config.grouping)

    def step(self, actions):
        """``actions [num_envs]`` (ids of ``single_action_space``): ``(obs, rewards, terminations, truncations,
        infos)``, each ``[num_envs]`` (obs ``[num_envs, 12 obs_stack]``), with Gymnasium's ``SAME_STEP`` autoreset."""
        if self._worlds is None:
            raise RuntimeError("call reset() before step()")
        actions = np.asarray(actions)
        if actions.shape != (self.num_envs,) or not np.issubdtype(actions.dtype, np.integer):
            raise ValueError(f"actions must be integers of shape ({self.num_envs},), got {actions.dtype} "
                             f"{list(actions.shape)}")
        if np.any((actions < 0) | (actions >= self.core.n_actions)):
            raise ValueError(f"actions must lie in [0, {self.core.n_actions}); got {actions.min()}..{actions.max()}")
        grid = actions.astype(np.int32).reshape(self.num_worlds, self.agents_per_world)
        w = self._worlds
        states, used, packed = self._step_fn(w.state, w.starts, w.used, w.key, w.first, grid, self._shared,
                                             self._accels)
        self._worlds = w._replace(state=states, used=used)
        host = unpack(packed)
        self._used += host["outcome"][::self.agents_per_world] != Outcome.RUNNING  # the worlds that reset
        if self._used.max() >= QUEUED_STARTS:  # a world has used its last queued start: lay out the next ones
            self._refill()
        infos = step_infos(host, self.world, self.slot, self.core.config.grouping)
        return host["obs"], host["reward"], host["terminated"], host["truncated"], infos

    # -- the worlds' state and parameters -------------------------------------------------------
    @property
    def states(self) -> EnvState:
        """The worlds' states, batched ``[num_worlds, ...]`` (device arrays): :class:`EnvState`, or with
        ``obs_stack`` > 1 a :class:`~packhunt.core.env.StackedState` (its ``core`` the world, ``frames`` the stack)."""
        if self._worlds is None:
            raise RuntimeError("call reset() first")
        return self._worlds.state

    def set_states(self, states: EnvState):
        """Replace the worlds' states (batched ``[num_worlds, ...]``, e.g. from ``core.reset_to``); keys and
        episode counts are kept. With ``obs_stack`` > 1, plain world states start fresh stacks (every frame their
        observation) and :class:`~packhunt.core.env.StackedState` ones keep theirs. Returns ``(obs, infos)`` of the new
        states, as :meth:`reset` does."""
        if self._worlds is None:
            raise RuntimeError("call reset() before set_states()")
        leading = {np.shape(leaf)[0] for leaf in jax.tree_util.tree_leaves(states)}
        if leading != {self.num_worlds}:
            raise ConfigError(f"states have leading sizes {sorted(leading)}; allowed: {self.num_worlds} (one per world)")
        if isinstance(self.core, StackedEnv) and not isinstance(states, StackedState):  # worlds: fresh frames
            states = jax.vmap(self.core.start_from)(states)
        states = jax.tree_util.tree_map(lambda new, old: jnp.asarray(new, old.dtype), states, self._worlds.state)
        self._worlds = self._worlds._replace(state=states)
        host = unpack(self._describe_fn(states, self._shared, self._accels))
        return host["obs"], step_infos(host, self.world, self.slot, self.core.config.grouping)

    def set_enemy_max_accel(self, values) -> None:
        """The enemy's a_max of every world (a number) or of each (``[num_worlds]``), in ``(0, enemy_accel_limit]``;
        it holds from the next step (and the next layouts) on, with no recompilation."""
        accels = check_enemy_accels(values, self.num_worlds, self.enemy_accel_limit)
        self._accels = jax.device_put(accels)
        if self._worlds is not None:  # the queued starts were laid out with the old values
            self._refill()

    def _refill(self) -> None:
        self._worlds = self._refill_fn(self._worlds, self._shared, self._accels)
        self._used[:] = 0

    @property
    def enemy_max_accel(self) -> np.ndarray:
        """The worlds' enemy a_max, ``[num_worlds]``."""
        return np.asarray(self._accels)

    @property
    def params(self) -> EnvParams:
        """The worlds' parameters as float32 :class:`EnvParams`, ``enemy_max_accel`` ``[num_worlds]``, the rest shared."""
        return self._host_params.replace(enemy_max_accel=self.enemy_max_accel)

    # -- rendering ------------------------------------------------------------------------------
    def render(self):
        """``rgb_array``: world 0 now (the field, the UAVs by group, the enemy), ``uint8 [H, W, 3]``; None
        without a render mode."""
        if self.render_mode is None:
            gymnasium.logger.warn("You are calling render method without specifying any render mode.")
            return None
        world = jax.tree_util.tree_map(lambda x: np.asarray(x[0]), self.states)
        params = jax.tree_util.tree_map(lambda x: np.asarray(x).reshape(-1)[0], self.params)
        if self._figure is None:
            geo = plots.field_geometry(params)
            self._figure = Figure(figsize=plots.figure_size(geo["length"], geo["width"]), dpi=RENDER_DPI)
            FigureCanvasAgg(self._figure)
        draw_world(self._figure, self.core.core_state(world), params, self.core)
        self._figure.canvas.draw()
        return np.array(self._figure.canvas.buffer_rgba())[..., :3]

    def close_extras(self, **kwargs) -> None:
        self._figure = None
        self._worlds = None


def draw_world(figure, state: EnvState, params: EnvParams, core: PackHuntEnv) -> None:
    """One world's bodies now on ``figure``, in the colours of :mod:`packhunt.viz.plots`."""
    geo = plots.field_geometry(params, state.base)
    figure.clear()
    ax = figure.add_subplot(1, 1, 1)
    plots.draw_background(ax, geo, core.n_groups)
    for g in range(core.n_groups):
        pos = state.uav_pos[g * UAVS_PER_GROUP:(g + 1) * UAVS_PER_GROUP]
        ax.plot(pos[:, 0], pos[:, 1], "s", markersize=7, color=plots.group_color(g), zorder=6)
    ax.plot(*state.enemy_pos, "o", markersize=8, color=plots.ENEMY_COLOR, zorder=6)
    ax.set_title(f"world 0, t = {int(state.step) * core.config.dt:.1f} s")
    ax.legend(handles=plots.legend_handles(core.n_groups, with_ranges=False), loc="upper left",
              bbox_to_anchor=(1.01, 1.0), fontsize=9, frameon=False)
    figure.tight_layout()


def make_vector_env(scenario: str = "group", num_worlds: int = 1, groups: int | None = None,
                    action_space: str | None = None, **params) -> PackHuntVectorEnv:
    """A :class:`PackHuntVectorEnv` of ``num_worlds`` worlds (``num_envs`` = 4 per world with grouping);
    ``params`` set :class:`~packhunt.params.EnvParams` fields, ``dt``, ``t_max``, ``grouping``, ``render_mode``,
    ``enemy_accel_limit``, ``obs_stack``, ``decision_period`` or ``checkpoint`` (a file or run folder: its policy's
    action space, stack and period) by name, checked before anything is compiled (``ConfigError``)."""
    return PackHuntVectorEnv(scenario, num_worlds, groups=groups, action_space=action_space, **params)


__all__ = ["PackHuntVectorEnv", "Worlds", "acting_uavs", "compiled_programs", "make_vector_env", "unpack"]
