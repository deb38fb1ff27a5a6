"""Watching a long integration from the host: the step budget and the share of the run done.

``simulate`` integrates in segments of a thousand steps or so, each a call of one compiled
program (``_segments._segment``) that resumes where the last stopped. Between two segments the
host, a ``HostMonitor``,

- projects the run's step count from its recent rate of steps per true anomaly (on an elliptic
  orbit steps crowd where the orbit turns fastest) and what is left of the run, and stops it
  early when it cannot finish within ``max_steps`` (``BudgetError``);
- reports the share of the run done (``_progress.Reporter``, in percent) when progress is wanted.

Python's signal handlers run between segments too, so a Ctrl-C or SIGTERM stops the run within
one segment (tens of milliseconds) with the handler's exception (``KeyboardInterrupt``). The
compiled program has no host callback: the persistent compilation cache can keep it.
"""

from __future__ import annotations

import math
from collections.abc import Callable

# A run is judged only once it has used this share of its budget (and at least MIN_STEPS
# steps), and stopped only if its projection exceeds the budget by BUDGET_MARGIN: a run whose
# steps crowd at its start (booms excited at t = 0) projects high early, and must not be
# stopped when it would have finished.
BUDGET_SHARE, MIN_STEPS, BUDGET_MARGIN = 0.05, 2000, 3.0


class BudgetError(RuntimeError):
    """The integration cannot finish within its step budget (``max_steps``)."""


class HostMonitor:
    """The host side of one run integrated in segments; a context manager that closes the bar.

    **Arguments:**

    - `duration_s`: the run's length; `max_steps`: its step budget.
    - `anomaly_fraction`: maps the fraction of the run's time done to the fraction of its
      true-anomaly sweep done (the identity on a circular orbit).
    - `report`: a percent ``Reporter`` (``_progress``) to update, or None.
    """

    def __init__(
        self,
        duration_s: float,
        max_steps: int,
        anomaly_fraction: Callable[[float], float] | None = None,
        report=None,
    ):
        self.duration_s = float(duration_s)
        self.max_steps = int(max_steps)
        self.anomaly_fraction = anomaly_fraction or (lambda p: p)
        self.report = report
        self._history: list[tuple[int, float]] = []
        self.calls = 0

    def check(self, progress: float, steps: int) -> None:
        """Called after each segment (`progress`: the share of the run's time done, `steps`:
        the steps taken); raises ``BudgetError`` to end the run."""
        self.calls += 1
        if self.report is not None:
            self.report.update(100.0 * progress)
        self._check_budget(progress, steps)

    def __enter__(self) -> HostMonitor:
        return self

    def __exit__(self, *exc) -> None:
        if self.report is not None:
            self.report.close()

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
            raise BudgetError(
                f"the run cannot finish within simulation.max_steps = {self.max_steps}: "
                f"{steps} steps took it to t = {t:.4g} s of {self.duration_s:.4g} s, which "
                f"projects to about {projected:.2g} steps (raise simulation.max_steps, shorten "
                "the run, or loosen rtol/atol)"
            )


__all__ = ["BudgetError", "HostMonitor"]
