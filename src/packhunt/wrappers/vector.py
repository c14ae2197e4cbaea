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
out ahead, :data:`QUEUED_STARTS` per world, by another program, called only when a world has used its queue.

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
unseeded resets follow from ``s``, as in Gymnasium).

The enemy's a_max can differ per world: :meth:`set_enemy_max_accel` (a curriculum) takes effect at the
next step, without recompiling, up to ``enemy_accel_limit``.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from packhunt.sim import reward, swarm
from packhunt.core.env import PackHuntEnv, StackedEnv, StackedState, hold, stack
from packhunt.params import SCENARIOS, UAVS_PER_GROUP, ConfigError, EnvParams, check_positive_int, param_names
from packhunt.wrappers.spaces import actor_settings, core_env, observation_bounds
from packhunt.sim.outcome import Outcome
from packhunt.sim.state import EnvState
from packhunt.viz import plots

# Columns of the packed step output: the observation, the final observation, the reward, then integers.
INT_FIELDS = ("terminated", "truncated", "outcome", "handover", "final_uav", "final_attack_group", "final_steps",
              "uav", "attack_group", "steps")


def packed_width(obs_size: int) -> int:
    """Columns of the packed output for observations of ``obs_size`` (12 k with ``obs_stack`` k)."""
    return 2 * obs_size + 1 + len(INT_FIELDS)
RENDER_DPI = 80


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


# -- the jitted programs ----------------------------------------------------------------------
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


def _world_step(core: PackHuntEnv, decision_period: int, potential_gamma: float | None, state: EnvState,
                starts: EnvState, used, actions, params: EnvParams):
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
    obs, after, rew, terminated, truncated, _ = hold(core, decision_period).step(None, state, full, params)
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
    * ``step(states, starts, used, actions [N, A], shared, accels) -> (states, used, packed)``;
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

    def step(states, starts, used, actions, shared, accels):
        states, used, packed = batched(functools.partial(_world_step, core, decision_period, potential_gamma))(
            states, starts, used, actions, shared, accels)
        return states, used, packed.reshape(-1, width)

    def describe(states, shared, accels):
        return batched(functools.partial(_describe, core))(states, shared, accels).reshape(-1, width)

    return jax.jit(begin), jax.jit(step), jax.jit(refill), jax.jit(describe)


# -- host side --------------------------------------------------------------------------------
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
            raise ConfigError(f"scenario = {scenario!r} is not known; allowed: 'group' or 'swarm'")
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
        states, used, packed = self._step_fn(w.state, w.starts, w.used, grid, self._shared, self._accels)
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
