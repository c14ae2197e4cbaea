"""Training configuration: a frozen :class:`TrainConfig` of frozen groups (PPO, the actor's input, the warm start,
the curriculum, the held-out evaluation, the run, and the world's overrides), whose field docstrings are the CLI's
``--help``; the presets it starts from; the names a parameter is given by, and how ``--param`` and stored configs
are read. The groups' dataclasses live in :mod:`packhunt.train.groups` and the presets in
:mod:`packhunt.train.presets`; import them from here.

A field is named ``group.name`` (``ppo.lr``, ``curriculum.start``), or ``name`` for the few fields of the task itself
(``action_space``, ``enemy_max_accel``, ...). The flat names of earlier versions (``lr``, ``curriculum_start``) keep
working in ``--param``, in a sweep's ``[train]`` table and in stored checkpoints (:data:`FLAT_NAMES`). "Off" is None
(``none`` in ``--param`` and TOML; an old 0 or ``''`` reads as None). Every field's range is its
:class:`packhunt.fields.Rule`, checked when its group (or the config) is made; the checks across fields are
:meth:`TrainConfig.validate`.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from packhunt.fields import RULE, Rule, coerce_rule, field, field_docs, store_checked_fields
from packhunt.params import (ACTION_SPACES, UAVS_PER_GROUP, ZONE_LENGTH, ConfigError, EnvConfig,
                             apply_overrides, check_ranges, default_params, param_names, validate_params, world_value,
                             world_for_scenario)
from packhunt.train.groups import (ACTOR_INPUTS, COUNT, CURRICULUM_SCENARIOS, EVAL_SCENARIOS, GROUPS,  # noqa: F401
                                   LAYOUTS, POSITIVE, REWARDS, TEACHERS, ActorConfig, CurriculumConfig, EvalConfig,
                                   Group, PPOConfig, RunConfig, WarmStartConfig)
from packhunt.train.presets import PRESETS


def world_tuple(env) -> tuple:
    """EnvParams overrides (a dict, or pairs) as the config stores them: a sorted tuple of ``(name, float)``, a
    sensing field's per-episode range ``(name, (low, high))`` (``--param NAME=LOW:HIGH``, a checkpoint's list)."""
    pairs = env.items() if isinstance(env, dict) else env
    try:
        pairs = [(str(name), value) for name, value in pairs]
    except (TypeError, ValueError):
        raise ConfigError(f"env = {env!r} is malformed; allowed: a table of EnvParams field names to numbers") from None
    return tuple(sorted((name, world_value(name, value, f"env.{name}")) for name, value in pairs))


def _group(cls):
    return dataclasses.field(default_factory=cls)


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """MAPPO's configuration. Presets: ``fast`` (2-core CPU), ``flagship`` (the stacked policy of Tables 4 and 5),
    ``scratch`` (learned without a teacher) and ``paper`` (Table 2 in ML-Agents' terms)."""

    preset: str = field("fast", str, choices=tuple(PRESETS))
    """the preset these values started from ('fast', 'flagship', 'scratch', 'paper' or 'robust')."""
    action_space: str = field("bio", str, choices=ACTION_SPACES)
    """'bio' (9 bio-inspired actions) or 'original' (up, down, left, right, void)."""
    enemy_max_accel: float = field(0.45, float, gt=0)
    """the enemy's maximum acceleration a_max^enemy during training [m/s^2] (the curriculum's end with one)."""
    enemy_max_accel_spread: tuple | None = field(None, float, many=True, size=2, ge=0, off=True,
                                                 allowed="two numbers >= 0, below,above")
    """(below, above) [m/s^2]: the envs' enemy a_max spread evenly over [a - below, a + above], a the training
    a_max (the curriculum's level with one, and then not below curriculum.start; see curriculum.spread_from), so
    that easier or harder enemies are played too (domain randomisation); the held-out evaluation stays at
    evaluation.enemy_max_accels. none: every env at a."""
    layout: str = field("paper", str, choices=LAYOUTS)
    """training episodes' start: 'paper' (the paper's group layout) or 'mixed' (half of them the randomised pursuit
    layout, in the 3-group swarm's 175 m field: the base up to 160 m away, the enemy close and moving, the group
    moving)."""
    reward: str = field("dense", str, choices=REWARDS)
    """'dense' (eq. 48: success, distance, encirclement, base and time terms), 'sparse' (the success term alone,
    +-omega_s at the end; the ablation of §3.3.3) or 'potential' (eq. 48's success term, plus its dense terms as a
    potential: gamma Phi(s') - Phi(s), which leaves the sparse reward's optimal policy unchanged; decision T16)."""
    groups: int = field(1, int, **POSITIVE)
    """groups of 4 UAVs trained at once: 1 = the paper's group (the grouping mechanism deploys it on any swarm);
    G > 1 = one MAPPO policy trained directly on the whole swarm of 4G UAVs, every UAV acting (no zones, no
    backups), the critic on the whole swarm's state: the ablation of grouping. Its held-out evaluation is that
    swarm, without grouping."""
    ppo: PPOConfig = _group(PPOConfig)
    actor: ActorConfig = _group(ActorConfig)
    warm_start: WarmStartConfig = _group(WarmStartConfig)
    curriculum: CurriculumConfig = _group(CurriculumConfig)
    evaluation: EvalConfig = _group(EvalConfig)
    run: RunConfig = _group(RunConfig)
    env: tuple = field((), None, convert=world_tuple)
    """the world's EnvParams overrides, ((name, value), ...), applied to every env the trainer builds (rollout,
    held-out evaluation, curriculum check, DAgger and PPO swarms; a swarm keeps its own field_length): on the
    command line ``--param env.NAME=VALUE`` (or ``NAME`` alone where no training parameter has it), in Python
    ``env={"attack_range": 8.0}``, in a sweep an ``[env]`` table. Stored in the checkpoint, and eval, export and
    the wrappers that load it play in that world. () = the paper's world. The enemy's a_max is enemy_max_accel."""

    def __post_init__(self):  # every field's range checked (the groups check their own); env as sorted pairs
        store_checked_fields(self)

    # -- derived facts -------------------------------------------------------------------------
    @property
    def env_overrides(self) -> dict:
        """The world's EnvParams overrides as a dict ({} = the paper's world)."""
        return dict(self.env)

    @property
    def eval_enemy_max_accel_values(self) -> tuple[float, ...]:
        """The enemy a_max of the held-out evaluation."""
        return self.evaluation.enemy_max_accels or (float(self.enemy_max_accel),)

    @property
    def steps_per_update(self) -> int:
        """decisions per update: every group's and every swarm's (its attack group's) in the rollout."""
        return (self.ppo.num_envs + self.ppo.swarm_envs) * self.ppo.rollout_len

    @property
    def num_updates(self) -> int:
        return max(1, self.run.total_steps // self.steps_per_update)

    @property
    def num_chunks(self) -> int:
        return -(-self.num_updates // self.run.updates_per_chunk)

    @property
    def clone_env_steps(self) -> int:
        """env-steps of the warm start (none without a teacher)."""
        return 0 if self.warm_start.teacher == "none" else self.warm_start.rounds * self.clone_envs * self.warm_start.rollout

    @property
    def clone_envs(self) -> int:
        """envs rolled out in each DAgger round: the groups and the swarms."""
        return self.ppo.num_envs + self.warm_start.swarm_envs

    @property
    def warmup(self) -> int:
        """chunks with the policy gradient off: none without a teacher, at most num_chunks."""
        return 0 if self.warm_start.teacher == "none" else min(self.warm_start.warmup_chunks, self.num_chunks)

    @property
    def batch_size(self) -> int:
        """agent samples per update (4 UAVs a group per env step)."""
        return self.steps_per_update * UAVS_PER_GROUP * self.groups

    @property
    def minibatch_size(self) -> int:
        return self.batch_size // self.ppo.num_minibatches

    def validate(self) -> "TrainConfig":
        """The checks across fields (each field's own range is checked when it, or its group, is made)."""
        for check in (_check_task, _check_ppo, _check_warm_start, _check_evaluation, _check_curriculum, _check_world):
            check(self)
        return self


def _out_of_range(config: TrainConfig, name: str, allowed: str) -> ConfigError:
    """The error of a check across fields: ``NAME = VALUE is out of range; allowed: ALLOWED``, the value that of the
    dotted field ``name`` of ``config``."""
    value = config
    for part in name.split("."):
        value = getattr(value, part)
    return ConfigError(f"{name} = {value!r} is out of range; allowed: {allowed}")


def _check_task(c: TrainConfig) -> None:
    if c.groups != 1 and c.layout != "paper":
        raise _out_of_range(c, "groups", "1 with layout 'mixed' (the pursuit layout is for one group)")
    if c.actor.input != "frames" and c.actor.obs_stack < 2:
        raise _out_of_range(c, "actor.input", "'frames' with actor.obs_stack = 1 ('motion' needs obs_stack >= 2)")
    spread = c.enemy_max_accel_spread
    if spread is not None and c.curriculum.start is None and not spread[0] < c.enemy_max_accel:
        raise _out_of_range(c, "enemy_max_accel_spread", f"below < enemy_max_accel = {c.enemy_max_accel:g} (every a_max > 0)")


def _check_ppo(c: TrainConfig) -> None:
    if c.groups != 1 and c.ppo.swarm_envs != 0:
        raise _out_of_range(c, "ppo.swarm_envs", "0 with groups > 1 (no zones, no attack group)")
    if c.steps_per_update % c.ppo.num_minibatches != 0:
        raise _out_of_range(c, "ppo.num_minibatches",
                            f"a divisor of (num_envs + swarm_envs) * rollout_len = {c.steps_per_update}")


def _check_warm_start(c: TrainConfig) -> None:
    if c.warm_start.teacher == "heuristic" and c.action_space != "bio":
        raise _out_of_range(c, "warm_start.teacher", "'formation', 'formation-tuned' or 'none' for the original action space")
    if c.groups != 1 and c.warm_start.swarm_envs != 0:
        raise _out_of_range(c, "warm_start.swarm_envs", "0 with groups > 1 (no zones, no attack group)")
    if c.warm_start.checkpoint is not None and c.warm_start.teacher != "none":
        raise _out_of_range(c, "warm_start.teacher", "'none' with warm_start.checkpoint (a run starts from one or the other)")


def _check_evaluation(c: TrainConfig) -> None:
    if c.groups != 1 and c.evaluation.scenario == "both":
        raise _out_of_range(c, "evaluation.scenario", "'group' or 'swarm' with groups > 1")


def _check_curriculum(c: TrainConfig) -> None:
    cur = c.curriculum
    if cur.start is not None and not cur.start < c.enemy_max_accel:
        raise _out_of_range(c, "curriculum.start", f"none (off) or > 0 and < enemy_max_accel = {c.enemy_max_accel:g}")
    if cur.potential_from is not None and not (c.reward == "potential" and cur.start is not None):
        raise _out_of_range(c, "curriculum.potential_from",
                            "none unless reward = 'potential' with a curriculum (curriculum.start set)")
    if cur.start is not None and c.groups != 1:
        raise _out_of_range(c, "groups", "1 with a curriculum")


def _check_world(c: TrainConfig) -> None:
    """The EnvParams overrides: known fields, none the config derives itself, and values in range (as ``simulate``
    checks them, in the group's and the swarm's world)."""
    derived = derived_env_fields(c)
    for name in c.env_overrides:
        if name == "enemy_max_accel":
            raise ConfigError("env.enemy_max_accel is the training field enemy_max_accel; set that instead "
                              "(--param enemy_max_accel=VALUE or --enemy-accel)")
        if name not in param_names():
            raise ConfigError(f"env.{name} is not an EnvParams field; allowed: {', '.join(param_names())}")
        if name in derived:
            raise ConfigError(f"env.{name} clashes with {derived[name]}, which sets {name}; change one of them")
    for scenario in ("group", "swarm"):
        groups = 1 if scenario == "group" else max(c.evaluation.groups, c.ppo.swarm_groups, c.warm_start.swarm_groups)
        world = world_for_scenario(c.env_overrides, scenario)
        try:
            params, env_config = apply_overrides(default_params(scenario, groups), EnvConfig(scenario, groups), world)
            validate_params(params)
            check_ranges(env_config)  # the ring is made to fit the delay's range
        except ConfigError as err:
            raise ConfigError(f"env.{err}") from None


# The EnvParams fields a training option sets itself: layout 'mixed' sets the pursuit layout's field and share,
# reward 'sparse' zeroes eq. (48)'s dense weights (train/mappo.py builds them from these).
MIXED_LAYOUT = dict(field_length=3 * ZONE_LENGTH, pursuit_prob=0.5)
SPARSE_REWARD = dict(weight_dis=0.0, weight_encircle=0.0, weight_base=0.0, weight_time=0.0)


def derived_env_fields(config: TrainConfig) -> dict[str, str]:
    """``{EnvParams field: the option that sets it}`` for ``config``'s layout and reward."""
    out = {name: f"layout = {config.layout!r}" for name in MIXED_LAYOUT} if config.layout == "mixed" else {}
    if config.reward == "sparse":
        out.update({name: f"reward = {config.reward!r}" for name in SPARSE_REWARD})
    return out



# -- names ---------------------------------------------------------------------------------------
def dotted_names() -> dict[str, tuple[str | None, dataclasses.Field]]:
    """``{dotted name: (group or None, field)}`` of every training parameter but ``preset`` and ``env``."""
    out = {}
    for f in dataclasses.fields(TrainConfig):
        if f.name in GROUPS:
            out.update({f"{f.name}.{g.name}": (f.name, g) for g in dataclasses.fields(GROUPS[f.name])})
        elif f.name not in ("preset", "env"):
            out[f.name] = (None, f)
    return out


# The flat names of earlier versions, read in --param, sweep files and stored checkpoints as the dotted ones.
FLAT_NAMES = {
    **{name: f"ppo.{name}" for name in ("num_envs", "rollout_len", "num_epochs", "num_minibatches", "lr", "anneal_lr",
                                         "gamma", "gae_lambda", "clip_eps", "ent_coef", "vf_coef", "clip_value",
                                         "max_grad_norm", "reward_scale", "hidden", "layers", "swarm_envs", "swarm_groups")},
    "obs_stack": "actor.obs_stack", "decision_period": "actor.decision_period", "actor_input": "actor.input",
    "teacher": "warm_start.teacher", "warmup_chunks": "warm_start.warmup_chunks", "pull_coef": "warm_start.pull_coef",
    **{f"clone_{name}": f"warm_start.{name}" for name in ("rounds", "rollout", "steps", "batch", "lr", "buffer_rounds",
                                                         "beta_rounds", "swarm_envs", "swarm_groups", "swarm_teacher")},
    **{f"curriculum_{name}": f"curriculum.{name}" for name in ("start", "step", "threshold", "episodes", "scenario",
                                                              "spread_from")},
    "potential_from": "curriculum.potential_from",
    **{f"eval_{name}": f"evaluation.{name}" for name in ("every", "episodes", "mode", "scenario", "groups",
                                                        "enemy_max_accels")},
    **{name: f"run.{name}" for name in ("seed", "num_seeds", "seed_axis", "total_steps", "updates_per_chunk",
                                        "checkpoint_every", "anneal_restart")},
    # older still: the names before one name per concept
    "enemy_accel": "enemy_max_accel", "eval_accels": "evaluation.enemy_max_accels",
}
SPREAD_NAMES = ("enemy_max_accel_high", "enemy_accel_max", "curriculum_spread")
"""the earlier two ways to spread the enemy's a_max, each read as one side of enemy_max_accel_spread."""
REMOVED = {"curriculum_replay": 0.0}
"""knobs no longer built, with the value a stored config may hold (it did nothing)."""


def current_name(name: str) -> str:
    """The dotted name a (possibly flat) training-parameter name means."""
    return FLAT_NAMES.get(name, name)


BELOW, ABOVE = "enemy_max_accel_spread[0]", "enemy_max_accel_spread[1]"
"""one side of the spread, as an earlier name sets it (:func:`flat_values`), merged by :func:`resolve_spread`."""


def flat_values(values: dict, where: str = "training parameter") -> dict[str, Any]:
    """``values`` under dotted names: a group's table or dataclass spread out, flat names mapped; a name given twice
    is an error. An earlier spread sets one side of ``enemy_max_accel_spread``: ``curriculum_spread = s`` its below
    (s), ``enemy_max_accel_high = h`` its above (h - a, 0 for h <= a), the other side as it is."""
    out, given = {}, {}
    for name, value in values.items():
        if name in REMOVED:
            if value not in (REMOVED[name], None):
                raise ConfigError(f"{where} {name!r} is no longer built (it was {REMOVED[name]!r} in every preset)")
            continue
        if name == "curriculum_spread":
            items = [(BELOW, float(value or 0.0))]
        elif name in ("enemy_max_accel_high", "enemy_accel_max"):
            items = [(ABOVE, (name, float(value or 0.0)))]  # the top, as given: resolve_spread subtracts a
        else:
            items = _group_items(name, value) if name in GROUPS else [(current_name(name), value)]
        for dotted, v in items:
            if dotted in out:
                raise ConfigError(f"{where} {dotted!r} is given twice (as {given[dotted]!r} and {name!r})")
            out[dotted], given[dotted] = v, name
    return out


def resolve_spread(values: dict[str, Any]) -> dict[str, Any]:
    """Dotted ``values`` with the sides an earlier name set merged into ``enemy_max_accel_spread`` (none where both
    sides are 0)."""
    if BELOW not in values and ABOVE not in values:
        return values
    values = dict(values)
    below, above = values.get("enemy_max_accel_spread") or (0.0, 0.0)
    below = values.pop(BELOW, below)
    if ABOVE in values:
        (name, top), a = values.pop(ABOVE), float(values.get("enemy_max_accel", TrainConfig.enemy_max_accel))
        if 0 < top < a:
            raise ConfigError(f"{name} = {top:g} is out of range; allowed: 0 (off) or >= enemy_max_accel = {a:g}")
        above = top - a if top > a else 0.0
    values["enemy_max_accel_spread"] = None if below == 0 and above == 0 else (below, above)
    return values


def _group_items(name: str, value) -> list[tuple[str, Any]]:
    if dataclasses.is_dataclass(value):
        value = {f.name: getattr(value, f.name) for f in dataclasses.fields(value)}
    if not isinstance(value, dict):
        raise ConfigError(f"{name} = {value!r} is malformed; allowed: a table of its fields")
    return [(f"{name}.{k}", v) for k, v in value.items()]


def build(preset: str, values: dict[str, Any]) -> TrainConfig:
    """The TrainConfig of dotted ``values`` (unknown names refused, naming the allowed ones)."""
    known = dotted_names()
    groups: dict[str, dict] = {g: {} for g in GROUPS}
    top: dict[str, Any] = {}
    for name, value in resolve_spread(values).items():
        if name == "env":
            top["env"] = value
        elif name not in known:
            raise ConfigError(f"training parameter {name!r} is not known; allowed: {', '.join(known)}, env.NAME")
        elif known[name][0] is None:
            top[name] = value
        else:
            groups[known[name][0]][known[name][1].name] = value
    return TrainConfig(preset=preset, **top, **{g: GROUPS[g](**v) for g, v in groups.items()})


def from_dict(values: dict) -> TrainConfig:
    """The TrainConfig of a stored config dict (a checkpoint's header: its groups as tables, or an earlier
    version's flat names), fields added since it was written at their defaults."""
    values = dict(values)
    preset = values.pop("preset", "fast")
    return build(preset, flat_values(values, "stored parameter"))


def make_config(preset: str = "fast", **overrides: Any) -> TrainConfig:
    """The preset's TrainConfig with ``overrides`` (dotted names as ``**{"ppo.lr": 1e-3}``, flat names as
    ``lr=1e-3``, or a group's table as ``ppo={"lr": 1e-3}``), validated. An error about a value given under a flat
    name names it as it was given."""
    if preset not in PRESETS:
        raise ConfigError(f"preset = {preset!r} is not known; allowed: {', '.join(PRESETS)}")
    flat = {current_name(k): k for k in overrides if current_name(k) != k}
    try:
        return build(preset, {**PRESETS[preset], **flat_values(overrides)}).validate()
    except ConfigError as err:
        name = str(err).split(" = ", 1)[0]
        if name not in flat:
            raise
        raise ConfigError(f"{flat[name]}{str(err)[len(name):]} ({flat[name]} is now {name})") from None


def config_table(config: TrainConfig) -> dict[str, Any]:
    """A config as a checkpoint's header stores it: its groups as tables, tuples as lists, the world as a table."""
    out = dataclasses.asdict(config)
    out["env"] = dict(config.env)
    return _plain(out)


def flat_table(config: TrainConfig) -> dict[str, Any]:
    """``{dotted name: value}`` of every training parameter (``env`` as a table): what resumes compare."""
    out = {"preset": config.preset}
    for name, (group, f) in dotted_names().items():
        out[name] = getattr(getattr(config, group) if group else config, f.name)
    out["env"] = dict(config.env)
    return out


def _plain(value):
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    return value


# -- text ----------------------------------------------------------------------------------------
def parameter_rule(name: str) -> Rule:
    """The :class:`~packhunt.fields.Rule` of the training parameter ``name`` as given (dotted, a flat name, or an
    earlier spread's); :class:`ConfigError` if no parameter has that name. Its value is read by
    :func:`packhunt.fields.coerce_rule`."""
    known = dotted_names()
    if name in SPREAD_NAMES or name in REMOVED:
        return Rule(float, ge=0)
    dotted = current_name(name)
    if dotted not in known:
        raise ConfigError(f"training parameter {name!r} is not known; allowed: {', '.join(known)}")
    return known[dotted][1].metadata[RULE]


def training_overrides(values: dict[str, Any], text: bool = True) -> dict[str, Any]:
    """``--param NAME=VALUE`` pairs as :func:`make_config`'s overrides: a training parameter (dotted, or a flat name)
    in its field's type, an EnvParams field (``env.NAME``, or ``NAME`` that is no training parameter) into ``env``.
    ``enemy_max_accel`` is the training field."""
    train_names = set(dotted_names()) | set(FLAT_NAMES) | set(SPREAD_NAMES) | set(REMOVED)
    out, world = {}, {}
    for name, value in values.items():
        if name.startswith("env."):
            world[name[len("env."):]] = value
        elif name in set(param_names()) - train_names:
            world[name] = value
        else:
            out[name] = coerce_rule(parameter_rule(name), value, name, text=text)
    for name, value in world.items():
        world[name] = world_value(name, value, f"env.{name}")
    if world:
        out["env"] = world
    return out


def help_text() -> str:
    """Each training parameter by group, with its default, the presets that set another value, and its docstring."""
    lines = []
    for group, cls in [(None, TrainConfig), *GROUPS.items()]:
        docs = field_docs(cls)
        if group:
            lines += ["", f" {group}: {cls.__doc__.strip()}"]
        for f in dataclasses.fields(cls):
            if f.name in ("preset", "env") or f.name in GROUPS:
                continue
            name = f"{group}.{f.name}" if group else f.name
            default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
            others = "; ".join(f"{preset}: {_shown(values[name])}" for preset, values in PRESETS.items()
                               if name in values and values[name] != default)
            flat = [old for old, new in FLAT_NAMES.items() if new == name and not old.startswith(("enemy_accel", "eval_accels"))]
            also = f"; flat name {flat[0]}" if flat else ""
            lines.append(f"  {name} (default {_shown(default)}{'; ' + others if others else ''}{also}): "
                         f"{docs.get(f.name, '')}")
    return "\n".join(lines)


def _shown(value) -> str:
    if value is None:
        return "none"
    if isinstance(value, tuple):
        return ",".join(f"{v:g}" for v in value)
    return repr(value)
