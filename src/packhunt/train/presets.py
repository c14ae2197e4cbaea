"""The training presets: each a table of dotted training-parameter names over the defaults (the fast preset's), which
:func:`packhunt.train.config.make_config` starts from. Plain data."""

from __future__ import annotations

from typing import Any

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
    # Learning from scratch (decisions T18, T19, T22-T25, T28-T32): no teacher; a decision every 5 steps (1 s); two
    # stacked frames read as motion (T28); a curriculum on the enemy's a_max from 0.15 (our UAVs then twice as fast)
    # up to 1.0, raised by 0.05 each time the sampled policy wins 80% of fresh episodes at its level in the group and
    # 70% in the swarm of 12 (T30), from 0.6 on played over [level - 0.15, level], and half the envs over [0.45,
    # level] so the slow enemies stay played (T31); 128 swarms of 3 groups beside the 512 groups in PPO's rollout;
    # eq. (48)'s potential form (T24); a stronger PPO update than fast's (4 epochs x 8 minibatches, no value
    # clipping, constant learning rate); entropy 0.01 -> 0.001 over the run (T29); 24M decisions; best.ckpt chosen on
    # the sampled held-out episodes of the group and the swarm at 0.45 / 0.75 / 0.9, every 2 chunks (T32).
    "scratch": {
        "warm_start.teacher": "none", "reward": "potential", "actor.decision_period": 5, "actor.obs_stack": 2,
        "actor.input": "motion", "curriculum.start": 0.15, "enemy_max_accel": 1.0,
        "enemy_max_accel_spread": (0.15, 0.0), "curriculum.spread_from": 0.6, "curriculum.scenario": "both",
        "curriculum.swarm_threshold": 0.7, "curriculum.floor_share": 0.5, "ppo.swarm_envs": 128,
        "evaluation.mode": "sampled", "evaluation.greedy": False, "evaluation.every": 2,
        "evaluation.scenario": "both", "evaluation.enemy_max_accels": (0.45, 0.75, 0.9), "ppo.num_epochs": 4,
        "ppo.num_minibatches": 8, "ppo.clip_value": False, "ppo.anneal_lr": False, "ppo.ent_coef_end": 0.001,
        "ppo.ent_decay_steps": 24_000_000, "run.total_steps": 24_000_000,
    },
    # Table 2 read in Unity ML-Agents' terms: buffer 10240 agent samples = 40 envs x 64 steps x 4 UAVs, minibatch
    # 1024 -> 10 minibatches; ML-Agents' PPO defaults for the rest.
    "paper": {
        "ppo.num_envs": 40, "ppo.rollout_len": 64, "ppo.num_epochs": 3, "ppo.num_minibatches": 10, "ppo.lr": 5e-5,
        "ppo.anneal_lr": True, "ppo.gamma": 0.99, "ppo.gae_lambda": 0.95, "ppo.clip_eps": 0.2, "ppo.ent_coef": 5e-3,
        "ppo.hidden": 512, "ppo.layers": 2, "ppo.reward_scale": 1.0,
    },
}

# The robust policies (checkpoints/*-robust, decisions W12, W14): a policy from scratch (warm_start.checkpoint =
# checkpoints/SPACE-scratch, W13) trained on with each episode drawing the four sensing fields anew from a range that
# covers the robustness report's combined setting (delay 0.6 s, 2 m, 0.2 m/s, loss 0.3) with room past it; the
# paper's world (all four at 0) is the corner of that box. Each UAV decides on its estimate of what it senses
# (position_filter 8 s, velocity_filter 0.6 s: screen R4): read raw, 0.2 m of position noise already breaks the
# scratch policies, whose stacked frames enter as rates over one step of dt. The entropy bonus stays at scratch's end
# value; the curriculum's checks play the drawn worlds and advance at 60% in the group and 50% in the swarm.
PRESETS["robust"] = {**PRESETS["scratch"], "curriculum.threshold": 0.6, "curriculum.swarm_threshold": 0.5,
                     "ppo.ent_coef": 0.001, "ppo.ent_coef_end": None, "run.total_steps": 4_000_000, "env": {
                         "sensing_delay": (0.0, 0.8), "position_noise": (0.0, 3.0), "velocity_noise": (0.0, 0.3),
                         "message_loss": (0.0, 0.4), "position_filter": 8.0, "velocity_filter": 0.6}}
