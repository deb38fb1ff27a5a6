"""``simulate``'s integration in segments: each a call of one compiled program that resumes exactly
where the last stopped, with the host (``_monitor.HostMonitor``) between segments.
"""

from __future__ import annotations

import ctypes
import time

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._physics._dynamics import vector_field
from ._diffrax_private import WrapTerm, resumable
from ._problem import _out_of_range_event, _problem
from ._settings import SolverSettings
from ._stop_points import reached as at_stop_point, register


# ``simulate`` integrates in segments of at most this many steps, each a call of one compiled
# program that resumes exactly where the last stopped (solver, controller and jump states, the
# step it was about to take). Between segments the host updates the progress bar, projects the
# step budget and lets Python's signal handlers run (a Ctrl-C stops the run within a segment,
# tens of milliseconds); the program has no host callback, so the persistent compilation cache
# can keep it.
SEGMENT_STEPS = 1000

# A run of more saves than this gives each segment a window of saves, from the first not yet
# made, instead of all of them: the program's save buffers are the window's size however long
# the run (and one compiled program serves every run length). A segment whose steps pass the
# window's end (more saves in ``SEGMENT_STEPS`` steps than the window holds) is run again from
# its start with a window at least twice the saves it passed (a power of two times this; a
# new program), kept for the run's later segments.
SAVE_WINDOW = 16384

STARTING = register("simulate.starting", "simulate: before its integration is compiled and started")
SEGMENT_DONE = register(
    "simulate.segment_done", "simulate: a segment of the integration done and more to come"
)


def _controller(settings: SolverSettings):
    return resumable(settings.stepsize_controller())


@eqx.filter_jit
def _start_segments(sat, orbit, ic, t1, settings: SolverSettings, torque_law, loads):
    """Everything the segments share, and the state of the first: `(params, linear, minors0,
    y0, state)`; `state` = (solver state, controller state, made_jump)."""
    params, y0, linear, minors0 = _problem(sat, orbit, ic, settings, torque_law, loads)
    # As ``diffeqsolve`` initialises: the term wrapped for the direction of time (the first
    # step's selection differs without it), so that a run in segments takes ``solve``'s steps.
    term = WrapTerm(diffrax.ODETerm(vector_field), jnp.asarray(1))
    solver = settings.diffrax_solver(linear)
    dt0 = t1 / settings.fixed_steps if settings.fixed_steps else None
    tnext, controller_state = _controller(settings).init(
        term, 0.0, t1, y0, dt0, params, solver.func, solver.error_order(term)
    )
    solver_state = solver.init(term, 0.0, jnp.minimum(tnext, t1), y0, params)
    return params, linear, minors0, y0, (solver_state, controller_state, jnp.asarray(False))


@eqx.filter_jit
def _segment(
    params, linear, minors0, ts, t_end, settings: SolverSettings, t0, y0, state, steps: int
):
    """At most `steps` steps from (`t0`, `y0`, `state`) towards `t_end` (the run's end): the
    values at the save times `ts` reached (the others ``inf``; those before `t0` are not
    meaningful), the time and state reached, the next state, the result code and the step
    counts. `ts` is every save of the run or a window of them (``SAVE_WINDOW``); the steps are
    the same either way."""
    solver_state, controller_state, made_jump = state
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(vector_field),
        settings.diffrax_solver(linear),
        t0=t0,
        t1=t_end,
        dt0=controller_state[1] - t0,
        y0=y0,
        args=params,
        # Every accepted step is saved too (at most `steps` states): the last is where the
        # next segment starts (a save at ``t1`` is not made when `steps` run out).
        saveat=diffrax.SaveAt(
            subs=[
                diffrax.SubSaveAt(ts=jnp.clip(ts, t0, t_end)),
                diffrax.SubSaveAt(steps=True),
            ],
            solver_state=True,
            controller_state=True,
            made_jump=True,
        ),
        stepsize_controller=_controller(settings),
        max_steps=steps,
        throw=False,
        event=_out_of_range_event(params, minors0),
        solver_state=solver_state,
        controller_state=controller_state,
        made_jump=made_jump,
    )
    state = (sol.solver_state, sol.controller_state, sol.made_jump)
    accepted = sol.stats["num_accepted_steps"]
    counts = jnp.stack([sol.stats["num_steps"], accepted, sol.stats["num_rejected_steps"]])
    last = jnp.maximum(accepted - 1, 0)
    t1 = jnp.where(accepted > 0, sol.ts[1][last], t0)
    y1 = jnp.where(accepted > 0, sol.ys[1][last], y0)
    return sol.ys[0], t1, y1, state, sol.result, counts


def _segment_sizes(budget: int, fixed: bool):
    """The static step counts of the segments of a run with this step budget: equal ones of at
    most ``SEGMENT_STEPS`` (an adaptive run's last may be shorter, so that the budget is kept
    to the step; a fixed-step run ends by itself within its budget)."""
    if fixed:
        n = -(-budget // SEGMENT_STEPS)
        size = -(-budget // n)
        return [size] * n
    size = min(SEGMENT_STEPS, budget)
    sizes = [size] * (budget // size)
    if budget % size:
        sizes.append(budget % size)
    return sizes


def _return_freed_memory() -> None:
    """Give the memory freed on the C heap (the segments' save buffers, XLA's compilation
    workspace) back to the operating system, where the C library can (glibc's ``malloc_trim``):
    the outputs built next then raise the process's peak by their own size, not on top of
    memory it no longer uses. Nothing happens elsewhere."""
    try:
        trim = ctypes.CDLL(None).malloc_trim
    except (AttributeError, OSError):
        return
    trim(0)


def _save_window(ts, done: int, window: int):
    """The index of the first save of a segment's window and the window's save times (device):
    every save if `window` is all of them, else `window` of them from save `done` (or the last
    `window`: those before `done`, made already, are ignored)."""
    if window >= len(ts):
        return 0, jnp.asarray(ts, float)
    first = min(done, len(ts) - window)
    return first, jnp.asarray(ts[first : first + window], float)


def _integrate_in_segments(sat, orbit, ic, ts, settings, torque_law, loads, host):
    """``_solve``'s `(ys, result, counts)` for ``simulate``, one segment at a time, `host`
    (``HostMonitor``) called between segments."""
    at_stop_point(STARTING)
    duration = float(ts[-1])
    fixed = bool(settings.fixed_steps)
    budget = settings.fixed_steps + 1 if fixed else settings.max_steps
    # The duration as an array: a Python float would be a static argument of the jitted start
    # (a new compile for every run length).
    params, linear, minors0, y, state = _start_segments(
        sat, orbit, ic, jnp.asarray(duration, float), settings, torque_law, loads
    )
    # Leaves the jitted start returns as Python constants (made_jump) become arrays, as the
    # segments return them: the first segment then shares the others' compiled program.
    state = jax.tree_util.tree_map(jnp.asarray, state)
    window = SAVE_WINDOW if len(ts) > SAVE_WINDOW else len(ts)
    t_end = jnp.asarray(duration, float)
    ys = np.full((len(ts), y.shape[0]), np.inf)
    counts = np.zeros(3, np.int64)
    t, done = jnp.asarray(0.0, float), 0  # not weakly typed: the next segments get the same
    result = diffrax.RESULTS.max_steps_reached
    report, start = host.report, time.perf_counter()
    if report is not None:
        report.stage("compiling")
    for k, size in enumerate(_segment_sizes(budget, fixed)):
        begin = (t, y, state)
        while True:
            first, saves = _save_window(ts, done, window)
            seg_ys, t, y, state, result, seg_counts = _segment(
                params, linear, minors0, saves, t_end, settings, *begin, size
            )
            t_reached = float(t)
            reached = int(np.searchsorted(ts, t_reached, side="right"))
            if result == diffrax.RESULTS.successful:
                reached = len(ts)
            if reached - first <= window:
                break
            # More saves in these steps than the window holds: again, in a larger window.
            grow = int(np.ceil(np.log2(2 * (reached - first) / window)))
            window = min(len(ts), window * 2**grow)
        if report is not None and k == 0:
            report.stage(None)
            report.note(
                "compiled (or loaded) and started the integration in "
                f"{time.perf_counter() - start:.1f} s"
            )
        counts += np.asarray(seg_counts)
        ys[done:reached] = np.asarray(seg_ys)[done - first : reached - first]
        done = reached
        host.check(t_reached / duration, int(counts[0]))
        if result != diffrax.RESULTS.max_steps_reached:
            break
        at_stop_point(SEGMENT_DONE)
    _return_freed_memory()
    return ys, result, counts


__all__ = ["SAVE_WINDOW", "SEGMENT_STEPS"]
