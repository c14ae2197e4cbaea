"""Sweeps: a grid of training runs (seeds x action spaces x enemy-acceleration ranges x presets), each followed by
the evaluation grid of its best policy, in-process (``local``) or as Ray tasks on a cluster (``ray``).

Every run writes to its own folder ``DIR/<run-name>/`` (checkpoints, ``metrics.csv``, ``eval.json``,
``result.json`` and, last, ``DONE``; the name holds the ``[env]`` overrides). A run whose ``DONE`` exists is
skipped and its result read back if its checkpoint's config is the file's; a larger ``total_steps`` extends it, any
other difference is refused, naming the fields; a run
that dies is retried (``sweep.retries`` times) and resumes from its latest valid checkpoint, which the trainer
makes bit-exact. A run's result holds no wall-clock values, so the two backends' results compare equal for
the same seeds (on the same kind of CPU; see docs/cluster.md). ``DIR/sweep.json`` sums up every run.

The package, by responsibility: :mod:`.config` (the TOML file, its checks and the grid's runs), :mod:`.run` (one run
in its folder: training, evaluation, its outputs), :mod:`.backends` (the local and the Ray backend,
:func:`run_sweep`) and :mod:`.display` (what a sweep prints). The names below are the sweep's API.
"""

from __future__ import annotations

from packhunt.frontends.sweep.backends import FORWARDED_ENV_PREFIXES, SUMMARY, run_sweep, worker_env
from packhunt.frontends.sweep.config import (ACCEL_PAIR, TABLES, EvalSpec, RayOptions, RunSpec, SweepConfig, expand,
                                             load_config, parse_config, run_name)
from packhunt.frontends.sweep.display import print_table, progress_line
from packhunt.frontends.sweep.run import (ATTEMPTS, DONE, RESULT, SPEC, attempts_made, compile_cache, done_result,
                                          read_done, run_one, write_outputs)

__all__ = ["ACCEL_PAIR", "ATTEMPTS", "DONE", "FORWARDED_ENV_PREFIXES", "RESULT", "SPEC", "SUMMARY", "TABLES", "EvalSpec",
           "RayOptions", "RunSpec", "SweepConfig", "attempts_made", "compile_cache", "done_result", "expand",
           "load_config", "parse_config", "print_table", "progress_line", "read_done", "run_name", "run_one",
           "run_sweep", "worker_env", "write_outputs"]
