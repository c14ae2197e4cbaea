"""Checkpoints: the whole runner state, the config and the package version in one file.

Layout: ``MAGIC``, an 8-byte big-endian header length, a JSON header (format, version, config,
counters, SHA-256 and length of the payload), then the payload (flax msgpack of the runner state).
Written atomically (temporary file, fsync, rename); a truncated or foreign file raises
:class:`CheckpointError` naming it.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import struct
from pathlib import Path
from typing import Any

import numpy as np
from flax import serialization

from packhunt.io import atomic_write_bytes
from packhunt.params import ConfigError
from packhunt.train.config import TrainConfig, config_table, from_dict
from packhunt.train.run_folder import (checkpoint_name, list_checkpoints,  # noqa: F401 (re-exported)
                                       nothing_to_resume)
from packhunt.version import __version__

MAGIC = b"PACKHUNT-CKPT\n"
FORMAT = 1
KEEP = 2


class CheckpointError(ConfigError):
    """A checkpoint file that cannot be read: missing, truncated, corrupted or not ours."""


def save(path, runner, header: dict[str, Any]) -> Path:
    payload = serialization.to_bytes(runner)
    meta = dict(header, format=FORMAT, version=__version__, payload_bytes=len(payload),
                payload_sha256=hashlib.sha256(payload).hexdigest())
    head = json.dumps(meta, sort_keys=True).encode()
    atomic_write_bytes(path, MAGIC + struct.pack(">Q", len(head)) + head + payload)
    return Path(path)


def read_header(path) -> tuple[dict[str, Any], bytes]:
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise CheckpointError(f"checkpoint {path}: no such file") from None
    except IsADirectoryError:
        raise CheckpointError(f"checkpoint {path}: is a folder with no valid checkpoint") from None
    if not data.startswith(MAGIC):
        raise CheckpointError(f"checkpoint {path}: not a packhunt checkpoint (foreign or corrupted file)")
    body = data[len(MAGIC):]
    if len(body) < 8:
        raise CheckpointError(f"checkpoint {path}: truncated (no header)")
    (head_len,) = struct.unpack(">Q", body[:8])
    try:
        meta = json.loads(body[8:8 + head_len])
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise CheckpointError(f"checkpoint {path}: truncated or corrupted header") from None
    payload = body[8 + head_len:]
    if meta.get("format") != FORMAT:
        raise CheckpointError(f"checkpoint {path}: format {meta.get('format')!r} is not supported (expected {FORMAT})")
    if len(payload) != meta.get("payload_bytes"):
        raise CheckpointError(f"checkpoint {path}: truncated ({len(payload)} of {meta.get('payload_bytes')} payload bytes)")
    if hashlib.sha256(payload).hexdigest() != meta.get("payload_sha256"):
        raise CheckpointError(f"checkpoint {path}: corrupted (payload checksum mismatch)")
    return meta, payload


def restore(path, template):
    """``(runner, header)`` from ``path``, shaped like ``template``. A field of ``template`` that is None and absent
    from the file (added to the runner state since it was written, e.g. ``swarm``) restores as None."""
    meta, payload = read_header(path)
    try:
        state = _with_added_fields(serialization.to_state_dict(template), serialization.msgpack_restore(payload))
        return serialization.from_state_dict(template, state), meta
    except (ValueError, KeyError, TypeError) as err:
        raise CheckpointError(f"checkpoint {path}: does not match this configuration ({err})") from None


def latest_valid(folder, warn=None) -> Path:
    """The newest checkpoint of ``folder`` that reads back whole; older ones are the fallback."""
    errors = []
    for path in list_checkpoints(folder):
        try:
            read_header(path)
            return path
        except CheckpointError as err:
            errors.append(str(err))
            if warn:
                warn(f"{err}; falling back to the previous checkpoint")
    detail = f" ({'; '.join(errors)})" if errors else ""
    raise CheckpointError(f"run folder {folder}: no valid checkpoint{detail}")


BEST = "best.ckpt"


def resolve(path, warn=None) -> Path:
    """A checkpoint file, or a run folder meaning its ``best.ckpt`` (the best greedy policy of each
    seed on the held-out episodes) if it has one, else its latest valid checkpoint."""
    path = Path(path)
    if not path.is_dir():
        return path
    if (path / BEST).is_file():
        try:
            read_header(path / BEST)
            return path / BEST
        except CheckpointError as err:
            if warn:
                warn(f"{err}; using the latest checkpoint instead")
    return latest_valid(path, warn)


def prune(folder, keep: int = KEEP) -> None:
    for old in list_checkpoints(folder)[keep:]:
        old.unlink(missing_ok=True)


def read_config(path, warn=None) -> TrainConfig:
    """The training configuration stored in a checkpoint (file or run folder; a config older than a field: that
    field's default)."""
    return from_dict(read_header(resolve(path, warn))[0]["config"])


def stack_seeds(paths, out) -> Path:
    """One checkpoint of ``len(paths)`` seeds from single-seed checkpoints of consecutive seeds (runs trained one at a
    time, e.g. so that each seed's wall-clock is its own), written atomically to ``out``.

    Their configs must be equal but for ``seed`` (seed s, s + 1, ...); the result's config has ``seed`` s and
    ``num_seeds`` n, the runner states are stacked on the seed axis, and the per-seed header lists (``best_eval_success``,
    ``best_eval_time_s``, ``best_chunk``) are joined; ``seed_wall_s`` keeps each run's wall-clock, ``wall_s`` is the
    longest.
    """
    metas, states = [], []
    for path in paths:
        meta, payload = read_header(path)
        if from_dict(meta["config"]).run.num_seeds != 1:
            raise ConfigError(f"checkpoint {path}: holds {from_dict(meta['config']).run.num_seeds} seeds; stack_seeds "
                              "takes one-seed ones")
        metas.append(meta)
        states.append(serialization.msgpack_restore(payload))
    configs = [from_dict(meta["config"]) for meta in metas]
    first = configs[0]
    for i, (path, config) in enumerate(zip(paths, configs)):
        if config.run.seed != first.run.seed + i:
            raise ConfigError(f"checkpoint {path}: seed {config.run.seed}; expected {first.run.seed + i} "
                              "(consecutive seeds, in order)")
        if dataclasses.replace(config, run=first.run) != first:
            raise ConfigError(f"checkpoint {path}: its config differs from {paths[0]}'s in more than the seed")
    stacked = _concat_seeds(states)
    header = {k: v for k, v in metas[0].items() if k not in ("format", "version", "payload_bytes", "payload_sha256")}
    header["config"] = config_table(dataclasses.replace(first, run=dataclasses.replace(first.run, num_seeds=len(paths))))
    for key in ("best_eval_success", "best_eval_time_s", "best_chunk"):
        if all(key in m for m in metas):
            header[key] = [v for m in metas for v in m[key]]
    header["seed_wall_s"] = [m.get("wall_s") for m in metas]
    header["wall_s"] = max(m.get("wall_s", 0.0) for m in metas)
    return save(out, stacked, header)


def _with_added_fields(template, state):
    """``state`` (a restored state dict) with the None fields of ``template`` it lacks added as None."""
    if not isinstance(template, dict) or not isinstance(state, dict):
        return state
    added = {k: None for k, v in template.items() if v is None and k not in state}
    return {**{k: _with_added_fields(template.get(k), v) for k, v in state.items()}, **added}


def _concat_seeds(trees):
    """Nested dicts of arrays with a leading seed axis (restored msgpack), joined on it (None stays None)."""
    if trees[0] is None:
        return None
    if isinstance(trees[0], dict):
        return {k: _concat_seeds([t[k] for t in trees]) for k in trees[0]}
    return np.concatenate([np.asarray(t) for t in trees], axis=0)


PLAY_SETTINGS = {"action_space": "action_space", "obs_stack": "actor.obs_stack",
                 "decision_period": "actor.decision_period"}
"""what an env must be for a checkpoint's policy to play, and where its config holds each."""


def play_settings(path, given: dict[str, Any] | None = None) -> dict[str, Any]:
    """What an env must be for the policy of a checkpoint (file or run folder) to play as it was trained and
    evaluated: ``{action_space, obs_stack, decision_period}`` from its stored config (a config older than a field:
    that field's default). ``given`` holds the values a caller set itself (None: not set); one that differs from
    the checkpoint's raises :class:`ConfigError` naming the field."""
    source = resolve(path)
    config = read_config(source)
    settings = {name: config.action_space if name == "action_space" else getattr(config.actor, name)
                for name in PLAY_SETTINGS}
    for name, value in (given or {}).items():
        if value is not None and value != settings[name]:
            raise ConfigError(f"{name} = {value!r} differs from checkpoint {source}'s {settings[name]!r}; "
                              f"allowed: {settings[name]!r} or leave it unset")
    return settings
