"""One episode as a self-contained HTML page that plays it in a browser, offline.

:func:`write_episode_html` writes one file: the page (``viewer.html``), its script (``viewer.js``, plain
JavaScript drawing on two canvases, no library) and the episode's data (JSON) inline; nothing is loaded from
anywhere, so it opens from disk with the network off. The page shows the field, the base with the enemy's
detection circle, the zones, the enemy with its trail and the direction of its potential field (eqs. 10-11),
every UAV in its group's colour with its attack range and its current action, the attack group (its zone shaded,
its UAVs drawn larger), each handover as it happens, the count of UAVs in range against the 4 that an
interception needs, and the outcome; a time slider, play and pause, the speed and single steps; below the field,
each UAV's distance to the enemy [m] and the terms of eq. (48) for one UAV, against time [s].

The data (:func:`episode_data`) holds positions as integers of 0.01 m, accelerations of 0.001 m/s^2 and reward
terms of 0.001 (``scale``); a term's column shared by several UAVs (every shared term of eq. (48), a group's
encirclement) is stored once. A 12-UAV episode of 2,500 steps is about 0.65 MB (tests/test_viewer.py).
:func:`read_episode_data` parses the data back out of a page, :func:`decode_positions` and :func:`decode_term` turn
it into arrays.
"""

from __future__ import annotations

import html
import json
import re
from importlib import resources

import jax
import jax.numpy as jnp
import numpy as np
from matplotlib.colors import to_hex

from packhunt.sim import swarm
from packhunt.geometry import norm
from packhunt.io import atomic_write_text
from packhunt.params import UAVS_PER_GROUP, ConfigError
from packhunt.sim.reward import TERMS
from packhunt.sim.enemy import enemy_control
from packhunt.sim.outcome import UAVS_TO_INTERCEPT, Outcome, uavs_in_range
from packhunt.sim.state import make_state
from packhunt.viz.plots import BASE_COLOR, ENEMY_COLOR, field_geometry, group_color, trajectory_outcome

FORMAT = "packhunt-episode/1"
SCALE = {"pos": 100, "accel": 1000, "reward": 1000}  # stored integer = round(value * scale)
BACKUP = -1  # the action code of a backup UAV's step: the PD controller flies it, its action is ignored
DATA_ID = "episode-data"
_DATA_RE = re.compile(r'<script type="application/json" id="episode-data">(.*?)</script>', re.S)
_TERM_LABELS = {"suc": "success", "dis": "distance", "encircle": "encirclement", "base": "base", "time": "time"}


def quantise(values, scale: int) -> np.ndarray:
    """``round(values * scale)`` as int64, same shape; :class:`ConfigError` on a value that is not finite."""
    values = np.asarray(values, dtype=np.float64)
    if not np.all(np.isfinite(values)):
        raise ConfigError("episode data: a value is not finite (NaN or inf); the viewer stores finite numbers only")
    return np.round(values * scale).astype(np.int64)


def _interleave(xy) -> list[int]:
    """``xy [T+1, 2]`` as the flat ``[x0, y0, x1, y1, ...]`` of integers of 0.01 m."""
    return quantise(xy, SCALE["pos"]).reshape(-1).tolist()


def _columns(values) -> dict:
    """A ``[T+1, k]`` term as its distinct columns: ``{"columns": [u][T+1] ints, "of_uav": [k]}``."""
    q = quantise(values, SCALE["reward"])
    columns, of_uav = np.unique(q, axis=1, return_inverse=True)
    return {"columns": columns.T.tolist(), "of_uav": np.asarray(of_uav).reshape(-1).tolist()}


def env_steps(traj) -> np.ndarray:
    """The env's step (of ``dt``) at each of the ``T+1`` positions, ``[T+1]``: ``traj.step``, or ``0 .. T``."""
    n = len(traj.uav_pos)
    return np.arange(n, dtype=np.int64) if traj.step is None else np.asarray(traj.step, np.int64).reshape(n)


def _states(traj, base, outcome: int):
    """The env states at the ``T+1`` recorded positions (batched ``EnvState``) at their steps, running before the
    last, whose outcome is the episode's."""
    uav_pos, enemy_pos = jnp.asarray(traj.uav_pos, jnp.float32), jnp.asarray(traj.enemy_pos, jnp.float32)
    n = uav_pos.shape[0]
    states = jax.vmap(make_state, in_axes=(0, 0, 0, 0, None))(uav_pos, jnp.asarray(traj.uav_vel, jnp.float32),
                                                              enemy_pos, jnp.asarray(traj.enemy_vel, jnp.float32),
                                                              jnp.asarray(base, jnp.float32))
    outcomes = jnp.zeros(n, jnp.int32).at[n - 1].set(outcome)
    return states.replace(step=jnp.asarray(env_steps(traj), jnp.int32), outcome=outcomes)


def _reward_terms(env, params, states) -> list[dict]:
    """Eq. (48)'s terms at every recorded state (``env.reward_terms``), each with its weight and label."""
    terms = jax.vmap(env.reward_terms, in_axes=(0, None))(states, params)  # {name: [T+1, k]}
    return [dict(name=name, label=_TERM_LABELS.get(name, name), weight=float(getattr(params, f"weight_{name}")),
                 **_columns(np.asarray(terms[name]))) for name in TERMS]


def _roles(env, params, traj) -> tuple[np.ndarray, np.ndarray]:
    """``(attack group [T+1], uav is backup [T+1, k])`` at every recorded position (:func:`packhunt.sim.swarm.roles`)."""
    enemy_x = jnp.asarray(traj.enemy_pos, jnp.float32)[:, 0]
    attacker, _, backup = swarm.roles(enemy_x, params.field_length, env.n_groups, env.config.grouping)
    return np.asarray(attacker, int).reshape(-1), np.asarray(backup, bool).reshape(len(enemy_x), -1)


def _handovers(attacker: np.ndarray) -> list[dict]:
    """Every step at which the attack group changes: ``[{"step", "from", "to"}]`` (0-based groups)."""
    at = np.flatnonzero(attacker[1:] != attacker[:-1]) + 1
    return [{"step": int(t), "from": int(attacker[t - 1]), "to": int(attacker[t])} for t in at]


def _actions(traj, backup: np.ndarray) -> list[list[int]]:
    """Each UAV's action at each of the ``T`` steps, ``[k][T]``, :data:`BACKUP` where the PD controller flew it."""
    actions = np.asarray(traj.actions, dtype=np.int64).reshape(-1, backup.shape[1])
    return np.where(backup[: len(actions)], BACKUP, actions).T.tolist()


def _in_range(traj, attack_range: float) -> tuple[list[int], list[list[int]]]:
    """``(count [T+1], indices [T+1][...])`` of the UAVs holding the enemy within the attack range at each position
    (the count is :func:`packhunt.sim.outcome.uavs_in_range`, eq. 1)."""
    uav, enemy = jnp.asarray(traj.uav_pos, jnp.float32), jnp.asarray(traj.enemy_pos, jnp.float32)
    count = np.asarray(jax.vmap(uavs_in_range, in_axes=(0, 0, None))(uav, enemy, attack_range)).tolist()
    inside = np.asarray(norm(uav - enemy[:, None, :]) <= attack_range)
    return [int(c) for c in count], [np.flatnonzero(row).tolist() for row in inside]


def _ghost(ghost, steps: int) -> dict | None:
    """The sensed enemy of every UAV, ``[T+1, k, 2]`` m, as the page holds it: ``{"pos": [k][2(T+1)]}`` (0.01 m)."""
    if ghost is None:
        return None
    ghost = np.asarray(ghost, np.float32)
    if ghost.ndim != 3 or ghost.shape[0] != steps + 1 or ghost.shape[2] != 2:
        raise ConfigError(f"episode data: the sensed enemy {ghost.shape} is not one trajectory's; allowed: "
                          f"[{steps + 1}, k, 2]")
    return {"pos": [_interleave(ghost[:, i]) for i in range(ghost.shape[1])]}


def episode_data(traj, env, params, *, base=None, title: str = "", ghost=None) -> dict:
    """The viewer's data of ``traj`` (a :class:`~packhunt.core.evaluate.Trajectory` of ``T`` steps of ``env``, any
    wrapper of it) as a JSON-ready dict: geometry, colours, the env's step of each position ``env_step [T+1]`` (time
    is ``env_step * dt``; a multiple of k where ``env`` decides every k steps), ``uav_pos [k][2(T+1)]`` and
    ``enemy_pos [2(T+1)]`` (interleaved x, y in 0.01 m), the enemy's potential-field acceleration ``enemy_field [2(T+1)]`` (0.001 m/s^2),
    the attack group ``[T+1]``, handovers, actions ``[k][T]`` (:data:`BACKUP` for a backup's step), the UAVs in
    range ``[T+1]``, the reward terms of eq. (48) ``[T+1]`` per UAV, and the outcome. The base is
    ``(params.base_x, params.base_y)`` unless ``base`` (e.g. ``state.base``) is given. ``ghost``: where each UAV
    senses the enemy, ``[T+1, k, 2]`` (:func:`packhunt.core.sensed_view.sensed_enemy`, an env that senses), stored
    as ``ghost.pos [k][2(T+1)]`` and drawn as the attack group's ghost markers; without it the data has no ghost.
    """
    geo = field_geometry(params, base)
    uav, enemy = np.asarray(traj.uav_pos, np.float32), np.asarray(traj.enemy_pos, np.float32)
    if uav.ndim != 3 or enemy.shape != (uav.shape[0], 2) or len(traj.actions) != uav.shape[0] - 1:
        raise ConfigError(f"episode data: positions {uav.shape} and {enemy.shape} and {len(traj.actions)} actions "
                          "are not one trajectory; allowed: uav_pos [T+1, k, 2], enemy_pos [T+1, 2], actions [T, k]")
    n_groups, n_uavs = env.n_groups, uav.shape[1]
    attacker, backup = _roles(env, params, traj)
    field = jax.vmap(enemy_control, in_axes=(None, 0, 0, None, None))(
        jnp.asarray(geo["base"], jnp.float32), enemy, uav, params.enemy_max_accel, params.detect_range)
    count, inside = _in_range(traj, geo["attack_range"])
    extra = {} if ghost is None else {"ghost": _ghost(ghost, int(uav.shape[0] - 1))}
    return extra | {
        "format": FORMAT, "title": title, "dt": float(env.config.dt), "t_max": float(env.config.t_max),
        "steps": int(uav.shape[0] - 1), "env_step": env_steps(traj).tolist(), "n_uavs": int(n_uavs),
        "n_groups": int(n_groups),
        "uavs_per_group": UAVS_PER_GROUP, "uavs_to_intercept": UAVS_TO_INTERCEPT, "grouping": bool(env.config.grouping),
        "field": {"length": geo["length"], "width": geo["width"]}, "base": [float(v) for v in geo["base"]],
        "attack_range": geo["attack_range"], "detect_range": geo["detect_range"],
        "enemy_max_accel": float(params.enemy_max_accel), "scale": SCALE,
        "colors": {"groups": [to_hex(group_color(g)) for g in range(n_groups)], "enemy": to_hex(ENEMY_COLOR),
                   "base": to_hex(BASE_COLOR)},
        "uav_pos": [_interleave(uav[:, i]) for i in range(n_uavs)], "enemy_pos": _interleave(enemy),
        "enemy_field": quantise(field, SCALE["accel"]).reshape(-1).tolist(),
        "attack_group": attacker.tolist(), "handovers": _handovers(attacker),
        "action_names": list(env.action_names), "backup_action": BACKUP, "actions": _actions(traj, backup),
        "in_range_count": count, "in_range": inside,
        "reward_terms": _reward_terms(env, params, _states(traj, geo["base"], int(traj.outcome))),
        "outcome": trajectory_outcome(traj), "ended": int(traj.outcome) != Outcome.RUNNING,
    }


def _template(name: str) -> str:
    return resources.files("packhunt.viz").joinpath(name).read_text(encoding="utf-8")


def episode_html(data: dict) -> str:
    """The page of :func:`episode_data`'s ``data``: one HTML document with its script and data inline."""
    fill = {"TITLE": html.escape(data.get("title") or "packhunt episode"),
            "SCRIPT": _template("viewer.js").replace("</", "<\\/"),
            "DATA": json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")}
    return re.sub(r"@@(TITLE|SCRIPT|DATA)@@", lambda m: fill[m.group(1)], _template("viewer.html"))


def write_episode_html(traj, env, params, path, *, base=None, title: str = "", ghost=None) -> int:
    """Write the page of ``traj`` (:func:`episode_data`, :func:`episode_html`; ``ghost``: each UAV's sensed enemy) at
    ``path`` atomically; returns its size in bytes."""
    page = episode_html(episode_data(traj, env, params, base=base, title=title, ghost=ghost))
    atomic_write_text(path, page)
    return len(page.encode())


def read_episode_data(page: str) -> dict:
    """The data embedded in a page of :func:`episode_html` (the inverse of ``episode_html``)."""
    match = _DATA_RE.search(page)
    if match is None:
        raise ConfigError(f"no <script id=\"{DATA_ID}\"> in the page: it is not a packhunt episode viewer")
    return json.loads(match.group(1))


def decode_positions(data: dict) -> tuple[np.ndarray, np.ndarray]:
    """``(uav_pos [T+1, k, 2], enemy_pos [T+1, 2])`` in metres from the data of a page."""
    scale = float(data["scale"]["pos"])
    uav = np.asarray(data["uav_pos"], np.float64).reshape(data["n_uavs"], -1, 2) / scale
    return np.moveaxis(uav, 0, 1), np.asarray(data["enemy_pos"], np.float64).reshape(-1, 2) / scale


def decode_term(data: dict, name: str) -> np.ndarray:
    """Eq. (48)'s term ``name`` of every UAV at every position, ``[T+1, k]``, from the data of a page."""
    term = next((t for t in data["reward_terms"] if t["name"] == name), None)
    if term is None:
        names = [t["name"] for t in data["reward_terms"]]
        raise ConfigError(f"reward term {name!r} is not in the page; allowed: {names}")
    columns = np.asarray(term["columns"], np.float64) / float(data["scale"]["reward"])  # [u, T+1]
    return columns[np.asarray(term["of_uav"])].T
