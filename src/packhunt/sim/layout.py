"""Initial layouts (§4.1, Figures 15-16), seeded, or loaded from a JSON file.

Group field (100 m x 100 m): base (10, 50); the four UAVs on a vertical line at x = 20,
y = 35, 45, 55, 65 (UAV 1 lowest), each coordinate with uniform noise of +-2 m; the enemy at
(90 +- 5, 50 +- 20); everything at rest.

Swarm of G groups (58.3 m a zone, 175 m for G = 3): the same base; group g starts on the same
line 20 m inside its zone's base-side edge (x = 20, 78.3, 136.7 for G = 3); the enemy at
(L - 10 +- 5, 50 +- 20).

Every number above is a field of :class:`~packhunt.params.EnvParams`.

The pursuit layout (group only, drawn with probability ``pursuit_prob``) shows the attack group the
states it meets inside a swarm and never in the paper's layout: the enemy anywhere from 20 m in
front of the base to the far edge (so the base can be 150 m away) and already flying toward it,
the group anywhere within ``pursuit_max_dist`` of the enemy, in a rotated line and already moving
together, as after the backup groups' PD flight or a handover mid-pursuit.
"""

import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from packhunt.params import UAVS_PER_GROUP, ConfigError, EnvParams
from packhunt.sim.state import EnvState, make_state


def nominal_uav_positions(params: EnvParams, n_groups: int):
    """``[4G, 2]`` starting positions without noise."""
    zone = params.field_length / n_groups
    line_x = jnp.arange(n_groups) * zone + params.uav_line_offset  # [G]
    offsets = (jnp.arange(UAVS_PER_GROUP) - 1.5) * params.uav_spacing  # -15, -5, 5, 15
    x = jnp.repeat(line_x, UAVS_PER_GROUP)
    y = params.base_y + jnp.tile(offsets, n_groups)
    return jnp.stack([x, y], axis=-1)


def random_layout(key, params: EnvParams, n_groups: int) -> EnvState:
    """The paper's starting layout with its noise, all bodies at rest."""
    k_uav, k_enemy = jax.random.split(key)
    n_uavs = UAVS_PER_GROUP * n_groups
    uav_pos = nominal_uav_positions(params, n_groups) + params.uav_noise * jax.random.uniform(
        k_uav, (n_uavs, 2), minval=-1.0, maxval=1.0
    )
    noise = jax.random.uniform(k_enemy, (2,), minval=-1.0, maxval=1.0)
    enemy_pos = jnp.stack(
        [
            params.field_length - params.enemy_offset + params.enemy_x_noise * noise[0],
            params.base_y + params.enemy_y_noise * noise[1],
        ]
    )
    zeros = jnp.zeros_like(uav_pos)
    base = jnp.stack([jnp.asarray(params.base_x, jnp.float32), jnp.asarray(params.base_y, jnp.float32)])
    return make_state(uav_pos, zeros, enemy_pos, jnp.zeros(2), base)


def pursuit_layout(key, params: EnvParams) -> EnvState:
    """The randomised pursuit layout of one group (see the module docstring)."""
    k = jax.random.split(key, 9)
    u = lambda i, lo, hi, shape=(): jax.random.uniform(k[i], shape, minval=lo, maxval=hi)  # noqa: E731
    length, width = params.field_length, params.field_width
    base = jnp.stack([jnp.asarray(params.base_x, jnp.float32), jnp.asarray(params.base_y, jnp.float32)])
    enemy_pos = jnp.stack([u(0, jnp.minimum(params.base_x + 20.0, length - 5.0), length - 5.0),
                           jnp.clip(params.base_y + u(1, -25.0, 25.0), 5.0, width - 5.0)])
    to_base = jnp.arctan2(base[1] - enemy_pos[1], base[0] - enemy_pos[0])
    heading = to_base + u(2, -0.5, 0.5)  # within ~30 degrees of the line to the base
    enemy_vel = u(3, 0.0, 1.0) * params.enemy_max_speed * jnp.stack([jnp.cos(heading), jnp.sin(heading)])
    bearing = to_base + u(4, -2.6, 2.6)  # mostly in front of the enemy, sometimes beside or behind it
    center = enemy_pos + u(5, 5.0, params.pursuit_max_dist) * jnp.stack([jnp.cos(bearing), jnp.sin(bearing)])
    line_angle = u(6, -jnp.pi, jnp.pi)
    along = (jnp.arange(UAVS_PER_GROUP) - 1.5) * params.uav_spacing
    line = along[:, None] * jnp.stack([jnp.cos(line_angle), jnp.sin(line_angle)])
    uav_pos = center + line + params.uav_noise * u(7, -1.0, 1.0, (UAVS_PER_GROUP, 2))
    uav_pos = jnp.clip(uav_pos, 0.0, jnp.stack([length, width]))
    drift, noise = jax.random.split(k[8])
    drift_angle = jax.random.uniform(drift, (), minval=-jnp.pi, maxval=jnp.pi)
    speed = jax.random.uniform(jax.random.fold_in(drift, 1), ()) * params.max_speed
    uav_vel = speed * jnp.stack([jnp.cos(drift_angle), jnp.sin(drift_angle)]) + 0.1 * params.max_speed * (
        jax.random.uniform(noise, (UAVS_PER_GROUP, 2), minval=-1.0, maxval=1.0))
    uav_vel = uav_vel * jnp.minimum(1.0, params.max_speed / jnp.maximum(jnp.linalg.norm(uav_vel, axis=-1, keepdims=True), 1e-9))
    return make_state(uav_pos, uav_vel, enemy_pos, enemy_vel, base)


def reset_layout(key, params: EnvParams, n_groups: int) -> EnvState:
    """The paper's layout, or with probability ``pursuit_prob`` (one group only) the pursuit layout."""
    if n_groups != 1:
        return random_layout(key, params, n_groups)
    # The paper's layout draws from ``key`` itself, so with pursuit_prob = 0 every episode is what it always was.
    paper = random_layout(key, params, 1)
    pursuit = pursuit_layout(jax.random.fold_in(key, 1), params)
    use = jax.random.uniform(jax.random.fold_in(key, 2)) < params.pursuit_prob
    return jax.tree_util.tree_map(lambda a, b: jnp.where(use, a, b), pursuit, paper)


INIT_KEYS = ("base", "uav_pos", "uav_vel", "enemy_pos", "enemy_vel")


def load_layout(path, n_uavs: int, params: EnvParams) -> dict[str, np.ndarray]:
    """Read ``{"base", "uav_pos", "uav_vel", "enemy_pos", "enemy_vel"}`` from JSON and check it.

    ``uav_vel`` and ``enemy_vel`` default to rest. Raises :class:`ConfigError` on a missing file,
    malformed JSON, a wrong shape, or a body outside the field.
    """
    path = Path(path)
    try:
        raw = json.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"--init {path}: no such file") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ConfigError(f"--init {path}: malformed JSON ({err})") from None
    return check_layout(raw, n_uavs, params, source=str(path))


def check_layout(raw, n_uavs: int, params: EnvParams, source: str = "layout") -> dict[str, np.ndarray]:
    if not isinstance(raw, dict):
        raise ConfigError(f"{source}: expected a JSON object with keys {', '.join(INIT_KEYS)}")
    unknown = set(raw) - set(INIT_KEYS)
    if unknown:
        raise ConfigError(f"{source}: unknown keys {sorted(unknown)}; allowed: {', '.join(INIT_KEYS)}")
    shapes = {"base": (2,), "uav_pos": (n_uavs, 2), "uav_vel": (n_uavs, 2), "enemy_pos": (2,), "enemy_vel": (2,)}
    defaults = {"uav_vel": np.zeros((n_uavs, 2)), "enemy_vel": np.zeros(2)}
    out = {}
    for key, shape in shapes.items():
        if key not in raw:
            if key in defaults:
                out[key] = defaults[key]
                continue
            raise ConfigError(f"{source}: missing key {key!r}")
        try:
            arr = np.asarray(raw[key], dtype=np.float64)
        except (TypeError, ValueError):
            raise ConfigError(f"{source}: {key} is not an array of numbers") from None
        if arr.shape != shape:
            what = f"{n_uavs} UAVs" if key.startswith("uav") else "one [x, y] pair"
            raise ConfigError(f"{source}: {key} has shape {list(arr.shape)}, expected {list(shape)} ({what})")
        if not np.all(np.isfinite(arr)):
            raise ConfigError(f"{source}: {key} holds a non-finite number")
        out[key] = arr
    length, width = float(params.field_length), float(params.field_width)
    for key in ("base", "uav_pos", "enemy_pos"):
        pts = out[key].reshape(-1, 2)
        outside = (pts[:, 0] < 0) | (pts[:, 0] > length) | (pts[:, 1] < 0) | (pts[:, 1] > width)
        if np.any(outside):
            i = int(np.argmax(outside))
            where = f"{key}[{i}]" if key == "uav_pos" else key
            raise ConfigError(
                f"{source}: {where} = {pts[i].tolist()} is outside the field; allowed: "
                f"0 <= x <= {length:g}, 0 <= y <= {width:g}"
            )
    vmax, vmax_e = float(params.max_speed), float(params.enemy_max_speed)
    if np.any(np.linalg.norm(out["uav_vel"], axis=-1) > vmax * (1 + 1e-6)):
        raise ConfigError(f"{source}: uav_vel exceeds v_max = {vmax:g} m/s")
    if np.linalg.norm(out["enemy_vel"]) > vmax_e * (1 + 1e-6):
        raise ConfigError(f"{source}: enemy_vel exceeds v_max^enemy = {vmax_e:g} m/s")
    return out
