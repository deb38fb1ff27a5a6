"""Computing a chunk: its inputs (drawn values, stacked models), one call of the compiled chunk
program (``flexsat._studies._montecarlo_kernel``), the adaptive re-integration of the samples
harder than the step plan's probe, and the summaries and coarse series that leave the program.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ..._numerics._settings import resolve_settings
from ..._studies._montecarlo_kernel import (
    CODE_INVALID,
    SUMMARIES,
    failure_text,
    solve_batch,
    summarise_batch,
)
from ._build import MonteCarloRun, _chunk_models

REDO_BATCH = 4  # samples per batch of the adaptive re-integration


def _chunk_inputs(run: MonteCarloRun, chunk: int):
    """The host-side work of a chunk: its drawn values and stacked models (see ``_chunk_models``)."""
    start, stop = run.chunk_range(chunk)
    n = stop - start
    values = run.settings.draw(run.nominal, np.arange(start, stop))
    return n, values, *_chunk_models(run, values, n)


def _solve_chunk(run: MonteCarloRun, models, fixed_steps: int = 0, solver: str | None = None):
    """``solve_batch`` of a chunk's (stacked or shared) `models` with the study's settings,
    `fixed_steps` equal steps (0: adaptive) and optionally another `solver`."""
    cfg = run.config
    settings = resolve_settings(cfg.settings, fixed_steps=fixed_steps, solver=solver)
    return solve_batch(
        *models, jnp.asarray(run.ts), settings, run.shared_models, cfg.torque_law, cfg.loads
    )


def _take(tree, rows, stacked: bool):
    """Rows `rows` of a stacked model (a shared one as it is)."""
    return jax.tree.map(lambda x: x[rows], tree) if stacked else tree


def _adaptive_rows(run: MonteCarloRun, models, rows):
    """`rows` of a chunk integrated with adaptive steps, in batches of ``REDO_BATCH`` (a second,
    smaller compiled program: a batch costs as much as its slowest sample times its width)."""
    shared = run.shared_models
    sats, orbits, ics = models
    width = min(REDO_BATCH, run.settings.chunk_size)
    out = []
    for k in range(0, len(rows), width):
        group = list(rows[k : k + width])
        group += [group[-1]] * (width - len(group))
        idx = np.asarray(group)
        group_models = (
            _take(sats, idx, not shared[0]),
            _take(orbits, idx, not shared[1]),
            _take(ics, idx, True),
        )
        res = _solve_chunk(run, group_models)
        out.append([np.asarray(r)[: min(width, len(rows) - k)] for r in res])
    return [np.concatenate(parts) for parts in zip(*out)]


def _compute_chunk(run: MonteCarloRun, plan, inputs) -> dict[str, np.ndarray]:
    """A chunk's results (name -> array over its samples) from its `inputs` (``_chunk_inputs``)
    under the study's `plan` (a ``StepPlan``: ``_plan``, which builds on this module)."""
    n, values, models, invalid = inputs
    sats, _, ics = models
    settings, ts, shared = run.settings, jnp.asarray(run.ts), run.shared_models
    ys, code, steps, ratio = _solve_chunk(run, models, plan.fixed_steps)
    if plan.fixed_steps:
        # Samples harder to integrate than the probe (or failed under fixed steps): again,
        # with adaptive steps.
        redo = np.array(~(ratio <= plan.error_ratio_limit) | (code != 0))
        redo[n:] = False
        redo[list(invalid)] = False
        rows = np.flatnonzero(redo)
        if len(rows):
            ys_a, code_a, steps_a, _ = _adaptive_rows(run, models, rows)
            ys = jnp.asarray(ys).at[rows].set(ys_a)
            code = jnp.asarray(code).at[rows].set(code_a)
            steps = jnp.asarray(steps).at[rows].set(steps_a)
    summaries, series = summarise_batch(
        sats,
        ics,
        ys,
        code,
        ts,
        jnp.asarray(run.series_index),
        jnp.asarray(run.final_mask),
        float(settings.capture_threshold),
        shared[0],
    )
    del ys
    out = {name: np.array(v[:n]) for name, v in summaries.items()}
    out["num_steps"] = np.array(steps[:n])
    out["result"] = out["result"].astype(np.int16)
    out["num_steps"] = out["num_steps"].astype(np.int64)
    failure = np.array(
        [
            failure_text(int(c), float(t), float(run.ts[-1]))
            for c, t in zip(out["result"], out["t_reached"])
        ],
        dtype=object,
    )
    for k, reason in invalid.items():
        out["result"][k] = CODE_INVALID
        out["captured"][k] = False
        out["num_steps"][k] = 0
        failure[k] = f"invalid_parameters: {reason}"
        for name in SUMMARIES:
            out[name][k] = np.nan
    out["failure"] = failure.astype(str)
    # The coarse series, when the study keeps any (``series_saves = 0``: summaries only).
    for name, v in series.items() if len(run.series_index) else ():
        v = np.array(v[:n])
        v[list(invalid)] = np.nan
        out[name] = v
    for path, v in values.items():
        out[path] = v
    return out
