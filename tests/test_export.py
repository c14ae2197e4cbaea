"""`packhunt export`: the ONNX actor computes what the JAX actor computes, on observations of real rollouts."""

import re
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import onnx
import pytest

ort = pytest.importorskip("onnxruntime")

import packhunt  # noqa: E402
from packhunt.sim.actions import ACTION_NAMES  # noqa: E402
from packhunt.app.trained import load_actor  # noqa: E402
from packhunt.core.evaluate import actor_policy  # noqa: E402
from packhunt.frontends.export import actor_to_onnx, export_checkpoint  # noqa: E402
from packhunt.params import ConfigError  # noqa: E402
from conftest import run  # noqa: E402

N_OBS = 10_000
ROOT = Path(__file__).resolve().parents[1]
CKPT = ROOT / "checkpoints"


def _rollout_obs(scenario, space, checkpoint, n_envs, n_steps, stride, seed):
    """Observations ``[n, 12]`` of ``n_envs`` vmapped episodes driven by a checkpoint's greedy actor, every
    ``stride``-th step of the first ``n_steps``. (Greedy and no auto-reset: each would add seconds of compilation.)"""
    env, params = packhunt.make(scenario, action_space=space)
    logits_fn, actor_params, _ = load_actor(checkpoint)
    policy = actor_policy(logits_fn, actor_params, env, "greedy")

    @jax.jit
    def rollout(key):
        key_reset, key_run = jax.random.split(key)
        obs, state = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(key_reset, n_envs), params)

        def body(carry, key):
            obs, state = carry
            key_act, key_step = jax.random.split(key)
            acts = jax.vmap(policy, in_axes=(0, 0, None))(jax.random.split(key_act, n_envs), state, params)
            obs_next, state, *_ = jax.vmap(env.step, in_axes=(0, 0, 0, None))(
                jax.random.split(key_step, n_envs), state, acts, params)
            return (obs_next, state), obs

        _, seen = jax.lax.scan(body, (obs, state), jax.random.split(key_run, n_steps))
        return seen[::stride]  # [ceil(n_steps / stride), n_envs, k, 12]

    return np.asarray(rollout(jax.random.PRNGKey(seed))).reshape(-1, 12)


@pytest.fixture(scope="module")
def observations():
    """10,000 observations of real rollouts: 8,000 of the bio actor in the group, 2,000 of the bio-swarm actor in the
    swarm of 12 (every UAV, backups included). Eq. (40) does not depend on the action space, so the original actor is
    checked on them too (two compilations, not three)."""
    group = _rollout_obs("group", "bio", str(CKPT / "bio-eq40"), 20, 500, 5, 0)  # 100 s: 100 * 20 * 4 = 8000
    swarm = _rollout_obs("swarm", "bio", str(CKPT / "bio-swarm"), 4, 500, 12, 1)  # 42 * 4 * 12 = 2016
    obs = np.concatenate([group[:8000], swarm[:2000]])
    assert obs.shape == (N_OBS, 12) and obs.dtype == np.float32 and np.isfinite(obs).all()
    assert np.unique(obs, axis=0).shape[0] > 0.95 * N_OBS  # varied states, not frames of finished episodes
    return obs


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    folder = tmp_path_factory.mktemp("onnx")
    return {name: (folder / f"{name}.onnx", export_checkpoint(CKPT / name, folder / f"{name}.onnx"))
            for name in ("bio-eq40", "original-eq40")}


@pytest.mark.parametrize("name", ["bio-eq40", "original-eq40"])
@pytest.mark.slow
def test_onnx_matches_jax_on_rollout_observations(observations, exported, name):
    path, info = exported[name]
    logits_fn, actor_params, config = load_actor(CKPT / name)
    want = np.asarray(jax.jit(logits_fn)(actor_params, jnp.asarray(observations)))
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    logits, action = sess.run(None, {"obs": observations})
    assert logits.shape == (N_OBS, len(ACTION_NAMES[config.action_space])) and logits.dtype == np.float32
    assert action.shape == (N_OBS,) and action.dtype == np.int64
    np.testing.assert_allclose(logits, want, rtol=1e-4, atol=1e-5)
    np.testing.assert_array_equal(action, np.argmax(logits, axis=-1))  # ArgMax picks the first maximum, as numpy does
    # The greedy actions agree wherever the JAX logits decide them beyond float32 rounding (the two runtimes sum in
    # different orders: ~1e-5 on logits of ~20); in a near-tie ONNX's choice is one of JAX's tied best.
    top2 = np.sort(want, axis=-1)[:, -2:]
    clear = top2[:, 1] - top2[:, 0] > 1e-4
    assert clear.mean() > 0.99
    np.testing.assert_array_equal(action[clear], np.argmax(want, axis=-1)[clear])
    assert np.all(want.max(-1) - np.take_along_axis(want, action[:, None], -1)[:, 0] <= 1e-4)
    assert len(np.unique(action)) == logits.shape[1]  # the rollouts reach states where each action is the greedy one


def test_model_is_checked_and_named(exported):
    path, info = exported["bio-eq40"]
    model = onnx.load(str(path))
    onnx.checker.check_model(model, full_check=True)
    (inp,) = model.graph.input
    dims = inp.type.tensor_type.shape.dim
    assert inp.name == "obs" and inp.type.tensor_type.elem_type == onnx.TensorProto.FLOAT
    assert (dims[0].dim_param, dims[1].dim_value) == ("batch", 12)
    assert [o.name for o in model.graph.output] == ["logits", "action"]
    assert [d.dim_param or d.dim_value for d in model.graph.output[0].type.tensor_type.shape.dim] == ["batch", 9]
    assert model.graph.output[1].type.tensor_type.elem_type == onnx.TensorProto.INT64
    assert [n.op_type for n in model.graph.node] == ["Div"] + ["MatMul", "Add", "Tanh"] * 2 + ["MatMul", "Add", "ArgMax"]
    meta = {p.key: p.value for p in model.metadata_props}
    assert meta["action_space"] == "bio" and meta["action_names"].split(",") == list(ACTION_NAMES["bio"])
    # bio-eq40 decides every step: period 1, 0.2 s (a held actor says how long to hold each action)
    assert (meta["decision_period"], meta["decision_interval_s"], info["decision_period"]) == ("1", "0.2", 1)
    assert meta["packhunt_version"] == packhunt.__version__ and meta["seed_index"] == "0"
    assert meta["source_checkpoint"].endswith("best.ckpt") and "eq. (40)" in meta["obs_layout"]
    assert info["n_actions"] == 9 and info["hidden"] == [128, 128]


def test_other_architectures_and_bad_params():
    from packhunt.train.networks import Actor

    actor = Actor(5, hidden=16, layers=3)
    rng = np.random.default_rng(0)  # random weights in the actor's own pytree (flax's init is slow eagerly)
    shapes = jax.eval_shape(actor.init, jax.random.PRNGKey(0), jnp.zeros((1, 12)))
    variables = jax.tree_util.tree_map(lambda s: rng.normal(0, 0.3, s.shape).astype(np.float32), shapes)
    model = actor_to_onnx(variables, 5)
    obs = rng.normal(0, 40, (64, 12)).astype(np.float32)
    logits, action = ort.InferenceSession(model.SerializeToString()).run(None, {"obs": obs})
    want = np.asarray(jax.jit(actor.apply)(variables, obs))
    np.testing.assert_allclose(logits, want, rtol=1e-4, atol=1e-5)
    np.testing.assert_array_equal(action, want.argmax(-1))
    assert sum(n.op_type == "Tanh" for n in model.graph.node) == 3
    with pytest.raises(ConfigError, match="expected 9 actions"):
        actor_to_onnx(variables, 9)
    with pytest.raises(ConfigError, match="no gap"):
        actor_to_onnx({"params": {"Dense_0": variables["params"]["Dense_0"], "Dense_2": variables["params"]["Dense_2"]}})


def test_stacked_actor_parity_and_metadata():
    # obs_stack 2: input [batch, 24] (two observations of eq. 40, newest first), the scale tiled twice
    from packhunt.train.networks import OBS_SCALE, Actor

    actor = Actor(9, hidden=16, layers=2, obs_stack=2)
    rng = np.random.default_rng(1)
    shapes = jax.eval_shape(actor.init, jax.random.PRNGKey(0), jnp.zeros((1, 24)))
    variables = jax.tree_util.tree_map(lambda s: rng.normal(0, 0.3, s.shape).astype(np.float32), shapes)
    model = actor_to_onnx(variables, 9, obs_stack=2)
    assert model.graph.input[0].type.tensor_type.shape.dim[1].dim_value == 24
    meta = {p.key: p.value for p in model.metadata_props}
    assert meta["obs_stack"] == "2" and "newest first" in meta["obs_layout"] and "eq. (40)" in meta["obs_layout"]
    np.testing.assert_array_equal(np.array(meta["obs_scale"].split(","), np.float32), np.tile(OBS_SCALE, 2))
    obs = rng.normal(0, 40, (256, 24)).astype(np.float32)
    logits, action = ort.InferenceSession(model.SerializeToString()).run(None, {"obs": obs})
    want = np.asarray(jax.jit(actor.apply)(variables, obs))
    np.testing.assert_allclose(logits, want, rtol=1e-4, atol=1e-5)
    np.testing.assert_array_equal(action, np.argmax(logits, axis=-1))
    assert {p.key: p.value for p in actor_to_onnx(variables).metadata_props}["obs_stack"] == "2"  # read off the layer
    with pytest.raises(ConfigError, match="expected 36 .*obs_stack = 3"):
        actor_to_onnx(variables, 9, obs_stack=3)
    # an actor of eq. (40) alone keeps the layout of a single observation
    one = {p.key: p.value for p in onnx.load_from_string(
        actor_to_onnx(jax.tree_util.tree_map(lambda s: np.zeros(s.shape, np.float32),
                                             jax.eval_shape(Actor(9, 16).init, jax.random.PRNGKey(0), jnp.zeros((1, 12)))))
        .SerializeToString()).metadata_props}
    assert one["obs_stack"] == "1" and one["obs_layout"].startswith("eq. (40), raw units, float32 [batch, 12]")


def test_cli_writes_atomically(capsys, tmp_path):
    out = tmp_path / "policy.onnx"
    rc, stdout, err = run(capsys, "export", "--checkpoint", str(CKPT / "bio-swarm"), "--seed-index", "2", "--out", str(out))
    assert rc == 0 and err == ""
    assert str(out) in stdout and "9 actions" in stdout and "[128, 128]" in stdout and "seed index 2" in stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == ["policy.onnx"]  # no temporary file left behind
    meta = {p.key: p.value for p in onnx.load(str(out)).metadata_props}
    assert meta["seed_index"] == "2" and meta["seed"] == "2"


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["--checkpoint", "no/such/run"], "checkpoint no/such/run: no such file or folder"),
        (["--checkpoint", str(CKPT / "bio-swarm"), "--seed-index", "3"], "--seed-index 3 is out of range; allowed: 0 to 2"),
        (["--checkpoint", str(CKPT / "bio-eq40"), "--seed-index", "-1"], "--seed-index -1 is out of range; allowed: 0 to 2"),
        (["--checkpoint", str(ROOT / "README.md")], "not a packhunt checkpoint"),
        (["--checkpoint", str(CKPT / "bio-eq40"), "--seed-index", "x"], "invalid int value"),
    ],
    ids=["missing", "seed-index-high", "seed-index-negative", "foreign-file", "seed-index-not-int"],
)
def test_cli_bad_input_exits_2(capsys, tmp_path, argv, needle):
    out = tmp_path / "policy.onnx"
    out.write_bytes(b"old")
    rc, stdout, err = run(capsys, "export", *argv, "--out", str(out))
    assert rc == 2 and needle in err and "Traceback" not in err
    assert err.strip().splitlines()[-1].startswith("packhunt export: error:")
    assert out.read_bytes() == b"old" and sorted(p.name for p in tmp_path.iterdir()) == ["policy.onnx"]


def test_cli_out_is_a_folder(capsys, tmp_path):
    rc, _, err = run(capsys, "export", "--checkpoint", str(CKPT / "bio-eq40"), "--out", str(tmp_path))
    assert rc == 2 and "is a folder" in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


# The README's ONNX example and the export command before it, as written there.
README_TEXT = (ROOT / "README.md").read_text()
README_SNIPPET = next(b for b in re.findall(r"```python\n(.*?)```", README_TEXT, flags=re.S) if "onnxruntime" in b)
README_EXPORT = next(" ".join(c.split()) for c in re.findall(r"`([^`]+)`", re.sub(r"^```.*?^```", "", README_TEXT, flags=re.M | re.S))
                     if c.startswith("packhunt export "))
FRAME = np.array([40.0, 5.0, -1.0, 0.0, -60.0, 0.0, 0.0, 5.0, 0.0, 10.0, 0.0, 15.0], np.float32)  # the snippet's


def run_readme_example(folder):
    """Run the README's snippet as a user would: a fresh interpreter in the folder holding results/policy.onnx. Returns
    its stdout; fails if the snippet imported jax."""
    code = README_SNIPPET + "import sys; assert 'jax' not in sys.modules, 'the snippet imported jax'\n"
    proc = subprocess.run([sys.executable, "-c", code], cwd=folder, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def _readme_greedy(name: str, stack: int) -> str:
    """The JAX actor's greedy action on the snippet's observation, tiled ``stack`` times (a stacked actor at an
    episode's start)."""
    logits_fn, actor_params, config = load_actor(str(CKPT / name))
    assert config.actor.obs_stack == stack
    return ACTION_NAMES["bio"][int(np.argmax(logits_fn(actor_params, np.tile(FRAME, stack)[None])[0]))]


def test_readme_example(capsys, tmp_path, monkeypatch):
    # The README's command exports checkpoints/bio (the flagship, 2 stacked frames): input [batch, 24], read by the
    # snippet from the model.
    assert README_EXPORT == "packhunt export --checkpoint checkpoints/bio --out results/policy.onnx"
    assert len(README_SNIPPET.strip().splitlines()) <= 12
    (tmp_path / "checkpoints").symlink_to(CKPT)
    monkeypatch.chdir(tmp_path)
    rc, stdout, _ = run(capsys, *README_EXPORT.split()[1:])
    assert rc == 0 and "obs [batch, 24] (obs_stack 2)" in stdout
    assert run_readme_example(tmp_path).strip() == f"(1, 9) {_readme_greedy('bio', 2)}"


def test_readme_example_on_an_eq40_actor(capsys, tmp_path):
    # The same snippet on an actor of eq. (40) alone: input [batch, 12].
    out = tmp_path / "results" / "policy.onnx"
    assert run(capsys, "export", "--checkpoint", str(CKPT / "bio-eq40"), "--out", str(out))[0] == 0
    assert run_readme_example(tmp_path).strip() == f"(1, 9) {_readme_greedy('bio-eq40', 1)}"
