"""The optimizer plumbing of fit and design: one compilation of the jitted step for the whole
run (a compile of the real step, a gradient through a solve, takes tens of seconds)."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

from flexsat._studies._optim import init_state, optimizer_by_name, optimizer_step


@pytest.mark.parametrize("name", ["lbfgs", "adam"])
def test_step_is_traced_once_and_minimizes(name):
    """Ten iterations of a jitted step trace it once (L-BFGS's initial state is weakly typed,
    its updated state is not), and reach the minimum of a quadratic at z = (1, -2)."""
    opt = optimizer_by_name(name, 0.3)
    is_lbfgs = name == "lbfgs"

    def f(z):
        return jnp.sum(jnp.array([1.0, 3.0]) * (z - jnp.array([1.0, -2.0])) ** 2)

    @eqx.filter_jit
    @eqx.debug.assert_max_traces(max_traces=1)
    def step(z, state):
        return optimizer_step(opt, z, state, f, is_lbfgs)

    z = jnp.zeros(2)
    state = init_state(opt, z)
    for _ in range(10 if is_lbfgs else 200):
        z, state, value, grad = step(z, state)
    np.testing.assert_allclose(z, [1.0, -2.0], atol=1e-3 if is_lbfgs else 2e-2)
