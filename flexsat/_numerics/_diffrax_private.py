"""Every use of diffrax beyond its public API, in one place.

flexsat integrates a long run in segments (``_simulate.simulate``): one compiled program takes
at most ``SEGMENT_STEPS`` steps and hands back the solver, controller and jump states, so that
the next call resumes exactly where the last one stopped. diffrax has no public API for this,
so it is built here from two things diffrax does not promise to keep:

- ``WrapTerm`` (``diffrax._term``, private): ``diffeqsolve`` wraps the term for the direction of
  time before it initialises the solver and the controller; the first segment does the same so
  that its first step is the one ``solve`` takes;
- the step-size controller protocol: ``resumable`` wraps a controller in a subclass of the
  public ``AbstractStepSizeController`` / ``AbstractAdaptiveStepSizeController`` that calls the
  inner controller's ``wrap``, ``init`` and ``adapt_step_size`` with diffrax's internal
  argument lists (``init(terms, t0, t1, y0, dt0, args, func, error_order)``), which change
  between diffrax releases, and remembers the end of the step it proposes next.

pyproject.toml bounds diffrax to the tested releases (``TESTED_DIFFRAX``), and
``tests/numerics/test_diffrax_private.py`` fails with a clear message when the installed
diffrax lies outside them or the names used here are gone. Everything else in flexsat uses
diffrax's public API only.
"""

from __future__ import annotations

import diffrax
import jax.numpy as jnp
from diffrax._term import WrapTerm

# The diffrax releases this module was tested with: ``>= lower, < upper`` (pyproject.toml).
TESTED_DIFFRAX = ("0.6", "0.8")

__all__ = ["TESTED_DIFFRAX", "WrapTerm", "resumable"]


def resumable(controller):
    """`controller`, also remembering the end of the step it proposes next (the loop state
    holds it, not the controller's state): a new segment starts with that very step."""
    cls = (
        _ResumableAdaptive
        if isinstance(controller, diffrax.AbstractAdaptiveStepSizeController)
        else _Resumable
    )
    return cls(controller)


class _Resumable(diffrax.AbstractStepSizeController):
    inner: diffrax.AbstractStepSizeController

    def wrap(self, direction):
        return type(self)(self.inner.wrap(direction))

    def init(self, terms, t0, t1, y0, dt0, args, func, error_order):
        tnext, state = self.inner.init(terms, t0, t1, y0, dt0, args, func, error_order)
        return tnext, (state, jnp.asarray(tnext, float))

    def adapt_step_size(self, t0, t1, y0, y1_candidate, args, y_error, error_order, state):
        keep, t0_next, t1_next, jump, inner, result = self.inner.adapt_step_size(
            t0, t1, y0, y1_candidate, args, y_error, error_order, state[0]
        )
        return keep, t0_next, t1_next, jump, (inner, jnp.asarray(t1_next, float)), result


class _ResumableAdaptive(_Resumable, diffrax.AbstractAdaptiveStepSizeController):
    inner: diffrax.AbstractAdaptiveStepSizeController

    @property
    def rtol(self):
        return self.inner.rtol

    @property
    def atol(self):
        return self.inner.atol

    @property
    def norm(self):
        return self.inner.norm
