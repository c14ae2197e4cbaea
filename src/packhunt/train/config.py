"""Training configuration: a frozen :class:`TrainConfig` of frozen groups (PPO, the actor's input, the warm start,
the curriculum, the held-out evaluation, the run, and the world's overrides), whose field docstrings are the CLI's
``--help``.

A field is named ``group.name`` (``ppo.lr``, ``curriculum.start``), or ``name`` for the few fields of the task itself
(``action_space``, ``enemy_max_accel``, ...). The flat names of earlier versions (``lr``, ``curriculum_start``) keep
working in ``--param``, in a sweep's ``[train]`` table and in stored checkpoints (:data:`FLAT_NAMES`). "Off" is None
(``none`` in ``--param`` and TOML; an old 0 or ``''`` reads as None). Every field's range is its
:class:`packhunt.fields.Rule`, checked by :func:`packhunt.fields.check_all`; the checks across fields are in
:meth:`TrainConfig.validate`.
"""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar

from packhunt.fields import RULE, FieldError, Rule, coerce_rule, field, field_docs, rules
from packhunt.params import (UAVS_PER_GROUP, ZONE_LENGTH, ConfigError, EnvConfig, apply_overrides, default_params,
                             param_names, validate_params, world_for_scenario)
from packhunt.train.seeds import SEED_AXES

TEACHERS = ("formation", "formation-tuned", "heuristic", "none")
EVAL_SCENARIOS = ("group", "swarm", "both")
EVAL_MODES = ("greedy", "sampled")
CURRICULUM_SCENARIOS = ("group", "both")
ACTOR_INPUTS = ("frames", "motion")
REWARDS = ("dense", "sparse", "potential")
LAYOUTS = ("paper", "mixed")
POSITIVE = dict(ge=1, allowed="an integer >= 1")
COUNT = dict(ge=0, allowed="an integer >= 0")


class Group:
    """A group of training parameters: its fields are ranged by their rules, checked when it is made."""

    NAME: ClassVar[str] = ""

    def __post_init__(self):  # old spellings of off read as None, lists as tuples; every range checked
        for key, (f, rule) in rules(type(self)).items():
            object.__setattr__(self, f.name, _checked(rule, f"{self.NAME}.{key}", getattr(self, f.name)))


def _checked(rule, name: str, value):
    try:
        return coerce_rule(rule, value, name)
    except FieldError as err:
        raise ConfigError(str(err)) from None


@dataclasses.dataclass(frozen=True)
class PPOConfig(Group):
    """PPO's rollout, update and networks."""

    NAME: ClassVar[str] = "ppo"
    num_envs: int = field(512, int, **POSITIVE)
    """parallel environments (groups of 4) in the rollout."""
    rollout_len: int = field(32, int, **POSITIVE)
    """steps (decisions) per environment per update (ML-Agents' time horizon)."""
    num_epochs: int = field(2, int, **POSITIVE)
    """passes over each rollout."""
    num_minibatches: int = field(2, int, **POSITIVE)
    """minibatches per epoch; a divisor of (num_envs + swarm_envs) x rollout_len."""
    lr: float = field(3e-4, float, gt=0)
    """Adam learning rate."""
    anneal_lr: bool = field(True, bool)
    """decay the learning rate linearly to 0 over run.total_steps."""
    gamma: float = field(0.99, float, gt=0, le=1)
    """discount factor (per decision)."""
    gae_lambda: float = field(0.95, float, ge=0, le=1)
    """GAE lambda."""
    clip_eps: float = field(0.2, float, gt=0)
    """PPO clipping epsilon (policy and value)."""
    ent_coef: float = field(0.01, float, ge=0)
    """entropy bonus (ML-Agents' beta)."""
    ent_coef_end: float | None = field(None, float, ge=0, off=True)
    """the entropy bonus once ent_decay_steps decisions are trained: the coefficient moves linearly from ent_coef to
    it, then stays (none: ent_coef throughout, as ML-Agents' constant beta). A policy whose sampled actions are what
    is played keeps less noise at the end (decision T28)."""
    ent_decay_steps: int = field(16_000_000, int, **POSITIVE)
    """decisions (PPO env-steps) over which the entropy bonus moves to ent_coef_end; a fixed count, so that
    extending a run with --resume keeps it bit for bit."""
    vf_coef: float = field(0.5, float, ge=0)
    """weight of the value loss."""
    clip_value: bool = field(True, bool)
    """clip the value loss as the policy loss is clipped (|V - V_old| <= clip_eps, in reward_scale units); false:
    plain squared error, so that the critic can follow returns that move far, e.g. when the curriculum raises a_max."""
    max_grad_norm: float = field(0.5, float, gt=0)
    """gradient-norm clip, the actor's and the critic's apart."""
    reward_scale: float = field(0.1, float, gt=0)
    """factor applied to the eq. (48) reward before learning."""
    hidden: int = field(128, int, **POSITIVE)
    """units per hidden layer, actor and critic."""
    layers: int = field(2, int, **POSITIVE)
    """hidden layers, actor and critic."""
    swarm_envs: int = field(0, int, **COUNT)
    """swarms (of swarm_groups groups in zones, the backups on the PD controller, handovers as the enemy crosses a
    zone edge) rolled out beside the num_envs groups in one batch: their attack group's 4 UAVs act on the shared
    actor and are transitions, the backups are part of the dynamics; a handover ends the old group's 4 transitions
    as truncated (decision T22). Their enemy a_max follows the groups'. 0: the group alone, the paper's training."""
    swarm_groups: int = field(3, int, ge=2, allowed="an integer >= 2")
    """groups of each PPO swarm (swarm_envs)."""


@dataclasses.dataclass(frozen=True)
class ActorConfig(Group):
    """What the actor reads and how often it decides."""

    NAME: ClassVar[str] = "actor"
    obs_stack: int = field(1, int, **POSITIVE)
    """observations of eq. (40) the actor sees, stacked newest first (12 obs_stack inputs; at a reset the first one
    repeated): 1 = eq. (40) alone, the paper's actor. The critic keeps the global state."""
    decision_period: int = field(1, int, **POSITIVE)
    """steps of dt (0.2 s) between the actor's decisions: each action is held for that many steps and the rewards
    between two decisions are summed (ML-Agents' DecisionRequester); ppo.gamma and ppo.rollout_len count decisions.
    1 = a decision every step, as the paper's dynamics are written (decision T19). The policy plays in the same held
    env everywhere it is evaluated."""
    input: str = field("frames", str, choices=ACTOR_INPUTS)
    """how the actor reads its obs_stack frames: 'frames' (each scaled as eq. 40) or 'motion' (frame 0 scaled, each
    older frame j as the rate (frame 0 - frame j) / (j 0.2 s): a fixed linear map of the same input; obs_stack >= 2)."""


@dataclasses.dataclass(frozen=True)
class WarmStartConfig(Group):
    """The scripted teacher: DAgger rounds before PPO, then a pull toward it."""

    NAME: ClassVar[str] = "warm_start"
    teacher: str = field("formation", str, choices=TEACHERS)
    """scripted policy of the warm start and of the pull: 'formation', 'formation-tuned' (its gains for the group's
    faster enemies), 'heuristic' (bio only) or 'none' (from scratch: no cloning, no pull)."""
    rounds: int = field(12, int, **COUNT)
    """DAgger rounds before PPO (0: none); their env-steps come on top of run.total_steps."""
    rollout: int = field(128, int, **POSITIVE)
    """steps per environment rolled out in each DAgger round."""
    steps: int = field(500, int, **POSITIVE)
    """Adam steps of cross-entropy to the teacher per DAgger round."""
    batch: int = field(4096, int, **POSITIVE)
    """UAV samples per cloning minibatch."""
    lr: float = field(1e-3, float, gt=0)
    """learning rate of the cloning."""
    buffer_rounds: int = field(12, int, **POSITIVE)
    """DAgger rounds of labelled samples kept in the replay buffer."""
    beta_rounds: int = field(4, int, **POSITIVE)
    """rounds over which the teacher's share of the rollout's actions falls from 1 to 0."""
    swarm_envs: int = field(0, int, **COUNT)
    """swarms (of swarm_groups groups, in zones, backups on the PD controller) rolled out beside the ppo.num_envs
    groups in each DAgger round: their attack group's states, driven by the actor or the teacher like the group's,
    join the replay with the teacher's labels (0: the group's states alone). PPO stays on the group."""
    swarm_groups: int = field(3, int, ge=2, allowed="an integer >= 2")
    """groups of each DAgger swarm (swarm_envs)."""
    swarm_teacher: str | None = field(None, str, choices=TEACHERS[:-1], off=True)
    """the scripted policy that labels the DAgger swarms' states (none: the teacher; e.g. 'formation' where the
    group's teacher is 'formation-tuned')."""
    warmup_chunks: int = field(2, int, **COUNT)
    """PPO chunks with the policy gradient off after the warm start: the critic learns the cloned policy's values
    while the cross-entropy to the teacher keeps training the actor on its own states."""
    pull_coef: float = field(0.05, float, ge=0)
    """weight of the cross-entropy to the teacher's action once PPO runs (0: no pull after the warm start)."""


@dataclasses.dataclass(frozen=True)
class CurriculumConfig(Group):
    """A curriculum on the enemy's a_max (decision T17), and what it switches at its levels."""

    NAME: ClassVar[str] = "curriculum"
    start: float | None = field(None, float, gt=0, off=True)
    """the enemy's a_max training starts at [m/s^2]; it rises by step toward enemy_max_accel each time the policy
    passes threshold (none: no curriculum)."""
    step: float = field(0.05, float, gt=0)
    """the rise of the enemy's a_max at each advance [m/s^2]."""
    threshold: float = field(0.8, float, gt=0, le=1)
    """the success rate at the current a_max that advances: the sampled policy on `episodes` fresh group episodes
    after each chunk, each run to its end (so neither the episodes that end first nor a greedy argmax can pass it)."""
    swarm_threshold: float | None = field(None, float, gt=0, le=1, off=True)
    """with scenario 'both': the success rate the swarm's check must reach (none: threshold). The paper's swarm of
    12 wins less than its group of 4 asks at the same a_max only above 0.8, ours from scratch wins less from 0.7."""
    episodes: int = field(256, int, **POSITIVE)
    """the fresh episodes of each check."""
    scenario: str = field("group", str, choices=CURRICULUM_SCENARIOS)
    """where the check plays: 'group' (the paper's group of 4) or 'both' (also `episodes` swarms of
    ppo.swarm_groups groups, the policy playing the attack group; both must pass threshold)."""
    spread_from: float | None = field(None, float, gt=0, off=True)
    """the level from which enemy_max_accel_spread applies (every env at the level below it); none: from the start.
    E.g. spread (0.15, 0) from 0.6: the climb trains at each level, the top at [0.45, 0.6]."""
    floor_share: float = field(0.0, float, ge=0, check=lambda v: v < 1, allowed="a number >= 0 and < 1")
    """the share of the envs (groups and swarms alike) whose enemy a_max spreads evenly over [floor, level] once the
    spread applies (curriculum.spread_from), so that the enemies the climb has left behind are still played; the
    rest spread as enemy_max_accel_spread says. 0: none (decision T29)."""
    floor: float = field(0.45, float, gt=0)
    """the lowest enemy a_max of floor_share [m/s^2]: the paper's slowest enemy of Tables 4 and 5."""
    potential_from: float | None = field(None, float, gt=0, off=True)
    """with reward 'potential': the level from which the potential form pays; below it eq. (48) pays as printed,
    whose dense terms teach the first approach (decision T18). none: the potential form always."""


@dataclasses.dataclass(frozen=True)
class EvalConfig(Group):
    """The held-out evaluation that keeps the best policy as best.ckpt."""

    NAME: ClassVar[str] = "evaluation"
    every: int | None = field(1, int, ge=1, off=True, allowed="an integer >= 1")
    """chunks between evaluations on held-out episodes; the best policy is kept as best.ckpt (none: never)."""
    episodes: int = field(256, int, **POSITIVE)
    """held-out episodes of each evaluation."""
    mode: str = field("greedy", str, choices=EVAL_MODES)
    """its actions: 'greedy' (argmax) or 'sampled' (drawn from the policy, as ML-Agents plays a policy unless
    DeterministicInference is set; decision T23). With 'sampled' the greedy policy plays the same episodes too,
    logged beside it (eval_greedy)."""
    greedy: bool = field(True, bool)
    """with mode 'sampled': the greedy policy also plays the same episodes, logged beside it (eval_greedy); false
    halves the evaluation's cost."""
    scenario: str = field("group", str, choices=EVAL_SCENARIOS)
    """'group' (the paper's group of 4), 'swarm' (`groups` groups, the policy playing the attack group) or 'both'
    (scored by the mean of the two)."""
    groups: int = field(3, int, **POSITIVE)
    """groups of the swarm of the evaluation (scenario 'swarm' or 'both')."""
    enemy_max_accels: tuple | None = field(None, float, many=True, gt=0, off=True)
    """the enemy a_max of the evaluation [m/s^2], scored by their mean success, e.g. 0.45,0.75,0.9 (none:
    enemy_max_accel)."""


@dataclasses.dataclass(frozen=True)
class RunConfig(Group):
    """Seeds, length, chunks and checkpoints of a run."""

    NAME: ClassVar[str] = "run"
    seed: int = field(0, int, **COUNT)
    """PRNG seed of the networks, the episodes and the sampling."""
    num_seeds: int = field(1, int, **POSITIVE)
    """independent runs trained at once in one program (seed, seed+1, ...), by seed_axis."""
    seed_axis: str = field("vmap", str, choices=SEED_AXES)
    """how a chunk runs its seeds: 'vmap' (batched; on a 2-core CPU about one seed's total rate,
    docs/performance.md) or 'map' (one after another inside the program: seed s is bit for bit the one-seed 'map'
    run of seed s). One vmapped seed keeps autodiff's gradient; the others write it out (decision T20)."""
    total_steps: int = field(2_000_000, int, **POSITIVE)
    """PPO env-steps to train for (each moves all 4 UAVs of one env; with actor.decision_period k, one decision of
    k steps of dt), rounded up to whole chunks; the warm start's rounds x envs x rollout come on top."""
    updates_per_chunk: int = field(10, int, **POSITIVE)
    """updates per jitted chunk; logging, checkpoints and the progress bar run between chunks."""
    checkpoint_every: int = field(5, int, **POSITIVE)
    """chunks between periodic checkpoints (a final one is always written)."""
    anneal_restart: bool = field(False, bool)
    """with ppo.anneal_lr, when --resume extends a run to a larger total_steps: anneal the rest of the run linearly
    from the current rate to 0 (then not bit-identical to a run given that total from the start). A resume-time
    option, not compared against the checkpoint's config."""


GROUPS: dict[str, type] = {cls.NAME: cls for cls in (PPOConfig, ActorConfig, WarmStartConfig, CurriculumConfig,
                                                     EvalConfig, RunConfig)}
"""the config's groups by name (the world, ``env``, is a table of EnvParams overrides, not a group)."""


def _group(cls):
    return dataclasses.field(default_factory=cls)


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """MAPPO's configuration. Presets: ``fast`` (2-core CPU), ``flagship`` (the stacked policy of Tables 4 and 5),
    ``scratch`` (learned without a teacher) and ``paper`` (Table 2 in ML-Agents' terms)."""

    preset: str = "fast"
    """the preset these values started from ('fast', 'flagship', 'scratch' or 'paper')."""
    action_space: str = field("bio", str, choices=("bio", "original"))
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
    env: tuple = ()
    """the world's EnvParams overrides, ((name, value), ...), applied to every env the trainer builds (rollout,
    held-out evaluation, curriculum check, DAgger and PPO swarms; a swarm keeps its own field_length): on the
    command line ``--param env.NAME=VALUE`` (or ``NAME`` alone where no training parameter has it), in Python
    ``env={"attack_range": 8.0}``, in a sweep an ``[env]`` table. Stored in the checkpoint, and eval, export and
    the wrappers that load it play in that world. () = the paper's world. The enemy's a_max is enemy_max_accel."""

    def __post_init__(self):
        for key, (f, rule) in rules(TrainConfig).items():
            object.__setattr__(self, f.name, _checked(rule, key, getattr(self, f.name)))
        object.__setattr__(self, "env", world_tuple(self.env))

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
        """The checks across fields (each field's own range is checked when its group is made)."""
        if self.preset not in PRESETS:
            raise ConfigError(f"preset = {self.preset!r} is out of range; allowed: {' or '.join(PRESETS)}")
        for check in (_check_task, _check_ppo, _check_warm_start, _check_evaluation, _check_curriculum, _check_world):
            check(self)
        return self


def need(config: TrainConfig, ok: bool, name: str, allowed: str) -> None:
    """:class:`ConfigError` ``NAME = VALUE is out of range; allowed: ALLOWED`` unless ``ok`` (``name`` dotted)."""
    if not ok:
        value = config
        for part in name.split("."):
            value = getattr(value, part)
        raise ConfigError(f"{name} = {value!r} is out of range; allowed: {allowed}")


def _check_task(c: TrainConfig) -> None:
    need(c, c.groups == 1 or c.layout == "paper", "groups", "1 with layout 'mixed' (the pursuit layout is for one group)")
    need(c, c.actor.input == "frames" or c.actor.obs_stack >= 2, "actor.input",
         "'frames' with actor.obs_stack = 1 ('motion' needs obs_stack >= 2)")
    spread = c.enemy_max_accel_spread
    need(c, spread is None or c.curriculum.start is not None or spread[0] < c.enemy_max_accel, "enemy_max_accel_spread",
         f"below < enemy_max_accel = {c.enemy_max_accel:g} (every a_max > 0)")


def _check_ppo(c: TrainConfig) -> None:
    need(c, c.groups == 1 or c.ppo.swarm_envs == 0, "ppo.swarm_envs", "0 with groups > 1 (no zones, no attack group)")
    need(c, c.steps_per_update % c.ppo.num_minibatches == 0, "ppo.num_minibatches",
         f"a divisor of (num_envs + swarm_envs) * rollout_len = {c.steps_per_update}")


def _check_warm_start(c: TrainConfig) -> None:
    need(c, not (c.warm_start.teacher == "heuristic" and c.action_space != "bio"), "warm_start.teacher",
         "'formation', 'formation-tuned' or 'none' for the original action space")
    need(c, c.groups == 1 or c.warm_start.swarm_envs == 0, "warm_start.swarm_envs",
         "0 with groups > 1 (no zones, no attack group)")


def _check_evaluation(c: TrainConfig) -> None:
    need(c, c.groups == 1 or c.evaluation.scenario != "both", "evaluation.scenario", "'group' or 'swarm' with groups > 1")


def _check_curriculum(c: TrainConfig) -> None:
    cur = c.curriculum
    need(c, cur.start is None or cur.start < c.enemy_max_accel, "curriculum.start",
         f"none (off) or > 0 and < enemy_max_accel = {c.enemy_max_accel:g}")
    need(c, cur.potential_from is None or (c.reward == "potential" and cur.start is not None), "curriculum.potential_from",
         "none unless reward = 'potential' with a curriculum (curriculum.start set)")
    if cur.start is not None:
        need(c, c.groups == 1, "groups", "1 with a curriculum")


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
            params, _ = apply_overrides(default_params(scenario, groups), EnvConfig(scenario, groups), world)
            validate_params(params)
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


def world_tuple(env) -> tuple:
    """EnvParams overrides (a dict, or pairs) as the config stores them: a sorted tuple of ``(name, float)``."""
    pairs = env.items() if isinstance(env, dict) else env
    try:
        out = {str(name): float(value) for name, value in pairs}
    except (TypeError, ValueError):
        raise ConfigError(f"env = {env!r} is malformed; allowed: a table of EnvParams field names to numbers") from None
    return tuple(sorted(out.items()))


# Presets as dotted names over the defaults (the fast preset).
PRESETS: dict[str, dict[str, Any]] = {
    "fast": {},
    # The flagship policy (checkpoints/bio, checkpoints/original): two stacked frames read as motion, a larger actor,
    # DAgger on the group's and the swarm's attack-group states with the enemy's a_max spread over [0.45, 1.0], the
    # best policy chosen on both scenarios at 0.45 / 0.75 / 0.9; then one PPO chunk on the group (decision T14).
    "flagship": {
        "actor.obs_stack": 2, "actor.input": "motion", "ppo.hidden": 256, "ppo.layers": 3, "ppo.num_envs": 256,
        "warm_start.swarm_envs": 256, "enemy_max_accel_spread": (0.0, 0.55), "warm_start.rounds": 12,
        "warm_start.steps": 4000, "warm_start.buffer_rounds": 10, "warm_start.beta_rounds": 3,
        "warm_start.warmup_chunks": 0, "evaluation.scenario": "both", "evaluation.enemy_max_accels": (0.45, 0.75, 0.9),
        "evaluation.every": 1, "run.total_steps": 81_920,
    },
    # Learning from scratch (decisions T18, T19, T22-T25): no teacher; a decision every 5 steps (1 s); a curriculum
    # on the enemy's a_max from 0.15 (our UAVs then twice as fast) up to 1.0, raised by 0.05 each time the sampled
    # policy wins 80% of fresh episodes at its level in the group and in the swarm of 12, from 0.6 on played over
    # [level - 0.15, level]; 128 swarms of 3 groups beside the 512 groups in PPO's rollout; eq. (48)'s potential
    # form (decision T24); a stronger PPO update than fast's (4 epochs x 8 minibatches, no value clipping, constant
    # learning rate); 16M decisions; best.ckpt chosen on the sampled held-out episodes of the group and the swarm.
    "scratch": {
        "warm_start.teacher": "none", "reward": "potential", "actor.decision_period": 5, "curriculum.start": 0.15,
        "enemy_max_accel": 1.0, "enemy_max_accel_spread": (0.15, 0.0), "curriculum.spread_from": 0.6,
        "curriculum.scenario": "both", "ppo.swarm_envs": 128, "evaluation.mode": "sampled",
        "evaluation.scenario": "both", "evaluation.enemy_max_accels": (0.45, 0.75), "ppo.num_epochs": 4,
        "ppo.num_minibatches": 8, "ppo.clip_value": False, "ppo.anneal_lr": False, "run.total_steps": 16_000_000,
    },
    # Table 2 read in Unity ML-Agents' terms: buffer 10240 agent samples = 40 envs x 64 steps x 4 UAVs, minibatch
    # 1024 -> 10 minibatches; ML-Agents' PPO defaults for the rest.
    "paper": {
        "ppo.num_envs": 40, "ppo.rollout_len": 64, "ppo.num_epochs": 3, "ppo.num_minibatches": 10, "ppo.lr": 5e-5,
        "ppo.anneal_lr": True, "ppo.gamma": 0.99, "ppo.gae_lambda": 0.95, "ppo.clip_eps": 0.2, "ppo.ent_coef": 5e-3,
        "ppo.hidden": 512, "ppo.layers": 2, "ppo.reward_scale": 1.0,
    },
}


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
def coerce(name: str, value: Any, text: bool = True, label: str | None = None) -> Any:
    """A training parameter's value in its field's type: a ``--param NAME=VALUE`` string parsed (``text``), or a
    typed value, a sweep's ``[train]`` table's, checked (``text=False``). ``label`` names the value in messages
    (default: the name as given)."""
    known = dotted_names()
    dotted = current_name(name)
    if name in SPREAD_NAMES or name in REMOVED:
        rule = Rule(float, ge=0)
    elif dotted in known:
        rule = known[dotted][1].metadata[RULE]
    else:
        raise ConfigError(f"training parameter {name!r} is not known; allowed: {', '.join(known)}")
    try:
        return coerce_rule(rule, value, label or name, text=text)
    except FieldError as err:
        raise ConfigError(str(err)) from None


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
            out[name] = coerce(name, value, text=text)
    for name, value in world.items():
        try:
            world[name] = float(value)
        except (TypeError, ValueError):
            raise ConfigError(f"env.{name} = {value!r} is not a number") from None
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
