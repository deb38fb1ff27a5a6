"""Shared test helpers: small satellites, tolerances, finite differences."""

import jax
import jax.numpy as jnp
import numpy as np

import flexsat as fs


def default_like(
    n_modes=2, mount_angle=0.0, log_decrement=0.0, mode_shape="clamped_free_tip", **kw
):
    """The built-in default satellite's physics, with overrides."""
    hub = fs.Hub(kw.pop("hub_mass", 100.0), kw.pop("inertia", [10.0, 12.0, 8.0]))
    booms = fs.Booms(
        length=kw.pop("length", 15.0),
        mass=kw.pop("boom_mass", 0.3),
        tip_mass=kw.pop("tip_mass", 5.0),
        bending_stiffness=kw.pop("EJ", 5.0),
        mount_angle=mount_angle,
        root_offset=kw.pop("root_offset", [0.0, 0.5]),
        log_decrement=log_decrement,
        n_modes=n_modes,
        mode_shape=mode_shape,
    )
    assert not kw, kw
    return fs.Satellite(hub, booms)


def central_difference(f, x, eps):
    """Central finite difference of scalar f at scalar x."""
    return (f(x + eps) - f(x - eps)) / (2 * eps)


def rel_err(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def tree_allclose(x, y, rtol=1e-10, atol=0.0):
    lx, ly = jax.tree_util.tree_leaves(x), jax.tree_util.tree_leaves(y)
    return len(lx) == len(ly) and all(
        np.allclose(np.asarray(a), np.asarray(b), rtol=rtol, atol=atol) for a, b in zip(lx, ly)
    )


__all__ = ["central_difference", "default_like", "jnp", "rel_err", "tree_allclose"]
