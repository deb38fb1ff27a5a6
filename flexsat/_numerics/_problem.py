"""One integration's pieces, shared by ``solve`` and the segmented ``simulate``: its arguments,
start and linear part (``_problem``), and the model's range: the event that stops a run whose
boom deformation leaves the range of the second-order model (its mass matrix near losing positive
definiteness, judged by the leading minors of the attitude Schur complement) or whose state stops
being finite.
"""

from __future__ import annotations

import diffrax
import jax
import jax.numpy as jnp

from .._physics._coefficients import Coefficients, coefficients
from .._physics._dynamics import (
    Params,
    loads_initial_aux,
    schur_complement,
    torque_law_or_none,
    vector_field,
)
from .._physics._initial import InitialConditions, initial_state
from ._exponential import linear_part
from ._settings import EXPONENTIAL_SOLVERS, SolverSettings


def _problem(sat, orbit, ic, settings: SolverSettings, torque_law, loads, fused=False):
    """The pieces of one integration: its arguments, start, linear part and range event."""
    coeffs = coefficients(sat)
    params = Params(coeffs, orbit, torque_law_or_none(torque_law), loads)
    aux0 = loads_initial_aux(loads, coeffs, orbit)
    y0 = jnp.concatenate([initial_state(sat, orbit, ic), aux0])
    linear = None
    if settings.solver in EXPONENTIAL_SOLVERS:
        # The linear part about the nominal attitude, undeformed booms at rest.
        nominal = initial_state(sat, orbit, InitialConditions(orientation=ic.orientation))
        linear = linear_part(vector_field, 0.0, jnp.concatenate([nominal, aux0]), params, fused)
    minors0 = _leading_minors(schur_complement(coeffs, jnp.zeros(coeffs.n_coordinates)))
    return params, y0, linear, minors0


def _out_of_range_event(params, minors0):
    def out_of_range(t, y, args, **kwargs):
        # Stop before the second-order model's mass matrix stops being positive definite
        # (deformation too large for it) or the state stops being finite; ``simulate`` explains
        # which.
        coeffs = params.coeffs
        q = y[7 : 7 + coeffs.n_coordinates]
        margin = _model_margin(coeffs, q, minors0)
        return (margin < MODEL_MARGIN) | ~jnp.all(jnp.isfinite(y))

    return diffrax.Event(out_of_range)


# The model is judged out of its range where a leading minor of the Schur complement falls
# below this share of its value for undeformed booms.
MODEL_MARGIN = 1e-6


def _leading_minors(s):
    """The three leading principal minors of a 3x3 matrix."""
    return jnp.stack([s[0, 0], s[0, 0] * s[1, 1] - s[0, 1] * s[1, 0], s[0] @ jnp.cross(s[1], s[2])])


def _model_margin(coeffs: Coefficients, q, minors0):
    """How far M(q) is from losing positive definiteness: the smallest leading principal minor of
    the attitude Schur complement S(q) = Theta - G A^-1 G^T relative to its value at q = 0
    (`minors0`). M(q) is positive definite iff S(q) is (A is), iff all three minors are > 0
    (Sylvester's criterion): the determinant alone can be positive with two negative
    eigenvalues, far outside the model's range."""
    return jnp.min(_leading_minors(schur_complement(coeffs, q)) / minors0)


@jax.jit
def _start_margin(coeffs: Coefficients, q):
    zeros = jnp.zeros_like(q)
    return _model_margin(coeffs, q, _leading_minors(schur_complement(coeffs, zeros)))


__all__ = ["MODEL_MARGIN"]
