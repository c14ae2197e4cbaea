"""Ctrl-C during a run: the first press asks the run to stop at its next boundary, the second quits at once.

The first SIGINT sets :attr:`Interrupt.requested`; the run checks it after each PPO chunk (and each DAgger round),
writes a checkpoint and returns. A jitted chunk cannot be interrupted from Python (a signal's Python handler runs
only once the chunk returns), so the presses are counted by a thread that reads the interpreter's signal wake-up
fd, which the C-level handler writes at once: on the second press it names the last checkpoint on disk and exits
with code 130 without writing anything (a checkpoint being written stays a temporary file, removed on resume).
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from pathlib import Path
from typing import Callable

EXIT_CODE = 130  # 128 + SIGINT, what a shell reports for a process stopped by Ctrl-C


def _stderr(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


class Interrupt:
    """A context manager that owns SIGINT while a run trains (in the main thread only; elsewhere it is inert).

    ``last_checkpoint`` is what the second press names: the run keeps it up to date.
    """

    def __init__(self, say: Callable[[str], None] = _stderr, boundary: str = "the current chunk"):
        self.say, self.boundary = say, boundary
        self.requested = False
        self.last_checkpoint: Path | None = None
        self._installed = False

    def __enter__(self) -> "Interrupt":
        if threading.current_thread() is not threading.main_thread():
            return self
        self._read, write = os.pipe()
        os.set_blocking(write, False)
        self._write = write
        self._old_fd = signal.set_wakeup_fd(write)
        self._old_handler = signal.signal(signal.SIGINT, lambda signum, frame: None)  # the thread counts presses
        self._installed = True
        threading.Thread(target=self._count_presses, name="packhunt-sigint", daemon=True).start()
        return self

    def __exit__(self, *exc) -> None:
        if not self._installed:
            return
        signal.signal(signal.SIGINT, self._old_handler)
        signal.set_wakeup_fd(self._old_fd)
        os.close(self._write)  # ends the thread's read
        self._installed = False

    def _count_presses(self) -> None:
        while True:
            try:
                data = os.read(self._read, 64)
            except OSError:
                return
            if not data:
                os.close(self._read)
                return
            for signum in data:
                if signum == signal.SIGINT:
                    self._press()

    def _press(self) -> None:
        if not self.requested:
            self.requested = True
            self.say(f"Ctrl-C: stopping after {self.boundary} (a checkpoint is written then); Ctrl-C again quits at once")
            return
        last = self.last_checkpoint if self.last_checkpoint is not None else "none yet"
        self.say(f"Ctrl-C again: quit without writing; the last checkpoint on disk is {last}")
        os._exit(EXIT_CODE)
