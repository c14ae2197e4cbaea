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
import re
import struct
from pathlib import Path
from typing import Any

from flax import serialization

from packhunt.io import atomic_write_bytes
from packhunt.params import ConfigError
from packhunt.version import __version__

MAGIC = b"PACKHUNT-CKPT\n"
FORMAT = 1
KEEP = 2
_NAME = re.compile(r"^ckpt-(\d{8})\.ckpt$")


class CheckpointError(ConfigError):
    """A checkpoint file that cannot be read: missing, truncated, corrupted or not ours."""


def checkpoint_name(update: int) -> str:
    return f"ckpt-{update:08d}.ckpt"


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
    """``(runner, header)`` from ``path``, shaped like ``template``."""
    meta, payload = read_header(path)
    try:
        return serialization.from_bytes(template, payload), meta
    except (ValueError, KeyError, TypeError) as err:
        raise CheckpointError(f"checkpoint {path}: does not match this configuration ({err})") from None


def list_checkpoints(folder) -> list[Path]:
    """Checkpoint files of a run folder, newest first."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    found = [p for p in folder.iterdir() if _NAME.match(p.name)]
    return sorted(found, key=lambda p: int(_NAME.match(p.name).group(1)), reverse=True)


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


def config_dict(config) -> dict[str, Any]:
    return dataclasses.asdict(config)
