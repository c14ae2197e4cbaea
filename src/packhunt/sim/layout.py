"""Initial layouts (§4.1, Figures 15-16), seeded, or loaded from a JSON file.

Group field (100 m x 100 m): base (10, 50); the four UAVs on a vertical line at x = 20,
y = 35, 45, 55, 65 (UAV 1 lowest), each coordinate with uniform noise of +-2 m; the enemy at
(90 +- 5, 50 +- 20); everything at rest.

Swarm of G groups (58.3 m a zone, 175 m for G = 3): the same base; group g starts on the same
line 20 m inside its zone's base-side edge (x = 20, 78.3, 136.7 for G = 3); the enemy at
(L - 10 +- 5, 50 +- 20).

Every number above is a field of :class:`~packhunt.params.EnvParams`.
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
