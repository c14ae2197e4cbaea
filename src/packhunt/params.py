"""Parameters of the world: Table 1 of the paper, the reward weights of eq. (48), the swarm geometry.

Two kinds of values:

* :class:`EnvParams` holds every float that does not set an array shape or a loop length. It is a
  ``flax.struct.dataclass`` whose leaves are traced, so a sweep can ``vmap`` over any of them
  (e.g. ``enemy_max_accel``). Change one with ``params.replace(enemy_max_accel=0.6)``.
* :class:`EnvConfig` holds the static values (scenario, number of groups, action space, ``dt``,
  ``t_max``): they fix shapes and the episode's step limit, so they are fixed when the env is made.

Both are validated on the host, before any compilation, by :func:`validate_params` and
:meth:`EnvConfig.validate`; bad values raise :class:`ConfigError` naming the field, its value and
the allowed range.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import math
import textwrap
from typing import Any

import numbers

import numpy as np
from flax import struct

from packhunt.choices import ACTION_SPACES, MODES, SCENARIOS, SWARM_GROUPS, ConfigError  # noqa: F401 (re-exported)

SQRT2_MINUS_1 = math.sqrt(2.0) - 1.0
PRINTED_LJ_CONSTANT = 2.0 * math.sqrt(2.0) - 1.0
UAVS_PER_GROUP = 4
ZONE_LENGTH = 175.0 / 3.0  # m, one zone of the paper's 175 m field of 3 groups


@struct.dataclass
class EnvParams:
    """Traced parameters of the world. Defaults: Table 1, eq. (48), §3.2 and §4.1 of the paper."""

    drag: float = 0.3
    """lambda, linear drag coefficient of every UAV [1/s] (eqs 4, 7)."""
    max_accel: float = 0.3
    """a_max, maximum acceleration of our UAVs [m/s^2] (eq 5); v_max = a_max / lambda."""
    enemy_max_accel: float = 0.45
    """a_max^enemy, maximum acceleration of the enemy [m/s^2] (eq 8); v_max^enemy = a_max^enemy / lambda."""
    attack_range: float = 5.0
    """rho_atk, attack range of our UAVs [m] (eq 1)."""
    detect_range: float = 5.0
    """rho_det, detection range of the enemy [m] (eqs 2, 13)."""
    lambda_p: float = 0.4
    """lead coefficient of attack/retreat's predicted enemy position [s/m] (eq 29)."""
    weight_suc: float = 10.0
    """omega_s, weight of score_suc (eq 48)."""
    weight_dis: float = 2.0
    """omega_d, weight of score_dis (eq 48)."""
    weight_encircle: float = 3.0
    """omega_e, weight of score_encircle (eq 48)."""
    weight_base: float = 3.0
    """omega_b, weight of score_base (eq 48)."""
    weight_time: float = 1.0
    """omega_t, weight of score_time (eq 48)."""
    timeout_score: float = -1.0
    """score_suc paid on a timeout (eq 3: the mission failed)."""
    lj_constant: float = SQRT2_MINUS_1
    """c of the LJ function of eqs 42/46; sqrt(2)-1 makes LJ C1 at x = rho, the paper prints 2*sqrt(2)-1."""
    pd_kp: float = 2.5
    """k_p of the backup groups' PD controller [1/s^2] (eq 20)."""
    pd_kd: float = 2.2
    """k_d of the backup groups' PD controller [1/s] (eq 20)."""
    field_length: float = 100.0
    """length of the field along x [m]; the swarm's zones split it into equal parts."""
    field_width: float = 100.0
    """width of the field along y [m]."""
    base_x: float = 10.0
    """x of our base [m]."""
    base_y: float = 50.0
    """y of our base [m]."""
    uav_line_offset: float = 20.0
    """distance of each group's starting line from its zone's base-side edge [m]."""
    uav_spacing: float = 10.0
    """spacing of the four UAVs along their starting line, centred on base_y [m]."""
    uav_noise: float = 2.0
    """half-width of the uniform noise on each starting UAV coordinate [m]."""
    enemy_offset: float = 10.0
    """distance of the enemy's mean start from the field's far edge [m]."""
    enemy_x_noise: float = 5.0
    """half-width of the uniform noise on the enemy's starting x [m]."""
    enemy_y_noise: float = 20.0
    """half-width of the uniform noise on the enemy's starting y [m]."""
    pursuit_prob: float = 0.0
    """probability that a reset draws the randomised pursuit layout instead of the paper's (group scenario only)."""
    pursuit_max_dist: float = 60.0
    """the pursuit layout's largest distance from the enemy to the group's centre [m]."""
    sensing_delay: float = 0.0
    """what our UAVs sense of the enemy and of each other is the world this long ago [s]: a whole number of steps of
    dt, at most max_sensing_delay of them (0: the paper's, no delay)."""
    position_noise: float = 0.0
    """sigma of the zero-mean Gaussian noise on every position a UAV senses of the enemy and of its mates [m]."""
    velocity_noise: float = 0.0
    """sigma of the same on every velocity it senses [m/s]."""
    message_loss: float = 0.0
    """the probability, each step, that a mate's message does not arrive (the UAV keeps the last one received)."""

    @property
    def max_speed(self):
        """v_max = a_max / lambda (eq 6)."""
        return self.max_accel / self.drag

    @property
    def enemy_max_speed(self):
        """v_max^enemy = a_max^enemy / lambda (eq 9)."""
        return self.enemy_max_accel / self.drag


def field_docs(cls: type) -> dict[str, str]:
    """The docstring under each dataclass field, for ``--help`` and error messages."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs: dict[str, str] = {}
    for node, nxt in zip(body, body[1:]):
        if isinstance(node, ast.AnnAssign) and isinstance(nxt, ast.Expr):
            value = getattr(nxt, "value", None)
            if isinstance(value, ast.Constant) and isinstance(value.value, str):
                docs[node.target.id] = value.value  # type: ignore[attr-defined]
    return docs


# field -> (low, high, low inclusive, high inclusive); None = unbounded on that side.
_RANGES: dict[str, tuple[float | None, float | None, bool, bool]] = {
    "drag": (0.0, None, False, True),
    "max_accel": (0.0, None, False, True),
    "enemy_max_accel": (0.0, None, False, True),
    "attack_range": (0.0, None, False, True),
    "detect_range": (0.0, None, False, True),
    "lambda_p": (0.0, None, True, True),
    "lj_constant": (0.0, None, False, True),
    "pd_kp": (0.0, None, True, True),
    "pd_kd": (0.0, None, True, True),
    "field_length": (0.0, None, False, True),
    "field_width": (0.0, None, False, True),
    "uav_line_offset": (0.0, None, True, True),
    "uav_spacing": (0.0, None, True, True),
    "uav_noise": (0.0, None, True, True),
    "enemy_offset": (0.0, None, True, True),
    "enemy_x_noise": (0.0, None, True, True),
    "enemy_y_noise": (0.0, None, True, True),
    "pursuit_prob": (0.0, 1.0, True, True),
    "pursuit_max_dist": (5.0, None, True, True),
    "sensing_delay": (0.0, None, True, True),
    "position_noise": (0.0, None, True, True),
    "velocity_noise": (0.0, None, True, True),
    "message_loss": (0.0, 1.0, True, False),
}
SENSING_FIELDS = ("sensing_delay", "position_noise", "velocity_noise", "message_loss")
"""the EnvParams fields of what our UAVs sense (:mod:`packhunt.sim.sensing`); all 0: the paper's world."""


def _describe(low, high, low_incl, high_incl) -> str:
    parts = []
    if low is not None:
        parts.append(f"{'>=' if low_incl else '>'} {low:g}")
    if high is not None:
        parts.append(f"{'<=' if high_incl else '<'} {high:g}")
    return " and ".join(parts) if parts else "finite"


def _check_range(name: str, value: Any, low, high, low_incl=True, high_incl=True) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    shown = arr.item() if arr.size == 1 else arr.tolist()
    allowed = _describe(low, high, low_incl, high_incl)
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name} = {shown} is not a finite number; allowed: {allowed}")
    bad = np.zeros(arr.shape, bool)
    if low is not None:
        bad |= arr < low if low_incl else arr <= low
    if high is not None:
        bad |= arr > high if high_incl else arr >= high
    if np.any(bad):
        raise ConfigError(f"{name} = {shown} is out of range; allowed: {allowed}")
    return arr


def validate_params(params: EnvParams) -> EnvParams:
    """Check every field on the host (scalars or arrays, for a sweep) and return ``params``."""
    for field in dataclasses.fields(params):
        value = getattr(params, field.name)
        low, high, low_incl, high_incl = _RANGES.get(field.name, (None, None, True, True))
        _check_range(field.name, value, low, high, low_incl, high_incl)
    p = {f.name: np.asarray(getattr(params, f.name), np.float64) for f in dataclasses.fields(params)}
    _check_range("base_x", p["base_x"], 0.0, float(np.min(p["field_length"])))
    _check_range("base_y", p["base_y"], 0.0, float(np.min(p["field_width"])))
    half_line = 1.5 * p["uav_spacing"] + p["uav_noise"]
    if np.any(p["base_y"] - half_line < 0) or np.any(p["base_y"] + half_line > p["field_width"]):
        raise ConfigError(
            f"uav_spacing = {p['uav_spacing'].tolist()} with uav_noise = {p['uav_noise'].tolist()} puts the "
            f"starting line outside the field; allowed: 1.5*uav_spacing + uav_noise <= min(base_y, field_width - base_y)"
        )
    enemy_x_lo = p["field_length"] - p["enemy_offset"] - p["enemy_x_noise"]
    if np.any(enemy_x_lo < 0) or np.any(p["enemy_offset"] - p["enemy_x_noise"] < 0):
        raise ConfigError(
            f"enemy_offset = {p['enemy_offset'].tolist()} with enemy_x_noise = {p['enemy_x_noise'].tolist()} puts "
            "the enemy's start outside the field; allowed: enemy_x_noise <= enemy_offset <= field_length - enemy_x_noise"
        )
    if np.any(p["field_width"] / 2 - p["enemy_y_noise"] < 0):
        raise ConfigError(
            f"enemy_y_noise = {p['enemy_y_noise'].tolist()} is out of range; allowed: <= field_width / 2"
        )
    return params


def check_positive_int(name: str, value) -> int:
    """``value`` as an ``int``; :class:`ConfigError` naming ``name`` unless it is an integer >= 1 (a bool is not)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
        raise ConfigError(f"{name} = {value!r} is out of range; allowed: an integer >= 1")
    return int(value)


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    """Static values of an environment: they set array shapes and the episode's step limit."""

    scenario: str = "group"
    """'group' (one group of 4 in a 100 m x 100 m field) or 'swarm' (groups of 4 in zones of 58.3 m)."""
    groups: int = 1
    """number of groups of 4 UAVs (1 for the group scenario)."""
    action_space: str = "bio"
    """'bio' (the 9 bio-inspired actions) or 'original' (up, down, left, right, void)."""
    dt: float = 0.2
    """integration step and decision period [s]; also T_s of the PD controller."""
    t_max: float = 500.0
    """maximum time of the mission [s] (eq 3)."""
    grouping: bool = True
    """swarm: True = the grouping mechanism of §3.2 (the group whose zone holds the enemy acts on its policy, the
    others are backups under the PD controller); False = every UAV acts on its policy (one policy on the whole
    swarm, the ablation of grouping)."""
    sensing: bool = False
    """True: our UAVs observe and act on what they sense (sensing_delay, position_noise, velocity_noise,
    message_loss; the state holds what each one senses); False: on the world itself, the paper's (those four
    must then be 0). make() turns it on when any of them is given non-zero."""
    max_sensing_delay: int = 0
    """the steps of past worlds the state keeps for sensing_delay (0: none, and no ring in the state)."""

    @property
    def n_uavs(self) -> int:
        return UAVS_PER_GROUP * self.groups

    @property
    def max_steps(self) -> int:
        """Number of steps after which t = step * dt >= t_max."""
        return max(1, math.ceil(self.t_max / self.dt - 1e-9))

    @property
    def n_actions(self) -> int:
        return 9 if self.action_space == "bio" else 5

    def validate(self) -> "EnvConfig":
        if self.scenario not in SCENARIOS:
            raise ConfigError(f"scenario = {self.scenario!r} is not known; allowed: 'group' or 'swarm'")
        if self.action_space not in ACTION_SPACES:
            raise ConfigError(f"action_space = {self.action_space!r} is not known; allowed: 'bio' or 'original'")
        check_positive_int("groups", self.groups)
        if self.scenario == "group" and self.groups != 1:
            raise ConfigError(f"groups = {self.groups} is out of range for the group scenario; allowed: 1")
        if not isinstance(self.grouping, (bool, np.bool_)):
            raise ConfigError(f"grouping = {self.grouping!r} is out of range; allowed: True or False")
        _check_range("dt", self.dt, 0.0, None, False)
        _check_range("t_max", self.t_max, 0.0, None, False)
        if self.dt > self.t_max:
            raise ConfigError(f"dt = {self.dt:g} is out of range; allowed: <= t_max = {self.t_max:g}")
        if self.max_steps > 10_000_000:
            raise ConfigError(f"t_max / dt = {self.max_steps} steps is out of range; allowed: <= 1e7")
        if not isinstance(self.sensing, (bool, np.bool_)):
            raise ConfigError(f"sensing = {self.sensing!r} is out of range; allowed: True or False")
        if isinstance(self.max_sensing_delay, bool) or not isinstance(self.max_sensing_delay, numbers.Integral) \
                or not 0 <= self.max_sensing_delay <= 1000:
            raise ConfigError(f"max_sensing_delay = {self.max_sensing_delay!r} is out of range; allowed: an integer "
                              "from 0 to 1000 [steps]")
        if self.max_sensing_delay and not self.sensing:
            raise ConfigError(f"max_sensing_delay = {self.max_sensing_delay} needs sensing = True")
        return self


def check_sensing(params: EnvParams, config: EnvConfig) -> EnvParams:
    """The sensing fields against the env's static ones: every value >= 0, a loss < 1 (the field ranges), and
    ``sensing_delay`` a whole number of steps of dt, at most ``max_sensing_delay`` of them; without ``sensing`` all
    four 0. :class:`ConfigError` naming the field otherwise, before anything is compiled."""
    for name in SENSING_FIELDS:
        value = np.asarray(getattr(params, name), np.float64)
        if not config.sensing and np.any(value != 0):
            raise ConfigError(f"{name} = {_shown(value)} needs an env that senses: make(..., {name}=...) with the "
                              "value turns it on, or sensing=True")
    steps = np.asarray(params.sensing_delay, np.float64) / config.dt
    if np.any(np.abs(steps - np.round(steps)) > 1e-6):
        raise ConfigError(f"sensing_delay = {_shown(params.sensing_delay)} is out of range; allowed: a whole number "
                          f"of steps of dt = {config.dt:g} s (0, {config.dt:g}, {2 * config.dt:g}, ...)")
    if np.any(np.round(steps) > config.max_sensing_delay):
        raise ConfigError(f"sensing_delay = {_shown(params.sensing_delay)} is out of range; allowed: <= "
                          f"max_sensing_delay x dt = {config.max_sensing_delay} x {config.dt:g} s (the ring the state "
                          "keeps; give max_sensing_delay to make it longer)")
    return params


def _shown(value):
    arr = np.asarray(value, np.float64)
    return f"{arr.item():g}" if arr.size == 1 else str(arr.tolist())


def default_params(scenario: str, groups: int) -> EnvParams:
    """Table 1 defaults with the field of the scenario: 100 x 100 for a group, 58.3 m a zone for a swarm."""
    if scenario == "swarm":
        return EnvParams(field_length=ZONE_LENGTH * groups)
    return EnvParams()


STATIC_FIELDS = ("dt", "t_max", "max_sensing_delay")
SCENARIO_FIELDS = {"swarm": ("field_length",)}
"""EnvParams fields whose value follows the scenario: a swarm's field is ZONE_LENGTH a group."""


def world_for_scenario(overrides: dict[str, Any], scenario: str, warn=None) -> dict[str, Any]:
    """``overrides`` (EnvParams fields by name, e.g. a checkpoint's world) as they apply to ``scenario``: a field
    that follows the scenario (the swarm's field_length) keeps that scenario's default; ``warn(message)`` says so."""
    kept = SCENARIO_FIELDS.get(scenario, ())
    dropped = sorted(set(overrides) & set(kept))
    if dropped and warn is not None:
        warn(f"{', '.join(f'{n} = {overrides[n]:g}' for n in dropped)} does not apply to the {scenario}: "
             f"it keeps the {scenario}'s own {', '.join(dropped)}")
    return {name: value for name, value in overrides.items() if name not in kept}


def param_names() -> list[str]:
    return [f.name for f in dataclasses.fields(EnvParams)]


def apply_overrides(params: EnvParams, config: EnvConfig, overrides: dict[str, Any]) -> tuple[EnvParams, EnvConfig]:
    """Set fields of ``params`` or the static ``dt``/``t_max`` of ``config`` by name."""
    traced, static = {}, {}
    known = param_names()
    for name, value in overrides.items():
        if name in STATIC_FIELDS:
            static[name] = _as_steps(name, value) if name == "max_sensing_delay" else _as_float(name, value)
        elif name in known:
            traced[name] = _as_float(name, value)
        else:
            raise ConfigError(
                f"parameter {name!r} is not known; allowed: {', '.join(sorted(known + list(STATIC_FIELDS)))}"
            )
    return params.replace(**traced), dataclasses.replace(config, **static)


def _as_steps(name: str, value: Any) -> int:
    number = _as_float(name, value)
    if number != round(number):
        raise ConfigError(f"{name} = {value!r} is out of range; allowed: a whole number of steps")
    return int(round(number))


def _as_float(name: str, value: Any) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} = {value!r} is not a number") from None


def batch_axes(params: EnvParams, *names: str) -> EnvParams:
    """``in_axes`` for ``vmap`` over the named fields of ``params`` (0) with the rest shared (None).

    ``jax.vmap(f, in_axes=(None, batch_axes(params, "enemy_max_accel")))(key, params)``.
    """
    unknown = set(names) - set(param_names())
    if unknown:
        raise ConfigError(f"cannot batch over unknown parameters {sorted(unknown)}; allowed: {', '.join(param_names())}")
    return params.replace(**{f: (0 if f in names else None) for f in param_names()})
