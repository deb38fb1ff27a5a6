"""Watching a long integration from the host: Ctrl-C, SIGTERM, the step budget and a progress bar.

An integration runs inside one compiled XLA program, where Python's signal handlers cannot run:
without help a Ctrl-C is noticed only when the whole run has finished. ``RunMonitor`` is a
diffrax progress meter whose every ``every``-th step calls back to the host (one callback per
``every`` steps, a few microseconds each). The host side, a ``HostMonitor`` registered for the
run,

- polls a wake-up socket that receives the number of every signal the process gets
  (``signal.set_wakeup_fd``, written by the C-level handler even while Python waits for XLA), and
  stops the run on SIGINT or SIGTERM;
- projects the run's step count from its recent rate of steps per true anomaly (on an elliptic
  orbit steps crowd where the orbit turns fastest) and what is left of the run, and stops it
  early when it cannot finish within ``max_steps``;
- updates a tqdm bar when one is wanted.

Stopping raises an exception inside the callback, which aborts the XLA program; ``monitored``
turns that back into the host's reason: ``KeyboardInterrupt`` (or whatever the process's signal
handler raises) or ``BudgetError``.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import math
import signal
import socket
import threading
from collections.abc import Callable, Iterator

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from diffrax import AbstractProgressMeter
from jax.experimental import io_callback

from ._interrupts import Terminated

# A run is judged only once it has used this share of its budget (and at least MIN_STEPS
# steps), and stopped only if its projection exceeds the budget by BUDGET_MARGIN: a run whose
# steps crowd at its start (booms excited at t = 0) projects high early, and must not be
# stopped when it would have finished.
BUDGET_SHARE, MIN_STEPS, BUDGET_MARGIN = 0.05, 2000, 3.0


class BudgetError(RuntimeError):
    """The integration cannot finish within its step budget (``max_steps``)."""


class _Stop(Exception):
    """Raised inside the host callback to abort the compiled run (the reason is on the host)."""


class HostMonitor:
    """The host side of one monitored run.

    **Arguments:**

    - `duration_s`: the run's length; `max_steps`: its step budget.
    - `anomaly_fraction`: maps the fraction of the run's time done to the fraction of its
      true-anomaly sweep done (the identity on a circular orbit).
    - `bar`: a tqdm bar (total 100) to update, or None.
    """

    def __init__(
        self,
        duration_s: float,
        max_steps: int,
        anomaly_fraction: Callable[[float], float] | None = None,
        bar=None,
    ):
        self.duration_s = float(duration_s)
        self.max_steps = int(max_steps)
        self.anomaly_fraction = anomaly_fraction or (lambda p: p)
        self.bar = bar
        self.error: BaseException | None = None
        self._wakeup: socket.socket | None = None
        self._history: list[tuple[int, float]] = []

    def check(self, progress: float, steps: int) -> None:
        """Called every few steps from the compiled run; raises ``_Stop`` to end it."""
        try:
            self._poll_signals()
            if self.bar is not None:
                self.bar.n = round(100.0 * progress, 2)
                self.bar.refresh()
            self._check_budget(progress, steps)
        except _Stop:
            raise
        except BaseException as err:  # a signal handler that ran here (KeyboardInterrupt ...)
            self.error = err
            raise _Stop() from None

    def _poll_signals(self) -> None:
        if self._wakeup is None:
            return
        try:
            data = self._wakeup.recv(256)
        except (BlockingIOError, InterruptedError):
            return
        for signum in data:
            if signum == signal.SIGINT:
                self.error = KeyboardInterrupt()
            elif signum == signal.SIGTERM:
                self.error = Terminated()
            if self.error is not None:
                raise _Stop()

    def _check_budget(self, progress: float, steps: int) -> None:
        done = self.anomaly_fraction(progress)
        self._history.append((steps, done))
        if steps < max(MIN_STEPS, BUDGET_SHARE * self.max_steps):
            return
        # The recent rate (steps per true anomaly over the last quarter of the steps) times what
        # is left: a run that slows down (tumbling after a perigee pass) projects high, one
        # whose early steps were dense (decaying boom vibration) does not.
        while len(self._history) > 2 and self._history[1][0] <= 0.75 * steps:
            self._history.pop(0)
        old_steps, old_done = self._history[0]
        rate = (steps - old_steps) / (done - old_done) if done > old_done else math.inf
        projected = steps + rate * (1.0 - done) if done < 1.0 else steps
        if projected > BUDGET_MARGIN * self.max_steps:
            t = progress * self.duration_s
            self.error = BudgetError(
                f"the run cannot finish within simulation.max_steps = {self.max_steps}: "
                f"{steps} steps took it to t = {t:.4g} s of {self.duration_s:.4g} s, which "
                f"projects to about {projected:.2g} steps (raise simulation.max_steps, shorten "
                "the run, or loosen rtol/atol)"
            )
            raise _Stop()

    @contextlib.contextmanager
    def watching_signals(self) -> Iterator[None]:
        """Route the process's signals to this monitor for the duration (main thread only; a
        wake-up descriptor someone else set, asyncio's say, is left alone)."""
        if threading.current_thread() is not threading.main_thread():
            yield
            return
        ours, theirs = socket.socketpair()
        ours.setblocking(False)
        theirs.setblocking(False)
        try:
            old = signal.set_wakeup_fd(theirs.fileno(), warn_on_full_buffer=False)
        except ValueError:
            old = None
        if old not in (None, -1):
            signal.set_wakeup_fd(old)  # keep the owner's; we still see handlers run in callbacks
            old = None
            ours.close()
            theirs.close()
            yield
            return
        self._wakeup = ours
        try:
            yield
        finally:
            if old is not None:
                signal.set_wakeup_fd(old)
            self._wakeup = None
            ours.close()
            theirs.close()


_MONITORS: dict[int, HostMonitor] = {}
_IDS = itertools.count(1)
_LOCK = threading.Lock()


def _host_check(monitor_id, progress, steps):
    monitor = _MONITORS.get(int(np.asarray(monitor_id).reshape(-1)[0]))
    if monitor is not None:
        monitor.check(float(np.min(progress)), int(np.max(steps)))
    return np.zeros((), np.int32)


class RunMonitor(AbstractProgressMeter):
    """A diffrax progress meter calling ``HostMonitor.check`` every `every` steps.

    `monitor_id` (an int32 array, traced: a new run needs no new compilation) names the
    ``HostMonitor`` registered by ``monitored``.
    """

    monitor_id: jax.Array
    every: int = eqx.field(static=True, default=500)

    def init(self):
        return jnp.zeros((), jnp.int32)

    def step(self, state, progress):
        def call(_):
            # io_callback: a side effect the compiler keeps (a pure callback whose result
            # only feeds this meter's state would be removed as dead code).
            return io_callback(
                _host_check,
                jax.ShapeDtypeStruct((), jnp.int32),
                self.monitor_id,
                progress,
                state,
                ordered=False,
            )

        token = jax.lax.cond(
            state % self.every == self.every - 1, call, lambda _: jnp.int32(0), None
        )
        return state + 1 + token

    def close(self, state):
        del state


class _QuietCallbackErrors(logging.Filter):
    """jax logs every exception raised in a callback with its traceback; ours are a stop."""

    def filter(self, record: logging.LogRecord) -> bool:
        return "callback" not in record.getMessage()


@contextlib.contextmanager
def monitored(host: HostMonitor) -> Iterator[np.ndarray]:
    """Register `host` for one run; yields the id to give ``RunMonitor``.

    On the way out, a run the host stopped raises the host's reason (``KeyboardInterrupt``,
    ``BudgetError``) instead of XLA's error.
    """
    with _LOCK:
        key = next(_IDS)
        _MONITORS[key] = host
    logger = logging.getLogger("jax._src.callback")
    quiet = _QuietCallbackErrors()
    logger.addFilter(quiet)
    try:
        with host.watching_signals():
            try:
                yield np.asarray(key, np.int32)
            except jax.errors.JaxRuntimeError:
                if host.error is not None:
                    raise host.error from None
                raise
    finally:
        logger.removeFilter(quiet)
        with _LOCK:
            _MONITORS.pop(key, None)
        if host.bar is not None:
            host.bar.close()


__all__ = ["BudgetError", "HostMonitor", "RunMonitor", "Terminated", "monitored"]
