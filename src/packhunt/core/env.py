"""The attack-defense environment in gymnax's functional style.

``env, params = packhunt.make("group" | "swarm", groups=G, action_space="bio" | "original")`` (:mod:`.factory`);
``obs, state = env.reset(key, params)``;
``obs, state, reward, terminated, truncated, info = env.step(key, state, actions, params)``.

Shapes (``k = 4 G`` UAVs): ``obs [k, 12]``, ``actions`` int ``[k]``, ``reward [k]``,
``terminated``/``truncated`` bool ``[]``. Everything is pure and ``jit``/``vmap``-able; ``params``
holds only traced floats, so a batch can ``vmap`` over them as well as over keys.

``stack(env, obs_stack)`` is the same env whose observation is the last ``obs_stack`` observations of eq. (40),
newest first: ``obs [k, 12 obs_stack]`` (:class:`StackedEnv`; ``obs_stack = 1`` is ``env`` itself).
``hold(env, decision_period)`` decides every ``decision_period`` steps of ``dt`` (:class:`HeldEnv`), and
``actor_env(env, obs_stack, decision_period)`` is both. Every wrapper (these two and :class:`AutoResetWrapper`) is a
:class:`Wrapper`: equal when its fields are, and the inner env's static facts read through it.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from packhunt.sim import actions as actions_lib
from packhunt.sim import observe, reward, sensing, swarm
from packhunt.params import UAVS_PER_GROUP, ConfigError, EnvConfig, EnvParams, check_positive_int, default_params
from packhunt.sim import dynamics, enemy, outcome
from packhunt.sim.layout import check_layout, reset_layout
from packhunt.sim.outcome import Outcome
from packhunt.sim.state import EnvState, make_state


class PackHuntEnv:
    """One group of 4 (``scenario="group"``) or a swarm of ``G`` groups in zones (``"swarm"``)."""

    def __init__(self, config: EnvConfig):
        self.config = config.validate()

    # Equal configs make equal envs, so jit's static-argument cache reuses one compiled program.
    def __eq__(self, other):
        return type(other) is type(self) and other.config == self.config

    def __hash__(self):
        return hash((type(self), self.config))

    # -- static facts -------------------------------------------------------------------------
    @property
    def n_groups(self) -> int:
        return self.config.groups

    @property
    def n_uavs(self) -> int:
        return self.config.n_uavs

    @property
    def max_steps(self) -> int:
        return self.config.max_steps

    @property
    def n_actions(self) -> int:
        return self.config.n_actions

    @property
    def action_names(self) -> tuple[str, ...]:
        return actions_lib.ACTION_NAMES[self.config.action_space]

    obs_size = observe.OBS_SIZE
    global_state_size = observe.GLOBAL_STATE_SIZE
    obs_stack = 1  # observations of eq. (40) in one observation (see StackedEnv)

    @property
    def default_params(self) -> EnvParams:
        return default_params(self.config.scenario, self.config.groups)

    # -- functional API -----------------------------------------------------------------------
    def reset(self, key, params: EnvParams):
        """A seeded episode in the paper's layout (or the pursuit layout, see ``pursuit_prob``).
        Returns ``(obs [k, 12], state)``."""
        state = self._sensing_start(reset_layout(key, params, self.n_groups), key, params)
        return self.observe(state), state

    def reset_to(self, layout, params: EnvParams, key=None):
        """An episode from given bodies: a dict with base, uav_pos, uav_vel, enemy_pos, enemy_vel (``key``: the first
        sensing noise's, of an env that senses; default ``PRNGKey(0)``)."""
        checked = check_layout(dict(layout), self.n_uavs, params)
        state = make_state(checked["uav_pos"], checked["uav_vel"], checked["enemy_pos"], checked["enemy_vel"], checked["base"])
        state = self._sensing_start(state, jax.random.PRNGKey(0) if key is None else key, params)
        return self.observe(state), state

    def _sensing_start(self, state: EnvState, key, params) -> EnvState:
        """``state`` with what its UAVs sense at the start (an env that senses), its own key folded off ``key``."""
        cfg = self.config
        if not cfg.sensing:
            return state
        drawn = None  # an episode's draw of its ranged fields (their own fold of the key; none without ranges)
        if cfg.sensing_ranges:
            drawn = sensing.draw(jax.random.fold_in(key, sensing.RANGE_STREAM), cfg.sensing_ranges, cfg.dt)
        return state.replace(sensing=sensing.start(state.uav_pos, state.uav_vel, state.enemy_pos, state.enemy_vel,
                                                   sensing.step_key(key, 0), params, cfg.max_sensing_delay, drawn))

    def step(self, key, state: EnvState, actions, params: EnvParams):
        """One decision step of ``dt``; the world is deterministic, ``key`` draws only what an env that senses
        senses (:mod:`packhunt.sim.sensing`)."""
        cfg = self.config
        attacker, is_backup, uav_is_backup = swarm.roles(state.enemy_pos[0], params.field_length, self.n_groups, cfg.grouping)
        uav_accel, pd_error = self._our_controls(state, actions, attacker, uav_is_backup, params)
        enemy_accel = enemy.enemy_control(
            state.base, state.enemy_pos, state.uav_pos, params.enemy_max_accel, params.detect_range
        )

        uav_pos, uav_vel, uav_accel = dynamics.integrate(
            state.uav_pos, state.uav_vel, uav_accel, params.max_accel, params.drag, cfg.dt
        )
        enemy_pos, enemy_vel, enemy_accel = dynamics.integrate(
            state.enemy_pos, state.enemy_vel, enemy_accel, params.enemy_max_accel, params.drag, cfg.dt
        )
        uav_pos, uav_vel = dynamics.clamp_to_field(uav_pos, uav_vel, params.field_length, params.field_width)
        enemy_pos, enemy_vel = dynamics.clamp_to_field(enemy_pos, enemy_vel, params.field_length, params.field_width)

        step = state.step + 1
        result = outcome.outcome(
            uav_pos, enemy_pos, state.base, step, self.max_steps, params.attack_range, params.detect_range
        )
        new_state = EnvState(
            uav_pos=uav_pos,
            uav_vel=uav_vel,
            enemy_pos=enemy_pos,
            enemy_vel=enemy_vel,
            base=state.base,
            step=step,
            pd_prev_error=pd_error,
            was_backup=is_backup,
            outcome=result,
            sensing=None if not cfg.sensing else sensing.advance(
                state.sensing, (state.uav_pos, state.uav_vel, state.enemy_pos, state.enemy_vel),
                (uav_pos, uav_vel, enemy_pos, enemy_vel), sensing.step_key(key, step), params, cfg.dt),
        )
        terms = reward.reward_terms(uav_pos, enemy_pos, state.base, step, result, params, cfg.dt, cfg.t_max)
        rew = reward.total_reward(terms, params)
        terminated = (result == Outcome.SUCCESS) | (result == Outcome.EXPOSED)
        truncated = result == Outcome.TIMEOUT
        info = {
            "outcome": result,
            "attack_group": attacker,
            "is_backup": uav_is_backup,
            "reward_terms": terms,
            "time": step * cfg.dt,
            "uavs_in_range": outcome.uavs_in_range(uav_pos, enemy_pos, params.attack_range),
            "uav_accel": uav_accel,
            "enemy_accel": enemy_accel,
        }
        return self.observe(new_state), new_state, rew, terminated, truncated, info

    def _our_controls(self, state: EnvState, actions, attacker, uav_is_backup, params):
        """Our UAVs' controls from the state before the step, on what they sense (the world itself unless the env
        senses): the attack group's actions, the backups' PD of eqs. (17)-(20). ``(uav_accel [k, 2], pd_error [G])``."""
        cfg = self.config
        sensed = state.sensing.sensed if cfg.sensing else None
        policy_accel = self._policy_controls(state, actions, attacker, sensed, params)
        centers = swarm.group_centers(state.uav_pos)
        seen_enemy = state.enemy_pos if sensed is None else jnp.mean(
            sensed.enemy_pos.reshape(-1, UAVS_PER_GROUP, 2), axis=1)  # each backup group's mean of its members' view
        target = swarm.backup_target(centers, state.base, seen_enemy, params.field_width)
        pd_accel, pd_error = swarm.pd_control(
            centers, target, state.pd_prev_error, state.was_backup, params.pd_kp, params.pd_kd, params.max_accel, cfg.dt
        )
        return jnp.where(uav_is_backup[:, None], jnp.repeat(pd_accel, UAVS_PER_GROUP, axis=0), policy_accel), pd_error

    def _policy_controls(self, state: EnvState, actions, attacker, sensed, params):
        """The chosen actions' controls ``[k, 2]``; in a swarm with grouping only the attack group's rows are computed
        (the others are zeros, and the backups' PD replaces them): the nine bio-inspired controls of all twelve UAVs
        were half of the swarm's step (docs/performance.md). The rows computed are the same floats either way."""
        space = self.config.action_space
        if self.n_groups == 1 or not self.config.grouping:
            return actions_lib.controls(space, actions, state.uav_pos, state.uav_vel, state.enemy_pos, state.enemy_vel,
                                        params, sensed)
        first = attacker * UAVS_PER_GROUP
        group = lambda x: swarm.group_rows(x, first)  # noqa: E731
        rows = actions_lib.controls(space, group(jnp.asarray(actions)), group(state.uav_pos), group(state.uav_vel),
                                    state.enemy_pos, state.enemy_vel, params,
                                    None if sensed is None else jax.tree_util.tree_map(group, sensed))
        return jax.lax.dynamic_update_slice_in_dim(jnp.zeros_like(state.uav_pos), rows, first, 0)

    def observe(self, state: EnvState):
        """Eq. (40) for every UAV: ``[k, 12]`` (of what each senses, in an env that senses)."""
        if self.config.sensing:
            return observe.sensed_observation(state.uav_pos, state.uav_vel, state.base, state.sensing.sensed)
        return observe.local_observation(state.uav_pos, state.uav_vel, state.enemy_pos, state.enemy_vel, state.base)

    def observe_group(self, state: EnvState, first):
        """Eq. (40) for the four UAVs ``first .. first + 3`` (one group; ``first`` may be traced): ``[4, 12]``."""
        group = lambda x: swarm.group_rows(x, first)  # noqa: E731
        pos, vel = group(state.uav_pos), group(state.uav_vel)
        if self.config.sensing:
            return observe.sensed_observation(pos, vel, state.base, jax.tree_util.tree_map(group, state.sensing.sensed))
        return observe.local_observation(pos, vel, state.enemy_pos, state.enemy_vel, state.base)

    def global_state(self, state: EnvState):
        """The critic's input, ``[G, 23]``."""
        time_fraction = state.step * self.config.dt / self.config.t_max
        return observe.global_state(
            state.uav_pos, state.uav_vel, state.enemy_pos, state.enemy_vel, state.base, time_fraction
        )

    def core_state(self, state: EnvState) -> EnvState:
        """The world of a state of this env: the state itself (a :class:`StackedEnv`'s holds it in ``core``)."""
        return state

    def reward_terms(self, state: EnvState, params: EnvParams):
        """Every term of eq. (48) per UAV in ``state`` as it stands, ``{name: [k]}`` (as :meth:`step` computes
        them for the state it steps to)."""
        cfg = self.config
        return reward.reward_terms(state.uav_pos, state.enemy_pos, state.base, state.step, state.outcome, params,
                                   cfg.dt, cfg.t_max)


class Wrapper:
    """An env over an inner env. ``fields`` names its identifying attributes, the inner env's first (e.g.
    ``("env", "decision_period")``): two wrappers of one type are equal, and hash alike, when those are equal, so
    jit's static-argument cache reuses one compiled program for equal wrappers. Any other public name it does not
    define itself (static facts: ``config``, ``n_uavs``, ``max_steps``, ...; and the methods it leaves as they are)
    is the inner env's."""

    fields: tuple[str, ...] = ()

    def _identity(self) -> tuple:
        return tuple(getattr(self, name) for name in self.fields)

    def __eq__(self, other):
        return type(other) is type(self) and other._identity() == self._identity()

    def __hash__(self):
        return hash((type(self),) + self._identity())

    def __getattr__(self, name):  # only called for names not found on the wrapper itself
        if name.startswith("_") or name in type(self).fields:  # unset fields (e.g. while unpickling) are not forwarded
            raise AttributeError(name)
        return getattr(getattr(self, self.fields[0]), name)

    def __repr__(self):
        return f"{type(self).__name__}({', '.join(f'{name}={getattr(self, name)!r}' for name in self.fields)})"


@struct.dataclass
class StackedState:
    """The state of a :class:`StackedEnv`: the world and the last ``obs_stack`` observations of every UAV.

    core: the :class:`EnvState` of the world.
    frames: ``[obs_stack, n_uavs, 12]`` float32, ``frames[j]`` eq. (40) of every UAV ``j`` steps ago (newest first),
        each with its own group's mates; at a reset every frame is the first observation.

    The world is read through the env, ``env.core_state(state)`` (the episode loops of
    :mod:`packhunt.core.evaluate` and the scripted policies do), never through the state itself.
    """

    core: EnvState
    frames: jnp.ndarray


class StackedEnv(Wrapper):
    """``env`` whose observation is the last ``obs_stack`` observations of eq. (40), stacked:
    ``obs [n_uavs, 12 obs_stack]``.

    UAV ``i``'s observation is ``frames[0, i], ..., frames[obs_stack - 1, i]`` (newest first), so its
    first 12 values are eq. (40) now and values ``12 j .. 12 j + 11`` eq. (40) ``j`` steps ago. At a
    reset the first observation fills every frame (decision O3). The frames of every UAV live in the
    state (:class:`StackedState`) and shift at every step, backup UAVs' included: a group that becomes
    the attack group sees its own members' past. Same API as :class:`PackHuntEnv` (``reset``,
    ``reset_to``, ``step``, ``observe``, ``observe_group``, ``global_state``, ``core_state``; its static
    facts are ``env``'s but ``obs_size = 12 obs_stack``); make it with :func:`stack`, and wrap it in
    :class:`AutoResetWrapper`, never the other way round.
    """

    fields = ("env", "obs_stack")  # the inner env first, as every Wrapper's

    def __init__(self, env: "PackHuntEnv", obs_stack: int):
        if not isinstance(env, PackHuntEnv):
            raise ConfigError(f"stack: env is a {type(env).__name__}; allowed: a PackHuntEnv (stack the core env, "
                              "then wrap the stack in AutoResetWrapper)")
        self.env, self.obs_stack = env, check_positive_int("obs_stack", obs_stack)

    @property
    def obs_size(self) -> int:
        return observe.OBS_SIZE * self.obs_stack

    def _start(self, obs, state: EnvState):
        stacked = StackedState(core=state, frames=jnp.broadcast_to(obs, (self.obs_stack,) + obs.shape))
        return self.observe(stacked), stacked

    def reset(self, key, params: EnvParams):
        """The env's episode, every frame its first observation: ``(obs [n_uavs, 12 obs_stack], state)``."""
        return self._start(*self.env.reset(key, params))

    def reset_to(self, layout, params: EnvParams):
        """The env's ``reset_to``, every frame its first observation."""
        return self._start(*self.env.reset_to(layout, params))

    def start_from(self, state: EnvState) -> StackedState:
        """A world's state as the start of an episode of this env: every frame its observation, as at a reset."""
        return self._start(self.env.observe(state), state)[1]

    def step(self, key, state: StackedState, actions, params: EnvParams):
        """The env's step; its observation becomes frame 0 and the oldest frame drops out."""
        obs, world, rew, terminated, truncated, info = self.env.step(key, state.core, actions, params)
        stacked = StackedState(core=world, frames=jnp.concatenate([obs[None], state.frames[:-1]], axis=0))
        return self.observe(stacked), stacked, rew, terminated, truncated, info

    def observe(self, state: StackedState):
        """Every UAV's frames, newest first: ``[n_uavs, 12 obs_stack]``."""
        frames = self._frames(state)
        return jnp.moveaxis(frames, 0, 1).reshape(frames.shape[1], -1)

    def observe_group(self, state: StackedState, first):
        """The stacked observations of the UAVs ``first .. first + 3``: ``[4, 12 obs_stack]``."""
        frames = jax.lax.dynamic_slice_in_dim(self._frames(state), first, UAVS_PER_GROUP, axis=1)
        return jnp.moveaxis(frames, 0, 1).reshape(UAVS_PER_GROUP, -1)

    def global_state(self, state: StackedState):
        """The env's critic input, ``[G, 23]`` (the critic sees the world, not the frames)."""
        return self.env.global_state(state.core)

    def core_state(self, state: StackedState) -> EnvState:
        return state.core

    def _frames(self, state):
        if not isinstance(state, StackedState):
            raise ConfigError(f"a {type(state).__name__} given to an env of {self.obs_stack} stacked observations: its "
                              "frames live in a StackedState; run the episodes in this env (its reset and step)")
        return state.frames


def stack(env, obs_stack: int):
    """``env`` seeing the last ``obs_stack`` observations of eq. (40): ``env`` itself for 1 (eq. 40 exactly,
    :class:`EnvState` states), else a :class:`StackedEnv` of its core (a stacked ``env`` is restacked)."""
    core = env.env if isinstance(env, StackedEnv) else env
    if check_positive_int("obs_stack", obs_stack) == 1:
        if not isinstance(core, PackHuntEnv):
            raise ConfigError(f"stack: env is a {type(core).__name__}; allowed: a PackHuntEnv")
        return core
    return StackedEnv(core, obs_stack)


class HeldEnv(Wrapper):
    """``env`` whose policy decides every ``decision_period`` steps: one :meth:`step` holds the same actions for up
    to ``decision_period`` steps of ``dt``, ending early when the episode ends (decision T19).

    The reward is the sum over the steps taken (as ML-Agents sums the rewards between two decisions), ``info`` is
    the last step's with ``info["substeps"]`` (int32 ``[]``, the steps taken: 1 to ``decision_period``) added, and
    the state is the one after the last step taken, so ``state.step`` still counts steps of ``dt`` and the episode
    ends where it would have. In a swarm, a group that becomes the attack group within a held step flies its held
    action (0 for a former backup) until the next decision. Same API and static facts as ``env`` (a
    :class:`PackHuntEnv` or :class:`StackedEnv`, whose frames keep shifting every step); make it with :func:`hold`,
    and wrap it in :class:`AutoResetWrapper`.
    """

    fields = ("env", "decision_period")  # reset, observe, global_state, core_state, static facts: the env's

    def __init__(self, env, decision_period: int):
        if not isinstance(env, (PackHuntEnv, StackedEnv)):
            raise ConfigError(f"hold: env is a {type(env).__name__}; allowed: a PackHuntEnv or a StackedEnv")
        self.env, self.decision_period = env, check_positive_int("decision_period", decision_period)

    def step(self, key, state, actions, params):
        """Up to ``decision_period`` steps of ``env`` with ``actions``: ``(obs, state, reward summed, terminated,
        truncated, info)`` after the last step taken."""
        if isinstance(self.env, StackedEnv):
            return self._step_stacked(key, state, actions, params)
        first = self.env.step(key, state, actions, params)
        last, total, taken = _held(lambda out: self.env.step(key, out[1], actions, params), first,
                                   lambda out: out[2], lambda out: out[3] | out[4], self.decision_period)
        obs, state, _, terminated, truncated, info = last
        return obs, state, total, terminated, truncated, dict(info, substeps=taken)

    def _step_stacked(self, key, state: StackedState, actions, params):
        """:meth:`step` of a :class:`StackedEnv`, its outputs bit for bit, but its core stepped and the frames built
        once at the end from the last ``obs_stack`` worlds kept on the way (frame ``i``: the observation ``i`` steps of
        dt before the last, an old frame where fewer steps were taken). Observing every UAV at every step of dt only
        to shift the frames cost as much as the world's step in the swarm (docs/performance.md)."""
        core, depth = self.env.env, self.env.obs_stack
        step = lambda world: core.step(key, world, actions, params)[1:]  # noqa: E731 (the observation is not needed)

        def advance(carry):  # carry: (the core's step outputs, worlds), worlds[i] the world i steps of dt before
            nxt = step(carry[0][0])
            return nxt, (nxt[0],) + carry[1][:-1]

        first = step(state.core)
        # the entries of worlds past the steps taken are never read
        (last, worlds), total, taken = _held(advance, (first, (first[0],) + (state.core,) * (depth - 1)),
                                             lambda c: c[0][1], lambda c: c[0][2] | c[0][3], self.decision_period)
        world, _, terminated, truncated, info = last
        frames = jnp.stack([jnp.where(i < taken, core.observe(worlds[i]), state.frames[jnp.clip(i - taken, 0, depth - 1)])
                            for i in range(depth)])
        stacked = StackedState(core=world, frames=frames)
        return self.env.observe(stacked), stacked, total, terminated, truncated, dict(info, substeps=taken)


def _held(advance, first, reward, done, length: int):
    """``first`` (a step's outputs) and up to ``length - 1`` more of ``advance(carry) -> carry``, the carry frozen once
    ``done(carry)``: ``(last carry, reward(carry) summed over the steps taken, steps taken: int32 [], 1 to length)``."""

    def one_more(carry, _):
        last, total, taken = carry
        stop = done(last)
        nxt = advance(last)
        last = jax.tree_util.tree_map(lambda old, new: jnp.where(stop, old, new), last, nxt)
        return (last, total + jnp.where(stop, 0.0, reward(nxt)), taken + jnp.where(stop, 0, 1)), None

    (last, total, taken), _ = jax.lax.scan(one_more, (first, reward(first), jnp.ones((), jnp.int32)), None,
                                           length=length - 1)
    return last, total, taken


def hold(env, decision_period: int):
    """``env`` deciding every ``decision_period`` steps of ``dt`` (:class:`HeldEnv`); ``env`` itself for 1."""
    return env if check_positive_int("decision_period", decision_period) == 1 else HeldEnv(env, decision_period)


def actor_env(env, obs_stack: int = 1, decision_period: int = 1):
    """The env an actor of ``obs_stack`` frames deciding every ``decision_period`` steps plays in:
    ``hold(stack(env, obs_stack), decision_period)`` (``env``'s core itself for 1 and 1). An env it made already
    is rewrapped from its core, as :func:`stack` restacks."""
    if isinstance(env, HeldEnv):
        env = env.env
    return hold(stack(env, obs_stack), decision_period)


ACTOR_ENVS = (PackHuntEnv, StackedEnv, HeldEnv)
"""The env types an actor plays in (what :func:`actor_env` makes); an :class:`AutoResetWrapper` is not one."""


class AutoResetWrapper(Wrapper):
    """Resets an episode as soon as it ends, for batched rollouts under ``vmap``.

    ``step`` returns the first observation of the new episode; the finished episode's last
    observation, critic state, outcome and length are in ``info["final_obs"]``,
    ``info["final_global_state"]``, ``info["final_outcome"]`` and ``info["final_steps"]``, so a
    trainer can bootstrap on truncation.
    """

    fields = ("env",)  # reset, observe, global_state, core_state, static facts: the env's

    def __init__(self, env):
        self.env = env

    def step(self, key, state, actions, params):
        key_step, key_reset = jax.random.split(key)
        obs, next_state, rew, terminated, truncated, info = self.env.step(key_step, state, actions, params)
        done = terminated | truncated
        reset_obs, reset_state = self.env.reset(key_reset, params)
        info = dict(
            info,
            final_obs=obs,
            final_global_state=self.env.global_state(next_state),
            final_outcome=self.env.core_state(next_state).outcome,
            final_steps=self.env.core_state(next_state).step,
            done=done,
        )
        next_state = jax.tree_util.tree_map(lambda r, s: jnp.where(done, r, s), reset_state, next_state)
        obs = jnp.where(done, reset_obs, obs)
        return obs, next_state, rew, terminated, truncated, info


__all__ = ["ACTOR_ENVS", "AutoResetWrapper", "ConfigError", "EnvConfig", "EnvParams", "EnvState", "HeldEnv",
           "PackHuntEnv", "StackedEnv", "StackedState", "Wrapper", "actor_env", "hold", "stack"]
