"""Export a trained actor as an ONNX model (``packhunt export``), to run it without JAX.

The graph is built with ``onnx.helper`` straight from the flax weights, op for op as
:class:`packhunt.train.networks.Actor` computes it: ``obs [batch, 12 k]`` (raw metres and m/s: the
checkpoint's ``obs_stack`` k observations of eq. 40, newest first; k = 1 is eq. 40 alone) divided by
``OBS_SCALE`` tiled k times, then ``MatMul``+``Add``+``Tanh`` per hidden layer, then ``MatMul``+``Add``
to ``logits [batch, n_actions]``, and ``ArgMax`` (first index on ties, like ``jnp.argmax``) to the
greedy ``action [batch]`` (int64). onnxruntime sums the products in another order than XLA, so the logits
differ by ~1e-5 (on logits of ~20): where the best two are within :data:`ARGMAX_TOLERANCE` of each other, the
model's greedy action may be the other of the two. A policy deciding every ``decision_period`` steps (in the
metadata) holds its action in between: play it in ``packhunt.wrappers.pettingzoo.parallel_env(..., checkpoint=path)``.
(jax2onnx 0.17 also converts this actor under the pinned jax, but it
pulls in some twenty packages, orbax and huggingface_hub among them, for a few dense layers.)

Python API::

    from packhunt.frontends.export import actor_to_onnx, export_checkpoint
    info = export_checkpoint("checkpoints/bio", "policy.onnx", seed_index=0)
    model = actor_to_onnx(actor_params, n_actions=9)  # an onnx.ModelProto
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

from packhunt.app import trained
from packhunt.sim.actions import ACTION_NAMES
from packhunt.io import atomic_write_bytes
from packhunt.sim.observe import OBS_SIZE
from packhunt.params import ConfigError, EnvConfig
from packhunt.train import checkpoint
from packhunt.train.networks import OBS_SCALE, input_map
from packhunt.version import __version__

# The gap between the best two logits under which the ONNX model's greedy action may differ from JAX's.
ARGMAX_TOLERANCE = 1e-4

OPSET = 17  # onnxruntime >= 1.14 runs it
IR_VERSION = 8  # the IR of opset 17 (onnx 1.12 and later read it; onnxruntime accepts up to its own maximum)
INPUT = "obs"
OUTPUTS = ("logits", "action")
FRAME_LAYOUT = (
    "0-1 enemy position - own position [m]; "
    "2-3 enemy velocity - own velocity [m/s]; "
    "4-5 base position - own position [m]; "
    "6-11 positions of the 3 other UAVs of the group - own position, in ascending UAV index, x then y [m]. "
    "Frame: x right, y up."
)
OBS_LAYOUT = "eq. (40), raw units, float32 [batch, 12]: " + FRAME_LAYOUT


def obs_layout(obs_stack: int = 1) -> str:
    """The metadata's description of the input of an actor on ``obs_stack`` stacked observations."""
    if obs_stack == 1:
        return OBS_LAYOUT
    return (f"{obs_stack} observations of eq. (40) stacked, newest first, raw units, float32 [batch, {OBS_SIZE * obs_stack}]: "
            f"values 12 j to 12 j + 11 are eq. (40) j steps (j dt) ago, j = 0 (now) to {obs_stack - 1}; at an episode's "
            "start every one is the first observation. Each: " + FRAME_LAYOUT)
_DENSE = re.compile(r"^Dense_(\d+)$")


def actor_layers(actor_params) -> list[tuple[np.ndarray, np.ndarray]]:
    """``[(kernel [in, out], bias [out]), ...]`` of an actor's ``Dense_0 .. Dense_L`` in order, as float32.

    ``actor_params`` is the flax variables ``{"params": {"Dense_0": ...}}`` or the inner dict.
    """
    tree = actor_params.get("params", actor_params) if hasattr(actor_params, "get") else None
    if not hasattr(tree, "keys"):
        raise ConfigError("actor parameters are not a flax dict of Dense_0 .. Dense_L layers")
    found = {}
    for name in tree.keys():
        match = _DENSE.match(str(name))
        if not match:
            raise ConfigError(f"actor parameters hold {name!r}; expected only Dense_0 .. Dense_L layers")
        found[int(match.group(1))] = tree[name]
    if not found or sorted(found) != list(range(len(found))):
        raise ConfigError(f"actor parameters hold layers {sorted(found)}; expected Dense_0 .. Dense_L with no gap")
    layers = []
    width = None
    for i in range(len(found)):
        kernel = np.asarray(found[i]["kernel"], np.float32)
        bias = np.asarray(found[i]["bias"], np.float32)
        if kernel.ndim != 2 or bias.shape != (kernel.shape[1],) or (width is not None and kernel.shape[0] != width):
            raise ConfigError(f"actor layer Dense_{i} has kernel {kernel.shape} and bias {bias.shape}; they do not chain")
        width = kernel.shape[1]
        layers.append((kernel, bias))
    return layers


def actor_to_onnx(actor_params, n_actions: int | None = None, metadata: dict | None = None,
                  obs_stack: int | None = None, motion: bool = False) -> onnx.ModelProto:
    """The actor as a checked ONNX model: input ``obs`` float32 ``[batch, 12 obs_stack]``, outputs ``logits``
    float32 ``[batch, n_actions]`` and ``action`` int64 ``[batch]`` (the greedy action).

    ``obs_stack`` (default: the first layer's inputs / 12) and ``n_actions`` (optional) are checked against
    the first and the last layer; ``metadata`` goes into ``metadata_props`` (values as strings) next to the
    observation layout, ``obs_stack`` and the observation scale.
    """
    layers = actor_layers(actor_params)
    if obs_stack is None:
        obs_stack = max(1, layers[0][0].shape[0] // OBS_SIZE)
    width = OBS_SIZE * obs_stack
    if layers[0][0].shape[0] != width:
        raise ConfigError(f"actor input has {layers[0][0].shape[0]} features; expected {width} "
                          f"({obs_stack} observation{'s' if obs_stack > 1 else ''} of eq. 40, obs_stack = {obs_stack})")
    out = layers[-1][0].shape[1]
    if n_actions is not None and out != n_actions:
        raise ConfigError(f"actor has {out} logits; expected {n_actions} actions")

    scale = np.tile(np.asarray(OBS_SCALE, np.float32), obs_stack)
    if motion:  # actor_input='motion': the network's fixed input map, as the JAX actor applies it
        inits = [numpy_helper.from_array(input_map(obs_stack), "input_map")]
        nodes = [helper.make_node("MatMul", [INPUT, "input_map"], ["x0"], name="motion")]
    else:
        inits = [numpy_helper.from_array(scale, "obs_scale")]
        nodes = [helper.make_node("Div", [INPUT, "obs_scale"], ["x0"], name="scale")]
    x = "x0"
    for i, (kernel, bias) in enumerate(layers):
        last = i == len(layers) - 1
        inits += [numpy_helper.from_array(kernel, f"Dense_{i}.kernel"), numpy_helper.from_array(bias, f"Dense_{i}.bias")]
        nodes.append(helper.make_node("MatMul", [x, f"Dense_{i}.kernel"], [f"h{i}_mm"], name=f"Dense_{i}.matmul"))
        y = "logits" if last else f"h{i}_pre"
        nodes.append(helper.make_node("Add", [f"h{i}_mm", f"Dense_{i}.bias"], [y], name=f"Dense_{i}.add"))
        if not last:
            nodes.append(helper.make_node("Tanh", [y], [f"h{i + 1}"], name=f"tanh_{i}"))
            x = f"h{i + 1}"
    nodes.append(helper.make_node("ArgMax", ["logits"], ["action"], name="greedy", axis=1, keepdims=0, select_last_index=0))

    graph = helper.make_graph(
        nodes,
        "packhunt_actor",
        [helper.make_tensor_value_info(INPUT, TensorProto.FLOAT, ["batch", width])],
        [helper.make_tensor_value_info("logits", TensorProto.FLOAT, ["batch", out]),
         helper.make_tensor_value_info("action", TensorProto.INT64, ["batch"])],
        initializer=inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)], producer_name="packhunt",
                              producer_version=__version__,
                              doc_string=f"packhunt actor: obs [batch, {width}] -> logits, greedy action")
    model.ir_version = IR_VERSION
    meta = {"obs_layout": obs_layout(obs_stack), "obs_stack": str(obs_stack), "obs_scale": ",".join(f"{s:g}" for s in scale),
            "actor_input": "motion (x = obs @ input_map)" if motion else "frames (x = obs / obs_scale)",
            "n_actions": str(out),
            "hidden_layers": ",".join(str(k.shape[1]) for k, _ in layers[:-1]), "packhunt_version": __version__}
    meta.update({str(k): str(v) for k, v in (metadata or {}).items()})
    helper.set_model_props(model, meta)
    onnx.checker.check_model(model, full_check=True)
    return model


def export_checkpoint(checkpoint_path, out_path, seed_index: int = 0, warn=None) -> dict:
    """Write the actor of a checkpoint file or run folder (its ``best.ckpt``, else its latest valid
    checkpoint) to ``out_path`` as ONNX, atomically. Returns what was written: ``path``,
    ``checkpoint`` (the file read), ``seed_index``, ``action_space``, ``action_names``, ``n_actions``,
    ``obs_stack`` and ``obs_size`` (the input's width, 12 obs_stack), ``decision_period`` (steps of dt between its
    decisions; the action is held in between, also in the model's metadata), ``hidden`` (the width of each hidden
    layer), ``world`` (the EnvParams overrides it was trained with, {} for the paper's world; the metadata's
    ``world``, as JSON) and ``bytes``.

    A missing or unreadable checkpoint or an out-of-range ``seed_index`` raises :class:`ConfigError`.
    """
    if not Path(checkpoint_path).exists():
        raise ConfigError(f"checkpoint {checkpoint_path}: no such file or folder")
    if Path(out_path).is_dir():
        raise ConfigError(f"--out {out_path} is a folder; expected a file name, e.g. {Path(out_path) / 'policy.onnx'}")
    source = checkpoint.resolve(checkpoint_path, warn)
    learned = trained.load(source, seed_index, warn)
    actor_params, config = learned.actor_params, learned.config
    names = ACTION_NAMES[config.action_space]
    model = actor_to_onnx(actor_params, len(names), {
        "action_space": config.action_space,
        "action_names": ",".join(names),
        "source_checkpoint": str(source),
        "seed_index": seed_index,
        "seed": config.run.seed + seed_index,
        # the actor decides every decision_period steps of dt and its action is held in between (decision T19)
        "decision_period": config.actor.decision_period,
        "decision_interval_s": f"{config.actor.decision_period * EnvConfig().dt:g}",
        # the world it was trained in: its EnvParams overrides as JSON ({} = the paper's world, Table 1)
        "world": json.dumps(learned.world, sort_keys=True),
    }, obs_stack=config.actor.obs_stack, motion=config.actor.input == "motion")
    data = model.SerializeToString()
    atomic_write_bytes(out_path, data)
    hidden = [k.shape[1] for k, _ in actor_layers(actor_params)[:-1]]
    return {"path": str(out_path), "checkpoint": str(source), "seed_index": seed_index, "action_space": config.action_space,
            "action_names": list(names), "n_actions": len(names), "obs_stack": config.actor.obs_stack,
            "obs_size": OBS_SIZE * config.actor.obs_stack, "decision_period": config.actor.decision_period, "hidden": hidden,
            "world": learned.world, "bytes": len(data)}
