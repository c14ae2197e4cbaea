"""The training configuration's groups: PPO, the actor's input, the warm start, the curriculum, the held-out
evaluation and the run, each a frozen dataclass whose fields are ranged by their :class:`packhunt.fields.Rule` and
whose field docstrings are the CLI's ``--help``. :class:`packhunt.train.config.TrainConfig` holds one of each (import
them from there)."""

from __future__ import annotations

import dataclasses
from typing import ClassVar

from packhunt.fields import field, store_checked_fields
from packhunt.params import MODES
from packhunt.train.seeds import SEED_AXES

TEACHERS = ("formation", "formation-tuned", "heuristic", "none")
EVAL_SCENARIOS = ("group", "swarm", "both")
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
        store_checked_fields(self, f"{self.NAME}.")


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
    checkpoint: str | None = field(None, str, off=True)
    """a trained run's checkpoint (a file, or a run folder meaning its best.ckpt) that this run starts from instead
    of fresh networks: seed s takes the actor, the critic and the curriculum level of the checkpoint's seed s, with a
    fresh optimiser and fresh episodes (decision W13; teacher 'none'). Its networks, reward and decision period must
    be this run's. none: fresh networks, the paper's start."""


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
    floor_share: float = field(0.0, float, ge=0, lt=1)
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
    mode: str = field("greedy", str, choices=MODES)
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
