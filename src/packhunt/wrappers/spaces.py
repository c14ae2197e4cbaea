"""What the wrappers share: the observation and state spaces' bounds, the actor's settings and the plain env a
checkpoint's policy plays in, in its world, the world state a centralised critic sees and the roles an agent acts
in (PettingZoo, JaxMARL, the Gymnasium vector env and its SB3 adapter all build on these)."""

from __future__ import annotations

import warnings

import numpy as np

from packhunt.core.factory import make
from packhunt.params import check_positive_int
from packhunt.params import UAVS_PER_GROUP, EnvParams
from packhunt.sim import swarm
from packhunt.train.checkpoint import play_settings, read_config
from packhunt.train.play import plain_env

# Float32 rounding (of L and W, of differences, of clip_norm's rescale) moves values by a few ulps,
# ~1e-7 relative; the spaces are widened by far more than that.
RELATIVE_MARGIN = 1e-4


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

    Per group (see :func:`~packhunt.sim.observe.global_state`): four positions and four velocities, the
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


def actor_settings(action_space: str | None, obs_stack: int | None, decision_period: int | None,
                   checkpoint=None) -> tuple[str, int, int]:
    """``(action_space, obs_stack, decision_period)`` of a wrapper: a checkpoint's own (``checkpoint``, a file or run
    folder; a value also given must agree, else :class:`ConfigError` naming it), else those given, else ``'bio'``,
    1 and 1. Checked before anything is compiled."""
    given = dict(action_space=action_space, obs_stack=obs_stack, decision_period=decision_period)
    if checkpoint is not None:
        given = play_settings(checkpoint, given)
    action_space = "bio" if given["action_space"] is None else given["action_space"]
    obs_stack = check_positive_int("obs_stack", 1 if given["obs_stack"] is None else given["obs_stack"])
    decision_period = 1 if given["decision_period"] is None else given["decision_period"]
    return action_space, obs_stack, check_positive_int("decision_period", decision_period)


def core_env(scenario: str, groups: int | None, action_space: str, checkpoint, params: dict):
    """``(env, params)``: a wrapper's plain env and its params. With ``checkpoint`` (a file or run folder), the env its
    policy plays in, in the world it was trained in (:func:`packhunt.train.play.plain_env`: its stored overrides; a
    swarm keeps its own field_length, with a warning) with ``params`` on top; else ``make`` of ``params``."""
    if checkpoint is None:
        return make(scenario, groups=groups, action_space=action_space, **params)
    return plain_env(read_config(checkpoint), scenario, groups, "own",
                     lambda message: warnings.warn(f"checkpoint {checkpoint}: {message}"), **params)


def world_state(env, state):
    """The centralised critic's input, every group's flattened: ``[G * global_state_size]`` (``env.global_state``, the
    trainer's critic input; PettingZoo's ``state()``, JaxMARL's ``obs["world_state"]``), within :func:`state_bounds`."""
    return env.global_state(state).reshape(-1)


def next_roles(env, state, params: EnvParams):
    """``(attack_group [], uav_is_backup [k])``: the roles the next step of ``env`` from ``state`` gives (from the
    enemy's x, :func:`packhunt.sim.swarm.roles`), i.e. whose actions that step ignores (decision E2)."""
    attacker, _, is_backup = swarm.roles(env.core_state(state).enemy_pos[0], params.field_length, env.n_groups,
                                         env.config.grouping)
    return attacker, is_backup
