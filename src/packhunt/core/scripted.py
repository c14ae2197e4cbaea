"""Scripted policies, the baselines every learned policy is measured against.

A policy is a pure function ``policy(key, state, params) -> actions int32 [k]``.

* ``constant:<name>``: every UAV takes the named action of the env's action space.
* ``random``: every UAV draws an action uniformly.
* ``heuristic`` (bio-inspired space only): hold and close. Each UAV approaches while it is farther
  than ``2 rho_det`` from the enemy; inside that ring it watches (circles the enemy), the UAVs on
  the right of the enemy's line to the base (seen along it) clockwise and those on the left
  counter-clockwise, so the group spreads round the enemy; once all four members of its group are inside the ring, it
  attacks.
* ``formation`` (both action spaces): a formation controller projected onto the action space. The
  four UAVs of a group hold slots on an arc 10 m in front of the enemy (at +-20 and +-60 degrees
  from its line to the base, assigned by angular order so that no two cross); the arc stalls the
  enemy with its repulsion. Once all four are within 12.5 m, the slots move to a ring of 3.5 m at
  +-45 and +-135 degrees, which closes round the enemy. Each UAV takes the action whose control is
  nearest (Euclidean) to a PD pull toward its slot. It is the teacher of the warm start.
* ``formation-tuned``: the same with the gains of :data:`TUNED_GAINS` (the ring closes at 10 m; k_p 0.25, k_d 1.5).
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp

from packhunt.sim import swarm
from packhunt.sim.actions import ACTION_NAMES, BIO_ACTIONS, bio_controls, original_controls
from packhunt.geometry import norm, unit
from packhunt.params import UAVS_PER_GROUP, ConfigError

Policy = Callable

APPROACH, WATCH_CW, WATCH_CCW, ATTACK = (BIO_ACTIONS.index(n) for n in ("approach", "watch_cw", "watch_ccw", "attack"))
HOLD_RING = 2.0  # in units of rho_det


def constant(action: int, n_uavs: int) -> Policy:
    def policy(key, state, params):
        return jnp.full((n_uavs,), action, jnp.int32)

    return policy


def uniform_random(n_actions: int, n_uavs: int) -> Policy:
    def policy(key, state, params):
        return jax.random.randint(key, (n_uavs,), 0, n_actions, dtype=jnp.int32)

    return policy


def heuristic(key, state, params):
    """Hold-and-close: approach, spread round the enemy with watch, attack once all four are close."""
    rel = state.uav_pos - state.enemy_pos
    dist = norm(rel)
    ring = HOLD_RING * params.detect_range
    inside = dist <= ring
    group_inside = jnp.repeat(jnp.all(inside.reshape(-1, UAVS_PER_GROUP), axis=1), UAVS_PER_GROUP)
    to_base = state.base - state.enemy_pos
    # Right of the enemy's line to the base (cross < 0, seen along it): circle clockwise.
    cross = to_base[0] * rel[:, 1] - to_base[1] * rel[:, 0]
    watch = jnp.where(cross < 0, WATCH_CW, WATCH_CCW)
    return jnp.where(~inside, APPROACH, jnp.where(group_inside, ATTACK, watch)).astype(jnp.int32)


# formation: slot geometry (m, degrees from the enemy's line to the base) and the PD gains of the pull.
STANDOFF_RADIUS = 10.0
STANDOFF_ANGLES = (-60.0, -20.0, 20.0, 60.0)
CAPTURE_RADIUS = 3.5
CAPTURE_ANGLES = (-135.0, -45.0, 45.0, 135.0)


class FormationGains(NamedTuple):
    """When the ring closes and how hard each UAV is pulled toward its slot."""

    capture_trigger: float = 12.5  # m: all four this close to the enemy -> the capture ring
    slot_kp: float = 0.3  # 1/s^2
    slot_kd: float = 1.0  # 1/s


SHIPPED_GAINS = FormationGains()
# formation-tuned: a 3 x 3 x 3 grid over (capture_trigger, slot_kd, slot_kp) scored on 400 group episodes at a_max
# 0.75, 0.8 and 0.9 (shared/evidence); it lifts the group at 0.75-0.9 and costs the swarm 3-6 points (docs/training.md).
TUNED_GAINS = FormationGains(capture_trigger=10.0, slot_kp=0.25, slot_kd=1.5)


def formation_slots(uav_pos, enemy_pos, base, radius, angles_deg):
    """Slot of each UAV ``[k, 2]``: ``enemy + radius * R(angle) u``, ``u`` the unit vector from the enemy to the base.

    Within each group of 4, the UAV with the k-th smallest signed angle (seen from the enemy,
    counter-clockwise from ``u``, in (-180, 180]) takes the k-th smallest slot angle, so slots never make UAVs
    cross; the cut is straight behind the enemy, where no slot is.
    """
    forward = unit(base - enemy_pos)
    rel = uav_pos - enemy_pos
    cross = forward[0] * rel[:, 1] - forward[1] * rel[:, 0]
    angle = jnp.arctan2(cross, rel @ forward).reshape(-1, UAVS_PER_GROUP)
    rank = jnp.argsort(jnp.argsort(angle, axis=1), axis=1).reshape(-1)
    slot_angle = jnp.deg2rad(jnp.asarray(angles_deg, jnp.float32))[rank]
    c, s = jnp.cos(slot_angle), jnp.sin(slot_angle)
    direction = jnp.stack([forward[0] * c - forward[1] * s, forward[1] * c + forward[0] * s], axis=-1)
    return enemy_pos + radius * direction


def formation_control(state, gains: FormationGains = SHIPPED_GAINS):
    """The PD pull toward each UAV's formation slot ``[k, 2]`` (before projection onto the actions)."""
    dist = norm(state.uav_pos - state.enemy_pos).reshape(-1, UAVS_PER_GROUP)
    capture = jnp.repeat(jnp.all(dist < gains.capture_trigger, axis=1), UAVS_PER_GROUP)[:, None]
    standoff = formation_slots(state.uav_pos, state.enemy_pos, state.base, STANDOFF_RADIUS, STANDOFF_ANGLES)
    close = formation_slots(state.uav_pos, state.enemy_pos, state.base, CAPTURE_RADIUS, CAPTURE_ANGLES)
    slot = jnp.where(capture, close, standoff)
    return gains.slot_kp * (slot - state.uav_pos) - gains.slot_kd * (state.uav_vel - state.enemy_vel)


def nearest_action(table, desired):
    """Index of the row of ``table [k, A, 2]`` nearest to ``desired [k, 2]``: ``[k]`` int32."""
    return jnp.argmin(norm(table - desired[:, None, :]), axis=1).astype(jnp.int32)


# Bio actions whose control needs more than the UAV's own observation (eq. 40): attack and retreat aim at the
# predicted enemy (eq. 29, the enemy's absolute velocity), alignment follows the mates' velocities (eq. 32).
UNOBSERVABLE_ACTIONS = tuple(BIO_ACTIONS.index(n) for n in ("attack", "retreat", "alignment"))


def formation(action_space: str, local: bool = False, gains: FormationGains = SHIPPED_GAINS) -> Policy:
    """The formation controller with ``gains``; ``local`` (bio only) restricts it to the actions whose control
    follows from the UAV's own observation, so that its choice is a function of that observation, and a shared
    actor on eq. (40) can copy it exactly."""
    excluded = jnp.zeros(len(BIO_ACTIONS), bool).at[jnp.asarray(UNOBSERVABLE_ACTIONS)].set(local)

    def policy(key, state, params):
        if action_space == "bio":
            table = bio_controls(state.uav_pos, state.uav_vel, state.enemy_pos, state.enemy_vel, params)
            table = jnp.where(excluded[None, :, None], jnp.inf, table)
        else:
            table = original_controls(state.uav_pos.shape[0], params)
        return nearest_action(table, formation_control(state, gains))

    return policy


def perceived(state, uav):
    """The world as UAV ``uav`` (traced) senses it, as a state a scripted policy reads: its own body and the base as
    they are, the enemy and its group's three mates as it senses them (:mod:`packhunt.sim.sensing`); the other
    groups' UAVs, which a group's policy never reads, as they are."""
    sensed = state.sensing.sensed
    mates = (uav // UAVS_PER_GROUP) * UAVS_PER_GROUP + MATE_INDEX[uav % UAVS_PER_GROUP]  # [3]
    return state.replace(uav_pos=state.uav_pos.at[mates].set(sensed.mate_pos[uav]),
                         uav_vel=state.uav_vel.at[mates].set(sensed.mate_vel[uav]),
                         enemy_pos=sensed.enemy_pos[uav], enemy_vel=sensed.enemy_vel[uav])


# For UAV i of a group, its three mates in ascending order (eq. 40's order, as sim.observe.mates_of gives them).
MATE_INDEX = jnp.array([[j for j in range(UAVS_PER_GROUP) if j != i] for i in range(UAVS_PER_GROUP)])


def own_group(state, first):
    """``state`` with the bodies of our UAVs ``first .. first + 3`` alone (one group): what a policy that reads each
    group's own bodies (:data:`BODY_READERS`) needs to choose that group's actions."""
    return state.replace(uav_pos=swarm.group_rows(state.uav_pos, first), uav_vel=swarm.group_rows(state.uav_vel, first))


def on_senses(policy: Policy, env, by_group: bool = False) -> Policy:
    """``policy`` deciding on what each UAV senses, in an env that senses (``env.config.sensing``; else ``policy``
    itself): each UAV of the attack group (of every group, without grouping) runs the policy on its own
    :func:`perceived` world and takes its own action there; the backups' actions, which the env ignores, are 0.
    ``by_group``: ``policy`` reads each group's own bodies alone (:data:`BODY_READERS`), so each UAV runs it on its
    own group's four, not the whole swarm."""
    config = env.config
    if not config.sensing:
        return policy
    n_groups, acting = config.groups, config.n_uavs if not config.grouping else UAVS_PER_GROUP

    def own_action(key, seen, params, uav):
        if not by_group:
            return policy(key, seen, params)[uav]
        return policy(key, own_group(seen, (uav // UAVS_PER_GROUP) * UAVS_PER_GROUP), params)[uav % UAVS_PER_GROUP]

    def sensed_policy(key, state, params):
        first = 0 if acting == config.n_uavs else swarm.attack_first(state.enemy_pos[0], params.field_length, n_groups)
        uavs = first + jnp.arange(acting)
        actions = jax.vmap(lambda u: own_action(key, perceived(state, u), params, u))(uavs)
        return jnp.zeros(config.n_uavs, jnp.int32).at[uavs].set(actions.astype(jnp.int32))

    return sensed_policy


def policy_names(action_space: str) -> list[str]:
    names = [f"constant:{a}" for a in ACTION_NAMES[action_space]] + ["random", "formation", "formation-tuned"]
    return names + (["formation-local", "heuristic"] if action_space == "bio" else [])


def on_attack_group(policy: Policy, env) -> Policy:
    """``policy`` (one that reads the UAVs' bodies of the state it is given) run on the attack group's four UAVs
    alone, in a swarm with grouping (else ``policy`` itself); the backups' actions, which the env ignores, are 0. The
    group's actions are the ones ``policy`` chooses for them among all the swarm's UAVs (each group's choice reads
    its own four only)."""
    config = env.config
    if config.groups == 1 or not config.grouping:
        return policy

    def group_policy(key, state, params):
        first = swarm.attack_first(state.enemy_pos[0], params.field_length, config.groups)
        actions = policy(key, own_group(state, first), params)
        return jax.lax.dynamic_update_slice_in_dim(jnp.zeros(config.n_uavs, jnp.int32), actions.astype(jnp.int32),
                                                   first, 0)

    return group_policy


def get_policy(name: str, env) -> Policy:
    """The scripted policy called ``name`` for ``env``, deciding on what each UAV senses where ``env`` senses
    (:func:`on_senses`, each UAV on its own group's four bodies as it senses them, for the policies that read
    the bodies: ``formation``, ``formation-tuned``, ``formation-local``, ``heuristic``); in a swarm that does not
    sense, those decide for the attack group alone (:func:`on_attack_group`); :class:`ConfigError` if there is
    none."""
    policy, by_group = _named_policy(name, env), name in BODY_READERS
    if env.config.sensing:
        return on_senses(policy, env, by_group)
    return on_attack_group(policy, env) if by_group else policy


BODY_READERS = ("formation", "formation-tuned", "formation-local", "heuristic")
"""The scripted policies whose actions are a function of each group's own bodies (a group's choice reads its four)."""


def _named_policy(name: str, env) -> Policy:
    space = env.config.action_space
    if name.startswith("constant:"):
        action = name.split(":", 1)[1]
        if action not in ACTION_NAMES[space]:
            raise ConfigError(
                f"policy {name!r}: action {action!r} is not in the {space} action space; "
                f"allowed: {', '.join(ACTION_NAMES[space])}"
            )
        return constant(ACTION_NAMES[space].index(action), env.n_uavs)
    if name == "random":
        return uniform_random(env.n_actions, env.n_uavs)
    if name == "formation":
        return formation(space)
    if name == "formation-tuned":
        return formation(space, gains=TUNED_GAINS)
    if name == "formation-local" and space == "bio":
        return formation(space, local=True)
    if name == "heuristic" and space == "bio":
        return heuristic
    raise ConfigError(f"policy {name!r} is not known for the {space} action space; allowed: {', '.join(policy_names(space))}")
