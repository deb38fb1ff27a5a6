"""Where a run's chunks are computed: in this process (a pipeline of inputs, integration and
store writes) or on a Dask cluster. Either way the results are written by this process, under
the store's lock.

Dask pickles a task's function by its module path: ``_dask_task`` and ``_dask_plan`` stay
module-level functions of this module.

Stopped on Dask (an exception, Ctrl-C or SIGTERM in this process), ``dask_client`` ends the
run at once and quietly: ``distributed``'s logging in this process is silenced, the local
cluster's worker processes are killed (SIGKILL: they only compute; every result is written by
this process, and a chunk not yet written is computed again when the run resumes), then the
client and the cluster are closed. The workers are started with SIGINT and SIGTERM blocked, so
that a Ctrl-C at a terminal (sent to the whole process group) or a SIGTERM to the group reaches
only this process, which ends them; and they exit by themselves when this process dies
(``distributed`` watches its parent). The multiprocessing resource tracker that cleans up after
a process killed outright (``kill -9``: it unlinks the semaphores the cluster's queues left) is
started with its stderr on ``/dev/null``, so its cleaning is silent.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import signal
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import jax

from ..._numerics._stop_points import reached, register
from ._build import MonteCarloRun
from ._chunks import _chunk_inputs, _compute_chunk
from ._layout import _fingerprint, _save
from ._plan import StepPlan, run_chunk, step_plan


SUBMITTED = register(
    "montecarlo.dask.submitted", "a Dask run's first chunks are submitted, none is finished"
)


def _dask_task(config_toml: str, chunk: int, plan: StepPlan):
    # Dask workers are separate processes: they must enable float64 themselves. The compiled
    # programs are cached per process (the jit caches of ``solve_batch`` and
    # ``summarise_batch``), so each worker compiles once.
    jax.config.update("jax_enable_x64", True)
    return chunk, run_chunk(config_toml, chunk, plan)


def _dask_plan(config_toml: str) -> StepPlan:
    jax.config.update("jax_enable_x64", True)
    return step_plan(config_toml)


def _run_dask(client, path, run, config_toml, plan, todo, on_done: Callable) -> None:
    from distributed import as_completed

    n_workers = max(len(client.scheduler_info().get("workers", {})), 1)
    window = 2 * n_workers  # bound the results in flight (memory flat in the sample count)
    pending = list(todo)
    prefix = f"flexsat-mc-{_fingerprint(config_toml)[:12]}-{time.time_ns()}"

    def submit(chunk):
        return client.submit(
            _dask_task, config_toml, chunk, plan, key=f"{prefix}-{chunk}", pure=False
        )

    futures = as_completed([submit(pending.pop(0)) for _ in range(min(window, len(pending)))])
    reached(SUBMITTED)
    for fut in futures:
        chunk, data = fut.result()
        fut.release()
        _save(path, run, chunk, data)
        on_done(chunk, data)
        if pending:
            futures.add(submit(pending.pop(0)))


@contextlib.contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None) -> Iterator:
    """A ``distributed.Client`` of the scheduler at `scheduler`, or of a new ``LocalCluster`` of
    `workers` single-threaded processes; closed on the way out, at once and without
    ``distributed``'s log lines when the way out is an exception (module docstring)."""
    from distributed import Client, LocalCluster

    if scheduler is not None:
        client = Client(scheduler)
        try:
            yield client
        except BaseException:
            with _silenced("distributed"):
                client.close(timeout=1)
            raise
        client.close()
        return
    _start_resource_tracker_quietly()
    # The worker processes log at "error" and above only: a study stopped while they compute
    # cancels their tasks, which they would otherwise report as warnings on this terminal.
    os.environ.setdefault("DASK_LOGGING__DISTRIBUTED", "error")
    with _signals_blocked():  # inherited by the cluster's threads and its worker processes
        cluster = LocalCluster(
            n_workers=int(workers),
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",  # a free port: no "8787 in use" warning beside another cluster
        )
    try:
        client = Client(cluster)
    except BaseException:
        with _silenced("distributed"):
            _stop_now(cluster, None)
        raise
    try:
        yield client
    except BaseException:
        with _silenced("distributed"):
            _stop_now(cluster, client)
        raise
    client.close()
    cluster.close()


def _stop_now(cluster, client) -> None:
    """Kill the cluster's worker processes, then close the client and the cluster."""

    async def kill_workers():
        # A nanny closed with no grace kills its worker process (SIGKILL) and, closing, does
        # not start another one.
        closing = [n.close(timeout=0, reason="flexsat-stopped") for n in cluster.workers.values()]
        await asyncio.gather(*closing, return_exceptions=True)

    with contextlib.suppress(Exception):
        cluster.sync(kill_workers)
    for nanny in list(cluster.workers.values()):  # any the nannies could not end
        pid = getattr(nanny, "pid", None)
        if pid:
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)
    if client is not None:
        with contextlib.suppress(Exception):
            client.close(timeout=1)
    with contextlib.suppress(Exception):
        cluster.close(timeout=1)


@contextlib.contextmanager
def _silenced(name: str) -> Iterator[None]:
    logger = logging.getLogger(name)
    level = logger.level
    logger.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        logger.setLevel(level)


@contextlib.contextmanager
def _signals_blocked() -> Iterator[None]:
    """SIGINT and SIGTERM blocked in this thread (and in the threads and processes it starts);
    one that arrives meanwhile is delivered when they are unblocked, or to another thread."""
    wanted = {signal.SIGINT, signal.SIGTERM}
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, wanted)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _start_resource_tracker_quietly() -> None:
    """Start multiprocessing's resource tracker (if it is not running) with its stderr on
    ``/dev/null``: it inherits file descriptor 2, briefly pointed there."""
    from multiprocessing import resource_tracker

    saved = os.dup(2)
    try:
        null = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(null, 2)
        finally:
            os.close(null)
        resource_tracker.ensure_running()
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def _run_local(path: Path, run: MonteCarloRun, plan: StepPlan, todo, on_done: Callable) -> None:
    """The chunks `todo` in this process, as a pipeline: while one chunk is integrated (XLA
    runs without the GIL), a helper thread builds the next chunk's models and another writes
    the finished one to the store. Whatever happens (an error, Ctrl-C), every chunk computed
    is written and marked before this returns or raises."""
    from concurrent.futures import ThreadPoolExecutor

    def save(chunk, data):
        _save(path, run, chunk, data)
        on_done(chunk, data)

    with (
        ThreadPoolExecutor(1, thread_name_prefix="flexsat-mc-inputs") as inputs_pool,
        ThreadPoolExecutor(1, thread_name_prefix="flexsat-mc-store") as store_pool,
    ):
        writes = []
        try:
            upcoming = inputs_pool.submit(_chunk_inputs, run, todo[0]) if todo else None
            for i, chunk in enumerate(todo):
                inputs = upcoming.result()
                if i + 1 < len(todo):
                    upcoming = inputs_pool.submit(_chunk_inputs, run, todo[i + 1])
                data = _compute_chunk(run, plan, inputs)
                writes.append(store_pool.submit(save, chunk, data))
                # At most one write in flight: a failing store stops the run at once.
                while len(writes) > 1:
                    writes.pop(0).result()
        finally:
            for w in writes:
                w.result()
