"""A sweep's backends: every run of the grid not yet done, in-process (``local``, each run retried from its last
checkpoint) or as Ray tasks (``ray``, Ray retrying a task whose worker dies), then ``DIR/sweep.json`` summing up.
A run's result holds no wall-clock values, so the two backends' results compare equal for the same seeds (on the
same kind of CPU; see docs/cluster.md)."""

from __future__ import annotations

import dataclasses
import json
import os
import socket
import time
import warnings
from pathlib import Path
from typing import Callable

from packhunt.frontends.sweep.config import RunSpec, SweepConfig, expand
from packhunt.frontends.sweep.display import progress_line
from packhunt.frontends.sweep.run import attempts_made, done_result, read_done, run_one, write_outputs
from packhunt.io import atomic_write_text
from packhunt.params import ConfigError

SUMMARY = "sweep.json"
# environment variables the driver hands to Ray workers, so that their numerics match the local backend's
FORWARDED_ENV_PREFIXES = ("JAX_", "XLA_", "TF_CPP_", "PACKHUNT_")


def _task(spec: RunSpec, out_dir: str):
    """One run as a (Ray) task: ``("ok", result, info)``; a bad configuration is ``("error", message, info)``, not
    retried; any other exception (or the worker's death) propagates, so that Ray retries the task."""
    t0 = time.perf_counter()
    warn = lambda m: print(f"packhunt sweep: warning: {m}", flush=True)  # noqa: E731
    skipped = False
    try:
        skipped = done_result(Path(out_dir) / spec.name, spec.train_config()) is not None
        result = run_one(spec, out_dir, warn)
        status = "ok"
    except ConfigError as err:
        result, status = str(err), "error"
    info = dict(host=socket.gethostname(), pid=os.getpid(), wall_s=round(time.perf_counter() - t0, 3),
                attempts=attempts_made(Path(out_dir) / spec.name), skipped=skipped)
    return status, result, info


def worker_env(extra: dict | None = None) -> dict[str, str]:
    """The environment variables of Ray workers: the driver's JAX_/XLA_/TF_CPP_/PACKHUNT_ ones (so that their
    numerics match the driver's), JAX_PLATFORMS=cpu unless the driver sets it, then ``extra``."""
    env = {k: v for k, v in os.environ.items() if k.startswith(FORWARDED_ENV_PREFIXES)}
    env.setdefault("JAX_PLATFORMS", "cpu")
    env.update({str(k): str(v) for k, v in (extra or {}).items()})
    return env


def run_sweep(config: SweepConfig, out, backend: str = "local", address: str | None = None,
              echo: Callable[[str], None] = print, warn: Callable[[str], None] | None = None) -> dict:
    """Run every run of the grid not yet done in ``out``; write ``out/sweep.json``.

    Returns ``{"runs": {name: result}, "failed": {name: message}, "info": {name: {...}}, "wall_s": s}``:
    ``runs`` is what compares equal between backends; ``info`` holds attempts, host and wall-clock times.
    """
    if backend not in ("local", "ray"):
        raise ConfigError(f"--backend {backend!r} is not known; allowed: 'local' or 'ray'")
    if address is not None and backend != "ray":
        raise ConfigError("--address is for --backend ray")
    warn = warn or (lambda m: echo(f"warning: {m}"))
    started = time.perf_counter()
    out = Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    specs = expand(config)
    if config.compile_cache and not Path(config.compile_cache).expanduser().is_absolute():
        cache = str(out / config.compile_cache)
    else:
        cache = str(Path(config.compile_cache).expanduser()) if config.compile_cache else None
    specs = [dataclasses.replace(s, compile_cache=cache) for s in specs]
    runs, failed, info = {}, {}, {}
    todo = []
    for spec in specs:
        try:
            done = done_result(out / spec.name, spec.train_config())
        except ConfigError as err:  # a finished run of another config: refused, not trained over
            failed[spec.name] = str(err)
            continue
        if done is not None:
            runs[spec.name] = done
            info[spec.name] = dict(skipped=True, attempts=attempts_made(out / spec.name))
        else:
            todo.append(spec)
    echo(f"sweep: {len(specs)} runs, {len(specs) - len(todo)} done already, {len(todo)} to run ({backend} backend)")
    if backend == "local":
        _run_local(todo, out, config.retries, runs, failed, info, echo, warn)
    else:
        _run_ray(todo, out, config, address, runs, failed, info, echo)
    wall = time.perf_counter() - started
    order = [s.name for s in specs]
    summary = dict(
        backend=backend, address=address, source=config.source, config=config.to_dict(), wall_s=round(wall, 3),
        runs=[dict(name=n, status="done" if n in runs else "failed", **info.get(n, {}),
                   **({"result": runs[n]} if n in runs else {"error": failed.get(n)})) for n in order],
    )
    atomic_write_text(out / SUMMARY, json.dumps(summary, indent=1))
    return dict(runs={n: runs[n] for n in order if n in runs}, failed={n: failed[n] for n in order if n in failed},
                info={n: info.get(n, {}) for n in order}, wall_s=wall)


def _run_local(todo, out, retries, runs, failed, info, echo, warn):
    for i, spec in enumerate(todo):
        t0 = time.perf_counter()
        for attempt in range(retries + 1):
            try:
                runs[spec.name] = run_one(spec, out, warn)
                break
            except ConfigError as err:  # a retry cannot help
                failed[spec.name] = str(err)
                break
            except Exception as err:  # noqa: BLE001 - the next attempt resumes from the checkpoint
                msg = f"{type(err).__name__}: {err}"
                if attempt == retries:
                    failed[spec.name] = msg
                else:
                    warn(f"{spec.name}: attempt {attempt + 1} failed ({msg}); retrying from its last checkpoint")
        info[spec.name] = dict(skipped=False, attempts=attempts_made(out / spec.name),
                               host=socket.gethostname(), wall_s=round(time.perf_counter() - t0, 3))
        echo(progress_line(spec.name, i + 1, len(todo), runs.get(spec.name), failed.get(spec.name), info[spec.name]))


def _run_ray(todo, out, config, address, runs, failed, info, echo):
    try:
        import ray  # optional (packhunt[ray]) and slow to import: only for --backend ray
    except ImportError:
        raise ConfigError("--backend ray needs Ray: pip install 'packhunt[ray]'") from None
    owns = not ray.is_initialized()
    if owns:
        try:
            with warnings.catch_warnings():
                # Ray starts its processes by fork + exec, which JAX's fork warning cannot tell from a bare fork
                warnings.filterwarnings("ignore", message=r"os\.fork\(\) was called", category=RuntimeWarning)
                if address is None:
                    ray.init(include_dashboard=False)
                else:
                    ray.init(address=address)
        except ConnectionError as err:
            raise ConfigError(f"--address {address}: no Ray cluster there ({_first_line(err)})") from None
    try:
        runtime_env = dict(config.ray.runtime_env or {})
        runtime_env["env_vars"] = worker_env(runtime_env.get("env_vars"))
        remote = ray.remote(_task)
        options = dict(num_cpus=config.ray.num_cpus, max_retries=config.retries, retry_exceptions=True,
                       runtime_env=runtime_env)
        # one task a run, named after it (Ray's logs and `ray list tasks` show the name)
        pending = {remote.options(name=spec.name, **options).remote(spec, str(out)): spec for spec in todo}
        t0 = time.perf_counter()
        k = 0
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            spec = pending.pop(ready[0])
            k += 1
            try:
                status, result, task_info = ray.get(ready[0])
            except ray.exceptions.RayError as err:
                status, result = "error", _one_line(err)
                task_info = dict(attempts=attempts_made(out / spec.name))
            task_info.update(finished_s=round(time.perf_counter() - t0, 3), skipped=task_info.get("skipped", False))
            info[spec.name] = task_info
            if status == "ok":
                runs[spec.name] = result
                if read_done(out / spec.name) is None:  # no shared filesystem: keep the result on the driver too
                    write_outputs(out / spec.name, result)
            else:
                failed[spec.name] = result
            echo(progress_line(spec.name, k, len(todo), runs.get(spec.name), failed.get(spec.name), task_info))
    finally:
        if owns:
            ray.shutdown()


def _first_line(err) -> str:
    lines = [ln for ln in str(err).splitlines() if ln.strip()]
    return lines[0] if lines else type(err).__name__


def _one_line(err) -> str:
    cause = getattr(err, "cause", None)
    if cause is not None and not isinstance(cause, type(err)):
        return f"{type(cause).__name__}: {str(cause).splitlines()[0] if str(cause) else ''}"
    lines = [ln for ln in str(err).splitlines() if ln.strip()]
    return f"{type(err).__name__}: {lines[-1] if lines else ''}"
