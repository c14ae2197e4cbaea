"""``packhunt.load``: the top-level name of :func:`packhunt.app.trained.load`, loaded on first use, and the
:class:`~packhunt.app.trained.TrainedPolicy` it gives: its actions (``act``), its action space and ``play_env``."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import packhunt
from packhunt.app import trained
from packhunt.params import ConfigError

ROOT = Path(__file__).resolve().parents[1]
SCRATCH = ROOT / "checkpoints" / "bio-scratch"


def test_packhunt_load_is_the_application_layers_load():
    assert packhunt.load is trained.load and "load" in packhunt.__all__ and "load" in dir(packhunt)


def test_import_packhunt_does_not_load_the_application_layer():
    code = "import sys, packhunt; print('packhunt.app.trained' in sys.modules, 'jax' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True)
    assert result.stdout.split() == ["False", "False"]


@pytest.mark.slow
def test_the_policy_acts_as_its_logits_say():
    learned = packhunt.load(SCRATCH, seed_index=1)
    assert learned.seed_index == 1 and learned.action_space == "bio" and len(learned.action_names) == 9
    env, params = learned.play_env("swarm")
    assert env.decision_period == learned.config.actor.decision_period == 5
    obs, state = env.reset(jax.random.PRNGKey(0), params)
    logits = learned.logits_fn(learned.actor_params, obs)
    np.testing.assert_array_equal(learned.act(obs), np.argmax(logits, -1))
    assert learned.act(np.asarray(obs)).dtype == jnp.int32
    draws = np.stack([learned.act(obs, "sampled", jax.random.PRNGKey(i)) for i in range(64)])
    assert draws.shape == (64, env.n_uavs) and draws.min() >= 0 and draws.max() < len(learned.action_names)
    np.testing.assert_array_equal(learned.act(obs, "sampled", jax.random.PRNGKey(3)),
                                  jax.random.categorical(jax.random.PRNGKey(3), logits))
    # one step of its own env with its actions, as packhunt eval's policy (attack group only) gives them
    assert env.step(jax.random.PRNGKey(1), state, learned.act(obs), params)[0].shape == obs.shape


def test_act_refuses_a_bad_mode_or_a_draw_without_a_key():
    learned = packhunt.load(SCRATCH)
    obs = jnp.zeros((4, 12 * learned.obs_stack))
    with pytest.raises(ConfigError, match="needs a key"):
        learned.act(obs, "sampled")
    with pytest.raises(ConfigError, match="mode = 'best' is not known"):
        learned.act(obs, "best")
