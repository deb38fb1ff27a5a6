"""Where a run's chunks are computed: in this process (a pipeline of inputs, integration and
store writes) or on a Dask cluster. Either way the results are written by this process, under
the store's lock.

Dask pickles a task's function by its module path: ``_dask_task`` and ``_dask_plan`` stay
module-level functions of this module.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import jax

from ._build import MonteCarloRun
from ._chunks import _chunk_inputs, _compute_chunk
from ._layout import _fingerprint, _save
from ._plan import StepPlan, run_chunk, step_plan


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
    for fut in futures:
        chunk, data = fut.result()
        fut.release()
        _save(path, run, chunk, data)
        on_done(chunk, data)
        if pending:
            futures.add(submit(pending.pop(0)))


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
