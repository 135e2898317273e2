"""Sweeps on a Ray cluster (``landing-jax sweep --ray [ADDRESS]``, the ``[ray]`` extra).

The driver (this process) plans the chunks, submits each one as a Ray task, and writes every result that
comes back exactly as a local sweep does (``driver._save_chunk``: the same Parquet file, the same summary),
so no shared filesystem is needed and ``--resume``, kill safety and the results are those of a local sweep.

* A task runs one chunk (``engine.run_batch`` and ``engine.outcome_columns``) in a Ray worker process. Each
  worker keeps the study's models and compiled executables in a module-level cache, so it compiles once
  per settings group, not once per chunk (Ray reuses its worker processes).
* A task whose worker dies (killed, out of memory, node lost) is retried by Ray (``max_retries``); a
  sample's result depends only on the master seed and its index, so a retried chunk is bit-identical.
* At most ``in_flight`` chunks are outstanding (default: twice the cluster's CPUs), so the driver's
  memory stays one window of chunks whatever the sweep's size.
* No address: a local cluster is started on this machine (and stopped at the end). An unreachable address
  is a one-line ``SweepError``.

Fault injection for tests: with ``LANDING_JAX_RAY_DIE_ONCE=<path>`` in the workers' environment, the first
task to create ``<path>`` kills its own worker (``os._exit``) before returning, and Ray retries it.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from landing_jax.montecarlo.errors import SweepError
from landing_jax.montecarlo.study import Study

MAX_RETRIES = 3
_WORKER: dict[str, Any] = {}  # in each worker: study hash -> (study, models, compiled executables)


def _require_ray():
    try:
        import ray
    except ImportError:
        raise SweepError("--ray needs the 'ray' package: pip install 'landing-jax[ray]'") from None
    return ray


def _worker_models(study: Study, key: str):
    if key not in _WORKER:
        from landing_jax.montecarlo import engine

        _WORKER.clear()
        _WORKER[key] = (engine.group_models(study.scenarios, study.samples), set())
    return _WORKER[key]


def run_chunk(study: Study, key: str, chunk: dict[str, Any]) -> dict[str, np.ndarray]:
    """One chunk's columns, computed in a Ray worker (the body of the Ray task)."""
    from landing_jax.analysis.criteria import LandingCriteria
    from landing_jax.montecarlo import engine

    models, compiled = _worker_models(study, key)
    params, settings = models[chunk["scenario"]]
    batch = engine.padded_size(min(study.chunk_size, study.samples))
    if settings not in compiled:  # once per worker and settings group
        engine.executable(params, settings, batch)
        compiled.add(settings)
    indices = np.arange(chunk["first"], chunk["stop"], dtype=np.int32)
    outcome = engine.run_batch(params, settings, study.seed, indices, size=batch)
    scenario = next(s for s in study.scenarios if s.name == chunk["scenario"])
    columns = engine.outcome_columns(outcome, chunk["scenario"], indices,
                                     scenario.config["controller"]["rpc"]["position_setpoint_m"],
                                     LandingCriteria.from_config(scenario.config))
    die = os.environ.get("LANDING_JAX_RAY_DIE_ONCE")
    if die:
        try:
            fd = os.open(die, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            pass
        else:
            os.close(fd)
            os._exit(1)  # the worker dies with its result unsent: Ray must retry this chunk
    return columns


def connect(address: str | None):
    """``ray.init`` to ``address`` (None: start a local cluster); returns (ray, started_here)."""
    if address and address != "auto":
        _probe(address)
    ray = _require_ray()
    if ray.is_initialized():
        return ray, False
    kwargs = dict(include_dashboard=False, log_to_driver=False, configure_logging=False)
    try:
        if address:
            ray.init(address=address, **kwargs)
        else:
            ray.init(**kwargs)
    except Exception as err:  # ConnectionError, TimeoutError, ValueError ... all mean: no cluster there
        where = f"at '{address}'" if address else "on this machine"
        text = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise SweepError(f"--ray: cannot reach a Ray cluster {where}: {text}") from None
    return ray, True


def _probe(address: str, timeout: float = 3.0) -> None:
    """A one-line ``SweepError`` unless something listens at ``[ray://]host:port``."""
    import socket

    hostport = address.split("://", 1)[-1]
    host, _, port = hostport.rpartition(":")
    if not host or not port.isdigit():
        raise SweepError(f"--ray: '{address}' is not a cluster address (host:port, ray://host:port or 'auto')")
    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except OSError as err:
        raise SweepError(f"--ray: cannot reach a Ray cluster at '{address}': {err.strerror or err}") from None


class RayChunks:
    """A ``run_chunks`` for ``driver._run_chunks``: yields ``(chunk, columns)`` as tasks finish."""

    def __init__(self, study: Study, address: str | None = None, in_flight: int | None = None):
        from landing_jax import config as cfg

        self.ray, self.started = connect(address)
        self.study = study
        self.key = cfg.config_hash(study.fingerprint())
        cpus = int(self.ray.cluster_resources().get("CPU", 1))
        self.in_flight = in_flight or max(2, 2 * cpus)
        self.task = self.ray.remote(max_retries=MAX_RETRIES, retry_exceptions=False)(run_chunk)

    def __call__(self, todo):
        ray = self.ray
        study_ref = ray.put(self.study)
        pending: dict[Any, dict[str, Any]] = {}
        chunks = iter(todo)
        exhausted = False
        while pending or not exhausted:
            while not exhausted and len(pending) < self.in_flight:
                chunk = next(chunks, None)
                if chunk is None:
                    exhausted = True
                    break
                pending[self.task.remote(study_ref, self.key, chunk)] = chunk
            if not pending:
                break
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                chunk = pending.pop(ref)
                try:
                    columns = ray.get(ref)
                except Exception as err:  # retries exhausted, or the task itself failed
                    text = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
                    raise SweepError(f"--ray: chunk {chunk['chunk']} of '{chunk['scenario']}' failed after "
                                     f"{MAX_RETRIES} retries: {text}") from None
                yield chunk, columns

    def close(self) -> None:
        if self.started:
            self.ray.shutdown()


def path_note(out: Path) -> str:
    return f"results written by the driver into '{out}'"
