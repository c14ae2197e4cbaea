"""The shaped reward of §3.3.3: one function per term (eqs 41-47) and their weighted sum (eq 48)."""

import jax.numpy as jnp

from packhunt.geometry import norm, sort4
from packhunt.params import UAVS_PER_GROUP
from packhunt.sim.outcome import Outcome

TERMS = ("suc", "dis", "encircle", "base", "time")


def lennard_jones(x, rho, c):
    """LJ of eqs. (42)/(46): 1 for ``x <= rho``, then ``4(u^2 - u^4)`` with ``u = 1/(1 + c x/rho)``.

    With ``c = sqrt(2) - 1`` (the default) u = 1/sqrt(2) at x = rho, so LJ = 1 and dLJ/dx = 0 there:
    continuous and C1. The printed ``c = 2 sqrt(2) - 1`` gives 0.4375 just beyond rho.
    """
    u = 1.0 / (1.0 + c * x / rho)
    return jnp.where(x <= rho, 1.0, 4.0 * (u**2 - u**4))


def score_dis(uav_pos, enemy_pos, attack_range, c):
    """Eq. (41): LJ of each UAV's distance to the enemy. ``[k]``."""
    return lennard_jones(norm(enemy_pos - uav_pos), attack_range, c)


def score_encircle(uav_pos, enemy_pos):
    """Eqs. (43)-(44) per group: ``1 - 4 sigma / (sqrt(3) pi)`` in [-1, 1]. ``[G]``.

    theta_i are the gaps between the sorted bearings of the group's four UAVs seen from the enemy
    (they sum to 2 pi); sigma is their standard deviation about pi/2. An even spread gives 1; all
    four on one ray give sigma = sqrt(3) pi / 2 and -1. (The printed ``1 - 2 pi 4 sigma/sqrt(3)``
    reaches -38.5.)
    """
    rel = (uav_pos - enemy_pos).reshape(-1, UAVS_PER_GROUP, 2)
    bearing = sort4(jnp.arctan2(rel[..., 1], rel[..., 0]))
    gaps = jnp.diff(bearing, axis=-1, append=bearing[..., :1] + 2 * jnp.pi)
    sigma = jnp.sqrt(jnp.mean((gaps - jnp.pi / 2) ** 2, axis=-1))  # eq. (43)
    return 1.0 - 4.0 * sigma / (jnp.sqrt(3.0) * jnp.pi)  # eq. (44), corrected


def score_base(enemy_pos, base, detect_range, c):
    """Eq. (45): minus LJ of the enemy's distance to our base. ``[]``."""
    return -lennard_jones(norm(enemy_pos - base), detect_range, c)


def score_time(step, dt, t_max):
    """Eq. (47): t / t_max after the step. ``[]``."""
    return step * dt / t_max


def score_suc(outcome, timeout_score):
    """+1 on success, -1 on exposure, ``timeout_score`` on timeout, 0 while running. ``[]``."""
    return jnp.select(
        [outcome == Outcome.SUCCESS, outcome == Outcome.EXPOSED, outcome == Outcome.TIMEOUT],
        [1.0, -1.0, timeout_score],
        0.0,
    )


def reward_terms(uav_pos, enemy_pos, base, step, outcome, params, dt, t_max):
    """Every term of eq. (48) per UAV, ``{name: [k]}``, shared terms broadcast over the group."""
    n = uav_pos.shape[0]
    c = params.lj_constant
    encircle = jnp.repeat(score_encircle(uav_pos, enemy_pos), UAVS_PER_GROUP)
    return {
        "suc": jnp.broadcast_to(score_suc(outcome, params.timeout_score), (n,)),
        "dis": score_dis(uav_pos, enemy_pos, params.attack_range, c),
        "encircle": encircle,
        "base": jnp.broadcast_to(score_base(enemy_pos, base, params.detect_range, c), (n,)),
        "time": jnp.broadcast_to(score_time(step, dt, t_max), (n,)),
    }


def total_reward(terms, params):
    """Eq. (48): the weighted sum of the terms. ``[k]``."""
    return (
        params.weight_suc * terms["suc"]
        + params.weight_dis * terms["dis"]
        + params.weight_encircle * terms["encircle"]
        + params.weight_base * terms["base"]
        + params.weight_time * terms["time"]
    )


def potential(terms, params):
    """Phi(s) of the potential-based form of eq. (48): its dense part, every weighted term but success. ``[k]``."""
    return sum(getattr(params, f"weight_{t}") * terms[t] for t in TERMS if t != "suc")


def potential_reward(terms_next, phi_now, terminated, gamma, params):
    """Eq. (48) with its dense terms as a potential (Ng, Harada and Russell 1999): ``omega_s suc(s') + gamma Phi(s')
    - Phi(s)``, with Phi = 0 after a terminal step (success or exposure). Over an episode the dense part sums to
    ``-Phi(s_0)`` plus discounting, whatever the policy does, so the optimal policy is the sparse reward's: success
    pays, exposure and timeout cost, and the shaping only tells which way is closer. ``[k]``.

    Eq. (48) as printed pays its dense terms every step: their sum is negative under every policy we measured
    (``benchmarks/reward_terms.py``), so there the shortest episode pays best, an exposure included."""
    phi_next = jnp.where(terminated, 0.0, potential(terms_next, params))
    return params.weight_suc * terms_next["suc"] + gamma * phi_next - phi_now

