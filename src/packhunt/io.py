"""Atomic file writes (a file is either absent or complete, never half-written), the one CSV reader, and the text of
a metrics row's evaluation cells."""

from __future__ import annotations

import contextlib
import csv
import os
import tempfile
from pathlib import Path


@contextlib.contextmanager
def atomic_path(path, suffix: str | None = None):
    """Yield a temporary path beside ``path``; on success it is fsynced and renamed onto ``path``.

    ``suffix`` (default: ``path``'s own) keeps writers that pick a format by extension happy.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix if suffix is not None else path.suffix, dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file the usual mode
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
        dir_fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def atomic_write_bytes(path, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def atomic_write_text(path, text: str) -> None:
    atomic_write_bytes(path, text.encode())


def read_csv_rows(path, *, missing_ok: bool = False) -> list[dict[str, str]]:
    """The rows of the CSV file ``path`` (e.g. a run's ``metrics.csv``) as ``{column: text}`` dicts, in order.

    A missing file raises ``FileNotFoundError``, or is ``[]`` with ``missing_ok``.
    """
    try:
        with open(path, newline="") as f:
            return list(csv.DictReader(f))
    except FileNotFoundError:
        if missing_ok:
            return []
        raise


def cells_text(cells: dict[tuple[str, float], float]) -> str:
    """``{(scenario, a_max): success}`` as one CSV field: ``group@0.45=0.9844;swarm@0.45=0.9727``, in order (a run's
    ``metrics.csv`` column ``eval_cells``; :func:`parse_cells_text` reads it)."""
    return ";".join(f"{scenario}@{accel:g}={float(value):.4f}" for (scenario, accel), value in cells.items())


def parse_cells_text(text: str | None) -> dict[tuple[str, float], float]:
    """``{(scenario, a_max rounded to 4 places): success}`` of :func:`cells_text`'s field ({} for an empty one)."""
    out = {}
    for item in filter(None, (text or "").split(";")):
        where, value = item.split("=")
        scenario, accel = where.split("@")
        out[(scenario, round(float(accel), 4))] = float(value)
    return out
