"""Running (or resuming) a Monte Carlo study into its store: ``monte_carlo``, which takes the
store's lock, checks and repairs an existing store, chooses the step plan, computes the chunks
not yet done on the chosen executor and shows their progress (``_numerics._progress``: a bar
on a terminal, lines elsewhere).
"""

from __future__ import annotations

import contextlib
from pathlib import Path

import numpy as np

from ..._numerics._progress import reporter
from ..._physics._checks import require_x64
from .. import _store
from ._build import prepare
from ._executors import _dask_plan, _run_dask, _run_local, dask_client
from ._layout import _check_store, _create_store, _repair
from ._open import open_monte_carlo
from ._plan import StepPlan, _step_mode, step_plan


def monte_carlo(
    config,
    store: str | Path,
    *,
    scheduler: str | None = None,
    client=None,
    workers: int | None = None,
    progress: bool = False,
    overwrite: bool = False,
):
    """Run (or resume) a Monte Carlo dispersion study into a Zarr store.

    **Arguments:**

    - `config`: a ``flexsat.config.Config`` with a ``[montecarlo]`` table, or its TOML text.
    - `store`: the store's directory (created; if it holds this same run, the run resumes: the
      store is verified first, a damaged chunk is recomputed and lost array metadata rebuilt,
      with a warning, and only the chunks not yet marked done are computed). The run holds
      the store's lock throughout: a second run on the same store fails at once. What runs
      killed on this store left beside it (temporary folders, a stale creation lock) is
      removed, with a warning.
    - `scheduler`: address of a Dask distributed scheduler (``tcp://host:8786``), or
    - `client`: a ``distributed.Client`` to use, or
    - `workers`: run on a local pool of this many worker processes (a Dask ``LocalCluster``);
      none of the three: run in this process.
    - `progress`: ``True`` for progress on stderr (samples done and failed: a bar on a terminal,
      else a line per chunk), or a callable taking each line.
    - `overwrite`: discard an existing store of this path first (renamed aside in one rename,
      then removed: a stop leaves the old store whole or none).

    **Returns:** the store as an ``xarray.Dataset`` (``open_monte_carlo``).

    **Raises:** ``ValueError`` for an invalid configuration, a store of another run (or of an
    older format), a store in use by another process, a store damaged beyond repair (its root
    metadata), or 32-bit JAX in this process (in-process runs need
    ``jax.config.update("jax_enable_x64", True)``).
    """
    local = scheduler is None and client is None and workers is None
    if local:  # the workers of a cluster enable 64-bit JAX themselves
        require_x64("monte_carlo")
    config_toml = config if isinstance(config, str) else config.to_toml()
    run = prepare(config_toml)
    path = Path(store)

    def execute(cl, attrs, lock, report) -> None:
        say = report.note if report is not None else None
        plan = None if attrs is None else StepPlan.from_attrs(attrs)
        if plan is None:
            if progress and _step_mode(run) == "fixed":
                say("choosing the fixed step from the first chunk ...")
            if cl is None:
                plan = step_plan(config_toml)
            else:
                plan = cl.submit(_dask_plan, config_toml, pure=False).result()
            if progress and plan.note:
                say(plan.note)
            if progress and plan.fixed_steps:
                say(
                    f"step plan: {plan.fixed_steps} fixed steps per run (first chunk: median "
                    f"{plan.probe_adaptive_steps} adaptive steps, differences "
                    f"{plan.probe_angle_difference_rad:.1e} rad, "
                    f"{100 * plan.probe_tip_difference:.2g}% of the tip deflection)"
                )
        if attrs is None:
            _create_store(path, run, config_toml, plan, lock)
        done = _store.done_chunks(path)
        todo = [c for c in range(run.n_chunks) if c not in done]
        already = sum(run.chunk_range(c)[1] - run.chunk_range(c)[0] for c in done)
        total, counts = run.settings.samples, {"done": already, "failed": 0}
        if report is not None and already:
            report.update(already, f"{already} of {total} samples done before")

        def on_done(chunk, data):
            start, stop = run.chunk_range(chunk)
            counts["failed"] += int(np.count_nonzero(data["result"] != 0))
            counts["done"] += stop - start
            if report is not None:
                text = f"{counts['done']} of {total} samples, {counts['failed']} failed"
                report.update(counts["done"], text)

        if cl is None:
            _run_local(path, run, plan, todo, on_done)
        else:
            _run_dask(cl, path, run, config_toml, plan, todo, on_done)

    # One writer at a time, for the whole run; the Dask paths write from this process too
    # (workers only compute), so this lock covers them.
    with contextlib.ExitStack() as stack, _store.WriterLock(path) as lock:
        attrs = _check_store(path, config_toml, overwrite, lock)
        if attrs is not None:
            _repair(path, run)
        report = reporter(progress, "monte carlo", total=run.settings.samples, unit="sample")
        if report is not None:
            stack.enter_context(report)
        if local:
            execute(None, attrs, lock, report)
        elif client is not None:
            execute(client, attrs, lock, report)
        else:
            with dask_client(scheduler, workers) as cl:
                execute(cl, attrs, lock, report)
    return open_monte_carlo(path)


__all__ = ["monte_carlo"]
