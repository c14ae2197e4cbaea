"""The attack-defense environment in gymnax's functional style.

``env, params = packhunt.make("group" | "swarm", groups=G, action_space="bio" | "original")``;
``obs, state = env.reset(key, params)``;
``obs, state, reward, terminated, truncated, info = env.step(key, state, actions, params)``.

Shapes (``k = 4 G`` UAVs): ``obs [k, 12]``, ``actions`` int ``[k]``, ``reward [k]``,
``terminated``/``truncated`` bool ``[]``. Everything is pure and ``jit``/``vmap``-able; ``params``
holds only traced floats, so a batch can ``vmap`` over them as well as over keys.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from packhunt import actions as actions_lib
from packhunt import observe, reward, swarm
from packhunt.params import UAVS_PER_GROUP, ConfigError, EnvConfig, EnvParams, apply_overrides, default_params, validate_params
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

    @property
    def default_params(self) -> EnvParams:
        return default_params(self.config.scenario, self.config.groups)

    # -- functional API -----------------------------------------------------------------------
    def reset(self, key, params: EnvParams):
        """A seeded episode in the paper's layout (or the pursuit layout, see ``pursuit_prob``).
        Returns ``(obs [k, 12], state)``."""
        state = reset_layout(key, params, self.n_groups)
        return self.observe(state), state

    def reset_to(self, layout, params: EnvParams):
        """An episode from given bodies: a dict with base, uav_pos, uav_vel, enemy_pos, enemy_vel."""
        checked = check_layout(dict(layout), self.n_uavs, params)
        state = make_state(checked["uav_pos"], checked["uav_vel"], checked["enemy_pos"], checked["enemy_vel"], checked["base"])
        return self.observe(state), state

    def step(self, key, state: EnvState, actions, params: EnvParams):
        """One decision step of ``dt``; the world is deterministic, ``key`` is kept for the API."""
        del key
        cfg = self.config
        attacker, is_backup, uav_is_backup = swarm.roles(state.enemy_pos[0], params.field_length, self.n_groups, cfg.grouping)

        # Every control comes from the state before the step.
        policy_accel = actions_lib.controls(
            cfg.action_space, actions, state.uav_pos, state.uav_vel, state.enemy_pos, state.enemy_vel, params
        )
        centers = swarm.group_centers(state.uav_pos)
        target = swarm.backup_target(centers, state.base, state.enemy_pos, params.field_width)
        pd_accel, pd_error = swarm.pd_control(
            centers, target, state.pd_prev_error, state.was_backup, params.pd_kp, params.pd_kd, params.max_accel, cfg.dt
        )
        uav_accel = jnp.where(uav_is_backup[:, None], jnp.repeat(pd_accel, UAVS_PER_GROUP, axis=0), policy_accel)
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

    def observe(self, state: EnvState):
        """Eq. (40) for every UAV: ``[k, 12]``."""
        return observe.local_observation(state.uav_pos, state.uav_vel, state.enemy_pos, state.enemy_vel, state.base)

    def global_state(self, state: EnvState):
        """The critic's input, ``[G, 23]``."""
        time_fraction = state.step * self.config.dt / self.config.t_max
        return observe.global_state(
            state.uav_pos, state.uav_vel, state.enemy_pos, state.enemy_vel, state.base, time_fraction
        )


class AutoResetWrapper:
    """Resets an episode as soon as it ends, for batched rollouts under ``vmap``.

    ``step`` returns the first observation of the new episode; the finished episode's last
    observation, critic state, outcome and length are in ``info["final_obs"]``,
    ``info["final_global_state"]``, ``info["final_outcome"]`` and ``info["final_steps"]``, so a
    trainer can bootstrap on truncation.
    """

    def __init__(self, env: PackHuntEnv):
        self.env = env

    def __getattr__(self, name):
        return getattr(self.env, name)

    def step(self, key, state, actions, params):
        key_step, key_reset = jax.random.split(key)
        obs, next_state, rew, terminated, truncated, info = self.env.step(key_step, state, actions, params)
        done = terminated | truncated
        reset_obs, reset_state = self.env.reset(key_reset, params)
        info = dict(
            info,
            final_obs=obs,
            final_global_state=self.env.global_state(next_state),
            final_outcome=next_state.outcome,
            final_steps=next_state.step,
            done=done,
        )
        next_state = jax.tree_util.tree_map(lambda r, s: jnp.where(done, r, s), reset_state, next_state)
        obs = jnp.where(done, reset_obs, obs)
        return obs, next_state, rew, terminated, truncated, info


def make(
    scenario: str = "group",
    groups: int | None = None,
    action_space: str = "bio",
    dt: float = 0.2,
    t_max: float = 500.0,
    grouping: bool = True,
    **overrides,
) -> tuple[PackHuntEnv, EnvParams]:
    """The environment and its default parameters, checked before anything is compiled.

    ``overrides`` set :class:`EnvParams` fields by name (e.g. ``enemy_max_accel=0.6``); ``grouping=False``
    lets every UAV of a swarm act on its policy (no backups).
    """
    if groups is None:
        groups = 3 if scenario == "swarm" else 1
    config = EnvConfig(scenario=scenario, groups=groups, action_space=action_space, grouping=grouping).validate()
    params, config = apply_overrides(default_params(scenario, groups), config, {"dt": dt, "t_max": t_max, **overrides})
    if scenario == "swarm" and float(params.pursuit_prob) != 0.0:
        raise ConfigError(f"pursuit_prob = {float(params.pursuit_prob):g} is out of range for the swarm; allowed: 0 "
                          "(the pursuit layout is for one group)")
    return PackHuntEnv(config.validate()), validate_params(params)


__all__ = ["AutoResetWrapper", "ConfigError", "PackHuntEnv", "make", "EnvParams", "EnvConfig", "EnvState"]
