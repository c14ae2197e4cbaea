"""Training configuration: a frozen dataclass whose field docstrings are the CLI's ``--help``."""

from __future__ import annotations

import dataclasses
from typing import Any

from packhunt.fields import FieldError, kind_of
from packhunt.fields import coerce as coerce_value
from packhunt.params import (UAVS_PER_GROUP, ZONE_LENGTH, ConfigError, EnvConfig, apply_overrides, default_params,
                             field_docs, param_names, validate_params, world_for_scenario)
from packhunt.train.seeds import SEED_AXES


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """MAPPO hyperparameters. Presets: ``fast`` (2-core CPU), ``flagship`` (the stacked policy of Tables 4 and 5) and
    ``paper`` (Table 2 in ML-Agents' terms)."""

    preset: str = "fast"
    """the preset these values started from ('fast', 'flagship', 'scratch' or 'paper')."""
    action_space: str = "bio"
    """'bio' (9 bio-inspired actions) or 'original' (up, down, left, right, void)."""
    enemy_max_accel: float = 0.45
    """enemy's maximum acceleration a_max^enemy during training [m/s^2] (the curriculum's end with one)."""
    enemy_max_accel_high: float = 0.0
    """if above enemy_max_accel: the envs' enemy a_max spread evenly over [enemy_max_accel, enemy_max_accel_high]
    (domain randomisation); the held-out evaluation stays at eval_enemy_max_accels."""
    curriculum_start: float = 0.0
    """a curriculum on the enemy (decision T17): training starts with the enemy's a_max at this value [m/s^2] and
    raises it by curriculum_step toward enemy_max_accel each time the policy passes curriculum_threshold; 0: off."""
    curriculum_step: float = 0.05
    """the curriculum's rise of the enemy's a_max at each advance [m/s^2]."""
    curriculum_threshold: float = 0.8
    """the success rate at the current a_max that advances the curriculum: the sampled policy on curriculum_episodes
    fresh group episodes after each chunk, each run to its end (so neither the episodes that end first nor a greedy
    argmax can pass it)."""
    curriculum_episodes: int = 256
    """the fresh episodes of each curriculum check."""
    curriculum_scenario: str = "group"
    """where the curriculum's check plays: 'group' (the paper's group of 4) or 'both' (also curriculum_episodes
    swarms of swarm_groups groups, the policy playing the attack group; both must pass curriculum_threshold)."""
    potential_from: float = 0.0
    """with reward 'potential' and a curriculum: the level (enemy a_max) from which the potential form pays; below it
    eq. (48) pays as printed, whose dense terms teach the first approach (decision T18). 0: the potential form always."""
    curriculum_spread: float = 0.0
    """with a curriculum: the envs' enemy a_max spread evenly over [level - spread, level] (not below
    curriculum_start), so that easier enemies keep being played; 0: every env at the level."""
    curriculum_spread_from: float = 0.0
    """the level from which curriculum_spread applies (every env at the level below it); 0: from the start. E.g.
    spread 0.15 from 0.6: the climb trains at each level, the top at [0.45, 0.6]."""
    curriculum_replay: float = 0.0
    """with a curriculum: the fraction of the envs whose enemy a_max spreads evenly over every level so far,
    [curriculum_start, level], so that the policy keeps playing the enemies it has passed; 0: none."""
    layout: str = "paper"
    """training episodes' start: 'paper' (the paper's group layout) or 'mixed' (half of them the randomised pursuit
    layout, in the 3-group swarm's 175 m field: the base up to 160 m away, the enemy close and moving, the group
    moving)."""
    reward: str = "dense"
    """'dense' (eq. 48: success, distance, encirclement, base and time terms), 'sparse' (the success term alone,
    +-omega_s at the end; the ablation of §3.3.3) or 'potential' (eq. 48's success term, plus its dense terms as a
    potential: gamma Phi(s') - Phi(s), which leaves the sparse reward's optimal policy unchanged; decision T16)."""
    groups: int = 1
    """groups of 4 UAVs trained at once: 1 = the paper's group (the grouping mechanism deploys it on any swarm);
    G > 1 = one MAPPO policy trained directly on the whole swarm of 4G UAVs, every UAV acting (no zones, no
    backups), the critic on the whole swarm's state: the ablation of grouping. Its held-out evaluation is that
    swarm, without grouping."""
    swarm_envs: int = 0
    """swarms (of swarm_groups groups in zones, the backups on the PD controller, handovers as the enemy crosses a
    zone edge) rolled out by PPO beside the num_envs groups, in one batch: their attack group's 4 UAVs act on the
    shared actor and are transitions, the backups are part of the dynamics; a handover ends the old group's 4
    transitions as truncated (decision T22). Their enemy a_max follows the groups' (curriculum, spread). 0: the
    group alone, the paper's training."""
    swarm_groups: int = 3
    """groups of each PPO swarm (swarm_envs)."""
    eval_scenario: str = "group"
    """held-out evaluation in 'group' (the paper's group of 4), 'swarm' (eval_groups groups, the policy playing
    the attack group) or 'both' (scored by the mean of the two)."""
    eval_groups: int = 3
    """groups of the swarm of the held-out evaluation (eval_scenario 'swarm')."""
    eval_enemy_max_accels: str = ""
    """comma-separated enemy a_max [m/s^2] of the held-out evaluation, scored by their mean success
    ('' = enemy_max_accel)."""
    seed: int = 0
    """PRNG seed of the networks, the episodes and the sampling."""
    num_seeds: int = 1
    """independent runs trained at once in one program (seed, seed+1, ...), by seed_axis."""
    seed_axis: str = "vmap"
    """how a chunk runs its seeds: 'vmap' (batched; on a 2-core CPU about one seed's total rate, docs/performance.md)
    or 'map' (one after another inside the program: seed s is bit for bit the one-seed 'map' run of seed s). One
    vmapped seed keeps autodiff's gradient and the float order of earlier runs; the others write it out (T20)."""
    total_steps: int = 2_000_000
    """PPO env-steps to train for (each moves all 4 UAVs of one env; with decision_period k, one decision of k
    steps of dt), rounded up to whole chunks; the warm start's clone_rounds x clone_envs x clone_rollout come on top."""
    num_envs: int = 512
    """parallel environments in the rollout."""
    rollout_len: int = 32
    """steps per environment per update (ML-Agents' time horizon)."""
    num_epochs: int = 2
    """passes over each rollout."""
    num_minibatches: int = 2
    """minibatches per epoch."""
    lr: float = 3e-4
    """Adam learning rate."""
    anneal_lr: bool = True
    """decay the learning rate linearly to 0 over total_steps."""
    gamma: float = 0.99
    """discount factor."""
    gae_lambda: float = 0.95
    """GAE lambda."""
    clip_eps: float = 0.2
    """PPO clipping epsilon (policy and value)."""
    ent_coef: float = 0.01
    """entropy bonus (ML-Agents' beta)."""
    vf_coef: float = 0.5
    """weight of the value loss."""
    clip_value: bool = True
    """clip the value loss as PPO's policy loss is clipped (|V - V_old| <= clip_eps, in reward_scale units); false:
    plain squared error, so the critic can follow returns that move far, e.g. when the curriculum raises a_max."""
    max_grad_norm: float = 0.5
    """global gradient-norm clip."""
    reward_scale: float = 0.1
    """factor applied to the eq. (48) reward before learning."""
    hidden: int = 128
    """units per hidden layer, actor and critic."""
    layers: int = 2
    """hidden layers, actor and critic."""
    obs_stack: int = 1
    """observations of eq. (40) the actor sees, stacked newest first (12 obs_stack inputs; at a reset the first one
    repeated): 1 = eq. (40) alone, the paper's actor. The critic keeps the global state. A checkpoint written
    before it existed loads as 1."""
    decision_period: int = 1
    """steps of dt (0.2 s) between the actor's decisions: each action is held for that many steps and the rewards
    between two decisions are summed (ML-Agents' DecisionRequester); gamma and rollout_len count decisions.
    1 = a decision every step, as the paper's dynamics are written (decision T19). The policy plays in the same
    held env everywhere it is evaluated."""
    actor_input: str = "frames"
    """how the actor reads its obs_stack frames: 'frames' (each scaled as eq. 40) or 'motion' (frame 0 scaled, each
    older frame j as the rate (frame 0 - frame j) / (j 0.2 s): a fixed linear map of the same input; obs_stack >= 2)."""
    teacher: str = "formation"
    """scripted policy of the warm start and of the pull: 'formation', 'formation-tuned' (its gains for the group's
    faster enemies), 'heuristic' (bio only) or 'none' (from scratch: no cloning, no pull)."""
    clone_rounds: int = 12
    """DAgger rounds of the warm start before PPO (0: none); their env-steps come on top of total_steps."""
    clone_swarm_envs: int = 0
    """swarms (of clone_swarm_groups groups, in zones, backups on the PD controller) rolled out beside the num_envs
    groups in each DAgger round: their attack group's states, driven by the actor or the teacher like the group's,
    join the replay with the teacher's labels (0: the group's states alone). Their enemy a_max spreads like the
    group's. PPO stays on the group."""
    clone_swarm_groups: int = 3
    """groups of each DAgger swarm (clone_swarm_envs)."""
    clone_swarm_teacher: str = ""
    """the scripted policy that labels the DAgger swarms' states ('' = teacher; e.g. 'formation' where the group's
    teacher is 'formation-tuned')."""
    clone_rollout: int = 128
    """steps per environment rolled out in each DAgger round."""
    clone_steps: int = 500
    """Adam steps of cross-entropy to the teacher per DAgger round."""
    clone_batch: int = 4096
    """UAV samples per cloning minibatch."""
    clone_lr: float = 1e-3
    """learning rate of the cloning."""
    clone_buffer_rounds: int = 12
    """DAgger rounds of labelled samples kept in the replay buffer."""
    clone_beta_rounds: int = 4
    """rounds over which the teacher's share of the rollout's actions falls from 1 to 0."""
    warmup_chunks: int = 2
    """PPO chunks with the policy gradient off after the warm start: the critic learns the cloned policy's values
    while the cross-entropy to the teacher keeps training the actor on its own states."""
    pull_coef: float = 0.05
    """weight of the cross-entropy to the teacher's action once PPO runs (0: no pull after the warm start)."""
    eval_every: int = 1
    """chunks between greedy evaluations on held-out episodes; the best policy is kept as best.ckpt (0: never)."""
    eval_episodes: int = 256
    """held-out episodes of each evaluation."""
    eval_mode: str = "greedy"
    """the actions of the held-out evaluation that chooses best.ckpt: 'greedy' (argmax) or 'sampled' (drawn from the
    policy, as ML-Agents plays a policy unless DeterministicInference is set; decision T23). With 'sampled' the
    greedy policy plays the same episodes too, logged beside it (eval_greedy)."""
    updates_per_chunk: int = 10
    """updates per jitted chunk; logging, checkpoints and the progress bar run between chunks."""
    checkpoint_every: int = 5
    """chunks between periodic checkpoints (a final one is always written)."""
    env: tuple = ()
    """the world's EnvParams overrides, ((name, value), ...), applied to every env the trainer builds (rollout,
    held-out evaluation, curriculum check, DAgger and PPO swarms; a swarm keeps its own field_length): on the
    command line ``--param NAME=VALUE`` for any EnvParams field (or ``env.NAME``), in Python ``env={"attack_range":
    8.0}``, in a sweep an ``[env]`` table. Stored in the checkpoint, and eval, export and the wrappers that load it
    play in that world. () = the paper's world. The enemy's a_max is the training field enemy_max_accel."""
    anneal_restart: bool = False
    """with anneal_lr, when --resume extends a run to a larger total_steps: anneal the rest of the run linearly from
    the current rate to 0 (then not bit-identical to a run given that total from the start). A resume-time option,
    not compared against the checkpoint's config."""

    def __post_init__(self):  # env given as a dict or as JSON's list of pairs: one sorted tuple of (name, value)
        object.__setattr__(self, "env", world_tuple(self.env))

    @property
    def env_overrides(self) -> dict:
        """The world's EnvParams overrides as a dict ({} = the paper's world)."""
        return dict(self.env)

    @property
    def eval_enemy_max_accel_values(self) -> tuple[float, ...]:
        """The enemy a_max of the held-out evaluation."""
        if not self.eval_enemy_max_accels.strip():
            return (float(self.enemy_max_accel),)
        return tuple(float(x) for x in self.eval_enemy_max_accels.split(","))

    @property
    def steps_per_update(self) -> int:
        """decisions per update: every group's and every swarm's (its attack group's) in the rollout."""
        return (self.num_envs + self.swarm_envs) * self.rollout_len

    @property
    def num_updates(self) -> int:
        return max(1, self.total_steps // self.steps_per_update)

    @property
    def num_chunks(self) -> int:
        return -(-self.num_updates // self.updates_per_chunk)

    @property
    def clone_env_steps(self) -> int:
        """env-steps of the warm start (none without a teacher)."""
        return 0 if self.teacher == "none" else self.clone_rounds * self.clone_envs * self.clone_rollout

    @property
    def clone_envs(self) -> int:
        """envs rolled out in each DAgger round: the groups and the swarms."""
        return self.num_envs + self.clone_swarm_envs

    @property
    def warmup(self) -> int:
        """chunks with the policy gradient off: none without a teacher, at most num_chunks."""
        return 0 if self.teacher == "none" else min(self.warmup_chunks, self.num_chunks)

    @property
    def batch_size(self) -> int:
        """agent samples per update (4 UAVs a group per env step)."""
        return self.steps_per_update * UAVS_PER_GROUP * self.groups

    @property
    def minibatch_size(self) -> int:
        return self.batch_size // self.num_minibatches

    def validate(self) -> "TrainConfig":
        def need(ok, name, allowed):
            if not ok:
                raise ConfigError(f"{name} = {getattr(self, name)!r} is out of range; allowed: {allowed}")

        need(self.preset in PRESETS, "preset", " or ".join(PRESETS))
        need(self.action_space in ("bio", "original"), "action_space", "'bio' or 'original'")
        need(self.enemy_max_accel > 0, "enemy_max_accel", "> 0")
        need(self.enemy_max_accel_high == 0 or self.enemy_max_accel_high >= self.enemy_max_accel, "enemy_max_accel_high",
             f"0 (off) or >= enemy_max_accel = {self.enemy_max_accel:g}")
        for name in ("num_seeds", "total_steps", "num_envs", "rollout_len", "num_epochs", "num_minibatches",
                     "hidden", "layers", "updates_per_chunk", "checkpoint_every", "groups", "eval_groups", "obs_stack",
                     "decision_period"):
            need(isinstance(getattr(self, name), int) and getattr(self, name) >= 1, name, "an integer >= 1")
        need(self.seed >= 0, "seed", ">= 0")
        need(self.layout in ("paper", "mixed"), "layout", "'paper' or 'mixed'")
        need(self.reward in REWARDS, "reward", " or ".join(repr(r) for r in REWARDS))
        need(self.groups == 1 or self.layout == "paper", "groups", "1 with layout 'mixed' (the pursuit layout is for one group)")
        need(self.eval_scenario in EVAL_SCENARIOS, "eval_scenario", "'group', 'swarm' or 'both'")
        try:
            accels = self.eval_enemy_max_accel_values
        except ValueError:
            accels = (-1.0,)
        need(all(a > 0 for a in accels), "eval_enemy_max_accels", "'' or comma-separated numbers > 0, e.g. 0.45,0.75,0.9")
        need(self.actor_input in ACTOR_INPUTS, "actor_input", "'frames' or 'motion'")
        need(self.seed_axis in SEED_AXES, "seed_axis", "'vmap' or 'map'")
        need(self.actor_input == "frames" or self.obs_stack >= 2, "actor_input", "'frames' with obs_stack = 1 "
             "('motion' needs obs_stack >= 2)")
        need(self.teacher in TEACHERS, "teacher", " or ".join(repr(t) for t in TEACHERS))
        need(not (self.teacher == "heuristic" and self.action_space != "bio"), "teacher",
             "'formation', 'formation-tuned' or 'none' for the original action space")
        need(self.groups == 1 or self.clone_swarm_envs == 0, "clone_swarm_envs", "0 with groups > 1 (no zones, no attack group)")
        need(self.groups == 1 or self.eval_scenario != "both", "eval_scenario", "'group' or 'swarm' with groups > 1")
        need(self.clone_swarm_teacher in ("",) + TEACHERS[:-1], "clone_swarm_teacher",
             "'' (the teacher) or " + " or ".join(repr(t) for t in TEACHERS[:-1]))
        need(isinstance(self.clone_swarm_groups, int) and self.clone_swarm_groups >= 2, "clone_swarm_groups", "an integer >= 2")
        for name in ("clone_rounds", "warmup_chunks", "clone_swarm_envs"):
            need(isinstance(getattr(self, name), int) and getattr(self, name) >= 0, name, "an integer >= 0")
        for name in ("clone_rollout", "clone_steps", "clone_batch", "clone_buffer_rounds", "clone_beta_rounds"):
            need(isinstance(getattr(self, name), int) and getattr(self, name) >= 1, name, "an integer >= 1")
        need(self.clone_lr > 0, "clone_lr", "> 0")
        need(self.pull_coef >= 0, "pull_coef", ">= 0")
        need(self.lr > 0, "lr", "> 0")
        need(0 < self.gamma <= 1, "gamma", "> 0 and <= 1")
        need(0 <= self.gae_lambda <= 1, "gae_lambda", ">= 0 and <= 1")
        need(self.clip_eps > 0, "clip_eps", "> 0")
        need(self.ent_coef >= 0, "ent_coef", ">= 0")
        need(self.vf_coef >= 0, "vf_coef", ">= 0")
        need(self.max_grad_norm > 0, "max_grad_norm", "> 0")
        need(self.reward_scale > 0, "reward_scale", "> 0")
        need(isinstance(self.swarm_envs, int) and self.swarm_envs >= 0, "swarm_envs", "an integer >= 0")
        need(self.groups == 1 or self.swarm_envs == 0, "swarm_envs", "0 with groups > 1 (no zones, no attack group)")
        need(isinstance(self.swarm_groups, int) and self.swarm_groups >= 2, "swarm_groups", "an integer >= 2")
        need(self.steps_per_update % self.num_minibatches == 0, "num_minibatches",
             f"a divisor of (num_envs + swarm_envs) * rollout_len = {self.steps_per_update}")
        self._validate_evaluation(need)
        self._validate_curriculum(need)
        self._validate_world()
        return self

    def _validate_evaluation(self, need) -> None:
        need(isinstance(self.eval_every, int) and self.eval_every >= 0, "eval_every", "an integer >= 0")
        need(isinstance(self.eval_episodes, int) and self.eval_episodes >= 1, "eval_episodes", "an integer >= 1")
        need(self.eval_mode in EVAL_MODES, "eval_mode", "'greedy' or 'sampled'")

    def _validate_world(self) -> None:
        """The EnvParams overrides: known fields, none the config derives itself, and values in range (as
        ``simulate`` checks them, in the group's and the swarm's world)."""
        derived = derived_env_fields(self)
        for name in self.env_overrides:
            if name == "enemy_max_accel":
                raise ConfigError("env.enemy_max_accel is the training field enemy_max_accel; set that instead "
                                  "(--param enemy_max_accel=VALUE or --enemy-accel)")
            if name not in param_names():
                raise ConfigError(f"env.{name} is not an EnvParams field; allowed: {', '.join(param_names())}")
            if name in derived:
                raise ConfigError(f"env.{name} clashes with {derived[name]}, which sets {name}; change one of them")
        for scenario in ("group", "swarm"):
            groups = 1 if scenario == "group" else max(self.eval_groups, self.swarm_groups, self.clone_swarm_groups)
            world = world_for_scenario(self.env_overrides, scenario)
            try:
                params, _ = apply_overrides(default_params(scenario, groups), EnvConfig(scenario, groups), world)
                validate_params(params)
            except ConfigError as err:
                raise ConfigError(f"env.{err}") from None

    def _validate_curriculum(self, need) -> None:
        need(self.potential_from >= 0, "potential_from", ">= 0")
        need(self.potential_from == 0 or (self.reward == "potential" and self.curriculum_start > 0), "potential_from",
             "0 unless reward = 'potential' with a curriculum (curriculum_start > 0)")
        need(self.curriculum_start == 0 or 0 < self.curriculum_start < self.enemy_max_accel, "curriculum_start",
             f"0 (off) or > 0 and < enemy_max_accel = {self.enemy_max_accel:g}")
        if not self.curriculum_start:
            return
        need(self.enemy_max_accel_high == 0, "enemy_max_accel_high", "0 with a curriculum (curriculum_spread spreads it)")
        need(self.groups == 1, "groups", "1 with a curriculum")
        need(self.curriculum_step > 0, "curriculum_step", "> 0")
        need(0 < self.curriculum_threshold <= 1, "curriculum_threshold", "> 0 and <= 1")
        need(isinstance(self.curriculum_episodes, int) and self.curriculum_episodes >= 1, "curriculum_episodes",
             "an integer >= 1")
        need(self.curriculum_spread >= 0, "curriculum_spread", ">= 0")
        need(self.curriculum_spread_from >= 0, "curriculum_spread_from", ">= 0")
        need(0 <= self.curriculum_replay <= 1, "curriculum_replay", ">= 0 and <= 1")
        need(self.curriculum_scenario in CURRICULUM_SCENARIOS, "curriculum_scenario", "'group' or 'both'")


# The EnvParams fields a training option sets itself: layout 'mixed' sets the pursuit layout's field and share,
# reward 'sparse' zeroes eq. (48)'s dense weights (train/mappo.py builds them from these).
MIXED_LAYOUT = dict(field_length=3 * ZONE_LENGTH, pursuit_prob=0.5)
SPARSE_REWARD = dict(weight_dis=0.0, weight_encircle=0.0, weight_base=0.0, weight_time=0.0)


def derived_env_fields(config: "TrainConfig") -> dict[str, str]:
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


TEACHERS = ("formation", "formation-tuned", "heuristic", "none")
EVAL_SCENARIOS = ("group", "swarm", "both")
EVAL_MODES = ("greedy", "sampled")
CURRICULUM_SCENARIOS = ("group", "both")
ACTOR_INPUTS = ("frames", "motion")
REWARDS = ("dense", "sparse", "potential")

PRESETS: dict[str, dict[str, Any]] = {
    "fast": {},
    # Table 2 read in Unity ML-Agents' terms: buffer 10240 agent samples = 40 envs x 64 steps x 4 UAVs,
    # minibatch 1024 -> 10 minibatches; ML-Agents' PPO defaults for the rest.
    # The flagship policy of issue 13 (checkpoints/bio, checkpoints/original): two stacked frames read as motion, a
    # larger actor, DAgger on the group's and the swarm's attack-group states with the enemy's a_max spread over
    # [0.45, 1.0], the best policy chosen on both scenarios at 0.45 / 0.75 / 0.9; then one PPO chunk on the group
    # (decision T14; docs/training.md says why).
    "flagship": dict(
        obs_stack=2, actor_input="motion", hidden=256, layers=3, num_envs=256, clone_swarm_envs=256, enemy_max_accel_high=1.0,
        clone_rounds=12, clone_steps=4000, clone_buffer_rounds=10, clone_beta_rounds=3, warmup_chunks=0,
        eval_scenario="both", eval_enemy_max_accels="0.45,0.75,0.9", eval_every=1, total_steps=81_920,
    ),
    # Learning from scratch (issues 14 and 22, decisions T18, T19, T22-T25): no teacher; a decision every 5 steps (1 s);
    # a curriculum on the enemy's a_max from 0.15 (our UAVs then twice as fast) up to 1.0, raised by 0.05 each time the
    # sampled policy wins 80% of fresh episodes at its level in the group and in the swarm of 12, from 0.6 on played
    # over [level - 0.15, level]; 128 swarms of 3 groups (zones, PD backups, handovers) beside the 512 groups in
    # PPO's rollout; eq. (48)'s potential form, which pays no stand-off (decision T24); a stronger PPO update than
    # fast's (4 epochs x 8 minibatches, no value clipping, constant learning rate); 16M decisions; best.ckpt chosen on
    # the sampled held-out episodes of the group and the swarm at 0.45 and 0.75.
    "scratch": dict(
        teacher="none", reward="potential", decision_period=5, curriculum_start=0.15, enemy_max_accel=1.0,
        curriculum_spread=0.15, curriculum_spread_from=0.6, curriculum_scenario="both", swarm_envs=128, eval_mode="sampled",
        eval_scenario="both", eval_enemy_max_accels="0.45,0.75", num_epochs=4, num_minibatches=8, clip_value=False,
        anneal_lr=False, total_steps=16_000_000,
    ),
    "paper": dict(
        num_envs=40, rollout_len=64, num_epochs=3, num_minibatches=10, lr=5e-5, anneal_lr=True, gamma=0.99,
        gae_lambda=0.95, clip_eps=0.2, ent_coef=5e-3, hidden=512, layers=2, reward_scale=1.0,
    ),
}


# Names a field had before the Python API took one name per concept: stored checkpoint configs,
# --param NAME=VALUE and sweep files still say them, and they mean the new field.
LEGACY_NAMES = {"enemy_accel": "enemy_max_accel", "enemy_accel_max": "enemy_max_accel_high",
                "eval_accels": "eval_enemy_max_accels"}


def current_name(name: str) -> str:
    """The field a (possibly legacy) training-parameter name means."""
    return LEGACY_NAMES.get(name, name)


def renamed(values: dict) -> dict:
    """``values`` with legacy names replaced by the current ones (a name given twice is an error)."""
    out = {}
    for name, value in values.items():
        new = current_name(name)
        if new in out:
            raise ConfigError(f"training parameter {new!r} is given twice (once as {name!r}, its old name)")
        out[new] = value
    return out


def from_dict(values: dict) -> TrainConfig:
    """The TrainConfig of a stored config dict (a checkpoint's header): legacy names mapped, fields added
    since it was written at their defaults."""
    return TrainConfig(**renamed(values))


def make_config(preset: str = "fast", **overrides: Any) -> TrainConfig:
    """The preset's TrainConfig with ``overrides`` (legacy names accepted), validated. An error about a value that
    was given under a legacy name names it as it was given."""
    legacy = {current_name(k): k for k in overrides if current_name(k) != k}
    try:
        return _make_config(preset, renamed(overrides))
    except ConfigError as err:
        field = str(err).split(" = ", 1)[0]
        if field not in legacy:
            raise
        raise ConfigError(f"{legacy[field]}{str(err)[len(field):]} ({legacy[field]} is now {field})") from None


def _make_config(preset: str, overrides: dict[str, Any]) -> TrainConfig:
    if preset not in PRESETS:
        raise ConfigError(f"preset = {preset!r} is not known; allowed: {', '.join(PRESETS)}")
    known = {f.name for f in dataclasses.fields(TrainConfig)}
    unknown = set(overrides) - known
    if unknown:
        raise ConfigError(f"training parameter {sorted(unknown)[0]!r} is not known; allowed: {', '.join(sorted(known))}")
    return TrainConfig(preset=preset, **{**PRESETS[preset], **overrides}).validate()


def coerce(name: str, value: Any, text: bool = True, label: str | None = None) -> Any:
    """A training parameter's value in its field's type (:func:`packhunt.fields.coerce`): a ``--param NAME=VALUE``
    string parsed (``text``), or a typed value, a sweep's ``[train]`` table's, checked (``text=False``).
    ``label`` names the value in messages (default: the parameter's current name)."""
    fields = {f.name: f for f in dataclasses.fields(TrainConfig)}
    name = current_name(name)
    if name not in fields:
        raise ConfigError(f"training parameter {name!r} is not known; allowed: {', '.join(sorted(fields))}")
    try:
        return coerce_value(value, kind_of(fields[name]), label or name, text=text)
    except FieldError as err:
        raise ConfigError(str(err)) from None


def training_overrides(values: dict[str, Any], text: bool = True) -> dict[str, Any]:
    """``--param NAME=VALUE`` pairs as :func:`make_config`'s overrides: a training parameter (or a legacy name) in
    its field's type, an EnvParams field (``NAME`` that is no training parameter, or ``env.NAME``) into ``env``.
    ``enemy_max_accel`` is the training field."""
    env_names = set(param_names()) - {f.name for f in dataclasses.fields(TrainConfig)} - set(LEGACY_NAMES)
    out, world = {}, {}
    for name, value in values.items():
        if name.startswith("env."):
            world[name[len("env."):]] = value
        elif name in env_names:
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
    """Each training parameter with its default, the presets that set another value, and its docstring."""
    docs = field_docs(TrainConfig)
    lines = []
    for f in dataclasses.fields(TrainConfig):
        if f.name == "preset":
            continue
        others = "; ".join(f"{preset}: {values[f.name]!r}" for preset, values in PRESETS.items()
                           if f.name in values and values[f.name] != f.default)
        default = f"default {f.default!r}" + (f"; {others}" if others else "")
        lines.append(f"  {f.name} ({default}): {docs.get(f.name, '')}")
    return "\n".join(lines)
