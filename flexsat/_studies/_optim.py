"""The optimizer plumbing shared by ``fit`` and ``design``: optax optimizers by name and one
update step (L-BFGS takes the value and the value function along with the gradient)."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import optax


@functools.cache
def optimizer_by_name(name: str, learning_rate: float):
    if name == "lbfgs":
        return optax.lbfgs()
    if name == "adam":
        return optax.adam(learning_rate)
    raise ValueError(f"optimizer = {name!r}: must be 'lbfgs' or 'adam'")


def init_state(opt, z):
    """The optimizer's initial state with every leaf strongly typed.

    optax's L-BFGS starts with weakly typed scalars (count, value, line-search state) that its
    first update returns strongly typed; a jitted step taking the initial state would then be
    traced and compiled a second time on its second call. A compile of the fit's or the design's
    step (a gradient through a whole solve) takes tens of seconds, so the state is made strong
    from the start.
    """
    return jax.tree.map(lambda x: jnp.asarray(x, dtype=jnp.result_type(x)), opt.init(z))


def optimizer_step(opt, z, state, f, is_lbfgs):
    """One optax update of z on the scalar function f (L-BFGS needs value and value_fn too)."""
    if is_lbfgs:
        value, grad = optax.value_and_grad_from_state(f)(z, state=state)
        updates, state = opt.update(grad, state, z, value=value, grad=grad, value_fn=f)
    else:
        value, grad = jax.value_and_grad(f)(z)
        updates, state = opt.update(grad, state, z)
    return optax.apply_updates(z, updates), state, value, grad
