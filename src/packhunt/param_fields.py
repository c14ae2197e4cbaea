"""The fields of the world in plain Python (no jax, no numpy): the traced floats :class:`packhunt.params.EnvParams`
is built from (:class:`EnvParamFields`: their names, defaults, docstrings and :class:`~packhunt.fields.Rule`), the
static :class:`EnvConfig`, and the defaults of each scenario, so that a command line's parser can offer them, and
refuse a mistyped flag, before anything heavy loads.

Each field's own range is its rule, beside it; :func:`packhunt.params.validate_params` and :meth:`EnvConfig.validate`
check every field against it, then the checks that span fields (the base, the starting line and the enemy's start
inside the field; ``dt <= t_max``; ``max_sensing_delay`` needs ``sensing``). Import these names from
:mod:`packhunt.params`, which re-exports them, unless a module must stay light.
"""

from __future__ import annotations

import dataclasses
import math

from packhunt.choices import ACTION_SPACES, SCENARIOS, ConfigError
from packhunt.fields import Rule, check, check_all, field

SQRT2_MINUS_1 = math.sqrt(2.0) - 1.0
PRINTED_LJ_CONSTANT = 2.0 * math.sqrt(2.0) - 1.0
UAVS_PER_GROUP = 4
ZONE_LENGTH = 175.0 / 3.0  # m, one zone of the paper's 175 m field of 3 groups


def number_field(default: float, **bounds):
    """A field of a finite number, or an array of them (a swept EnvParams field), each element within ``bounds``
    (``ge``, ``gt``, ``le``, ``lt``); its messages say the bounds alone (``drag = 0.0 is out of range; allowed: >
    0``)."""
    return field(default, float, array=True, finite=True, terse=True, **bounds)


@dataclasses.dataclass(frozen=True)
class EnvParamFields:
    """The fields of :class:`packhunt.params.EnvParams`, traced parameters of the world. Defaults: Table 1, eq. (48),
    §3.2 and §4.1 of the paper. A plain dataclass; ``EnvParams`` is the same fields as a flax pytree."""

    drag: float = number_field(0.3, gt=0)
    """lambda, linear drag coefficient of every UAV [1/s] (eqs 4, 7)."""
    max_accel: float = number_field(0.3, gt=0)
    """a_max, maximum acceleration of our UAVs [m/s^2] (eq 5); v_max = a_max / lambda."""
    enemy_max_accel: float = number_field(0.45, gt=0)
    """a_max^enemy, maximum acceleration of the enemy [m/s^2] (eq 8); v_max^enemy = a_max^enemy / lambda."""
    attack_range: float = number_field(5.0, gt=0)
    """rho_atk, attack range of our UAVs [m] (eq 1)."""
    detect_range: float = number_field(5.0, gt=0)
    """rho_det, detection range of the enemy [m] (eqs 2, 13)."""
    lambda_p: float = number_field(0.4, ge=0)
    """lead coefficient of attack/retreat's predicted enemy position [s/m] (eq 29)."""
    weight_suc: float = number_field(10.0)
    """omega_s, weight of score_suc (eq 48)."""
    weight_dis: float = number_field(2.0)
    """omega_d, weight of score_dis (eq 48)."""
    weight_encircle: float = number_field(3.0)
    """omega_e, weight of score_encircle (eq 48)."""
    weight_base: float = number_field(3.0)
    """omega_b, weight of score_base (eq 48)."""
    weight_time: float = number_field(1.0)
    """omega_t, weight of score_time (eq 48)."""
    timeout_score: float = number_field(-1.0)
    """score_suc paid on a timeout (eq 3: the mission failed)."""
    lj_constant: float = number_field(SQRT2_MINUS_1, gt=0)
    """c of the LJ function of eqs 42/46; sqrt(2)-1 makes LJ C1 at x = rho, the paper prints 2*sqrt(2)-1."""
    pd_kp: float = number_field(2.5, ge=0)
    """k_p of the backup groups' PD controller [1/s^2] (eq 20)."""
    pd_kd: float = number_field(2.2, ge=0)
    """k_d of the backup groups' PD controller [1/s] (eq 20)."""
    field_length: float = number_field(100.0, gt=0)
    """length of the field along x [m]; the swarm's zones split it into equal parts."""
    field_width: float = number_field(100.0, gt=0)
    """width of the field along y [m]."""
    base_x: float = number_field(10.0)  # inside the field: a check across fields, params.check_layout_fits
    """x of our base [m]."""
    base_y: float = number_field(50.0)  # the same
    """y of our base [m]."""
    uav_line_offset: float = number_field(20.0, ge=0)
    """distance of each group's starting line from its zone's base-side edge [m]."""
    uav_spacing: float = number_field(10.0, ge=0)
    """spacing of the four UAVs along their starting line, centred on base_y [m]."""
    uav_noise: float = number_field(2.0, ge=0)
    """half-width of the uniform noise on each starting UAV coordinate [m]."""
    enemy_offset: float = number_field(10.0, ge=0)
    """distance of the enemy's mean start from the field's far edge [m]."""
    enemy_x_noise: float = number_field(5.0, ge=0)
    """half-width of the uniform noise on the enemy's starting x [m]."""
    enemy_y_noise: float = number_field(20.0, ge=0)
    """half-width of the uniform noise on the enemy's starting y [m]."""
    pursuit_prob: float = number_field(0.0, ge=0, le=1)
    """probability that a reset draws the randomised pursuit layout instead of the paper's (group scenario only)."""
    pursuit_max_dist: float = number_field(60.0, ge=5)
    """the pursuit layout's largest distance from the enemy to the group's centre [m]."""
    sensing_delay: float = number_field(0.0, ge=0)
    """what our UAVs sense of the enemy and of each other is the world this long ago [s]: a whole number of steps of
    dt, at most max_sensing_delay of them (0: the paper's, no delay)."""
    position_noise: float = number_field(0.0, ge=0)
    """sigma of the zero-mean Gaussian noise on every position a UAV senses of the enemy and of its mates [m]."""
    velocity_noise: float = number_field(0.0, ge=0)
    """sigma of the same on every velocity it senses [m/s]."""
    message_loss: float = number_field(0.0, ge=0, lt=1)
    """the probability, each step, that a mate's message does not arrive (the UAV keeps the last one received)."""
    position_filter: float = number_field(0.0, ge=0)
    """tau_p, the time constant of each UAV's estimate of the positions it senses [s]: every step the estimate moves
    ahead at the estimated velocity, then a share dt / (tau_p + dt) of the way to the new reading (0: none, the
    latest reading). Our side's estimator, not the world's: it turns sensing on, and plays in the paper's world too."""
    velocity_filter: float = number_field(0.0, ge=0)
    """tau_v, the same for the velocities it senses [s]: a share dt / (tau_v + dt) of the way to each new reading."""


SENSING_FIELDS = ("sensing_delay", "position_noise", "velocity_noise", "message_loss")
"""the EnvParams fields of what our UAVs sense (:mod:`packhunt.sim.sensing`); all 0: the paper's world."""
COMBINED = {"sensing_delay": 0.6, "position_noise": 2.0, "velocity_noise": 0.2, "message_loss": 0.3}
"""issue 35's combined setting, the four at once: the robustness report's and its targets'."""
FILTER_FIELDS = ("position_filter", "velocity_filter")
"""the EnvParams fields of our UAVs' estimator of what they sense (:func:`packhunt.sim.sensing.estimate`); 0: none."""
SENSING_SWITCHES = SENSING_FIELDS + FILTER_FIELDS
"""the EnvParams fields that need an env that senses (``EnvConfig.sensing``): the four and the estimator's."""
RANGED_FIELDS = SENSING_FIELDS
"""the EnvParams fields ``--param NAME=LOW:HIGH`` may give as a range, drawn anew each episode
(``EnvConfig.sensing_ranges``; the enemy's a_max has its own spread in training)."""
POSITIVE_INT = Rule(int, ge=1)
"""an integer >= 1 (a bool is not one): a count such as ``groups``, ``obs_stack``, ``decision_period``."""


def check_positive_int(name: str, value) -> int:
    """``value`` as an ``int``; :class:`ConfigError` naming ``name`` unless it is an integer >= 1 (a bool is not)."""
    return check(POSITIVE_INT, name, value)


def param_names() -> list[str]:
    """The names of the EnvParams fields, in order."""
    return [f.name for f in dataclasses.fields(EnvParamFields)]


def scenario_defaults(scenario: str, groups: int) -> dict[str, float]:
    """The EnvParams fields whose default follows the scenario: a swarm's field is :data:`ZONE_LENGTH` a group (the
    group's is Table 1's 100 x 100)."""
    return {"field_length": ZONE_LENGTH * groups} if scenario == "swarm" else {}


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    """Static values of an environment: they set array shapes and the episode's step limit."""

    scenario: str = field("group", str, choices=SCENARIOS)
    """'group' (one group of 4 in a 100 m x 100 m field) or 'swarm' (groups of 4 in zones of 58.3 m)."""
    groups: int = field(1, int, ge=1)
    """number of groups of 4 UAVs (1 for the group scenario)."""
    action_space: str = field("bio", str, choices=ACTION_SPACES)
    """'bio' (the 9 bio-inspired actions) or 'original' (up, down, left, right, void)."""
    dt: float = number_field(0.2, gt=0)  # and <= t_max: a check across fields
    """integration step and decision period [s]; also T_s of the PD controller."""
    t_max: float = number_field(500.0, gt=0)
    """maximum time of the mission [s] (eq 3)."""
    grouping: bool = field(True, bool, allowed="True or False")
    """swarm: True = the grouping mechanism of §3.2 (the group whose zone holds the enemy acts on its policy, the
    others are backups under the PD controller); False = every UAV acts on its policy (one policy on the whole
    swarm, the ablation of grouping)."""
    sensing: bool = field(False, bool, allowed="True or False")
    """True: our UAVs observe and act on what they sense (sensing_delay, position_noise, velocity_noise,
    message_loss; the state holds what each one senses); False: on the world itself, the paper's (those four
    must then be 0). make() turns it on when any of them is given non-zero."""
    max_sensing_delay: int = field(0, int, ge=0, le=1000, allowed="an integer from 0 to 1000 [steps]")
    """the steps of past worlds the state keeps for sensing_delay (0: none, and no ring in the state)."""
    sensing_ranges: tuple = field((), None, check=lambda v: isinstance(v, tuple),
                                  allowed="a tuple of (name, low, high), one a ranged sensing field")
    """the sensing fields each episode draws anew at its reset, uniformly from [low, high] (sensing_delay as a whole
    number of steps of dt in the range): ((name, low, high), ...) sorted by name, from ``--param NAME=LOW:HIGH``;
    () = none, every episode at the params' values."""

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
        """``self``, every field checked against its rule, then the checks across fields
        (:meth:`check_across_fields`); :class:`ConfigError` naming the field, its value and what is allowed."""
        check_all(self)
        self.check_across_fields()
        return self

    def check_across_fields(self) -> None:
        """The checks that span fields: one group in the group scenario, ``dt <= t_max``, at most 1e7 steps, and a
        ring of past worlds only in an env that senses."""
        if self.scenario == "group" and self.groups != 1:
            raise ConfigError(f"groups = {self.groups} is out of range for the group scenario; allowed: 1")
        if self.dt > self.t_max:
            raise ConfigError(f"dt = {self.dt:g} is out of range; allowed: <= t_max = {self.t_max:g}")
        if self.max_steps > 10_000_000:
            raise ConfigError(f"t_max / dt = {self.max_steps} steps is out of range; allowed: <= 1e7")
        if self.max_sensing_delay and not self.sensing:
            raise ConfigError(f"max_sensing_delay = {self.max_sensing_delay} needs sensing = True")
        if self.sensing_ranges and not self.sensing:
            raise ConfigError(f"{self.sensing_ranges[0][0]} = {self.sensing_ranges[0][1]:g}:"
                              f"{self.sensing_ranges[0][2]:g} (a range) needs sensing = True")


STATIC_FIELDS = ("dt", "t_max", "max_sensing_delay")
"""the EnvConfig fields ``--param`` sets by name beside the EnvParams ones."""
