"""Physical parameters of the satellite: the rigid hub and the two identical elastic booms.

Frames (physics notes section 2, seed (2.5)): body axes x1 x2 x3 fixed in the hub, origin at the
hub's centre of mass P. With g the mounting angle and (R2, R1) the root offsets:

- boom 1: root (-R2, 0, +R1), axis e1 = (-sin g, 0, cos g), in-plane t1 = (cos g, 0, sin g);
- boom 2: root (-R2, 0, -R1), axis e2 = (-sin g, 0, -cos g), in-plane t2 = (-cos g, 0, sin g);
- out-of-plane bending of both booms along x2.

g = 0 is a straight dumbbell along x3. All quantities SI (kg, m, N m^2, rad).

Parameters are equinox Modules (pytrees): every array field can be differentiated or vmapped.
Range and shape checks run in ``__check_init__`` whenever the values are concrete (not under a
JAX transformation) and raise a one-line ``ValueError`` naming the field and its allowed range.
They are the one statement of each range: the entry points (``solve``, ``modes``, ...) run
them again on their inputs (``_numerics/_inputs.py``), since ``eqx.tree_at`` bypasses them.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._checks import (
    as_float_array,
    as_optional_float_array,
    check_range,
    check_shape,
    check_that,
)
from ._modes import MODE_SHAPES


class Hub(eqx.Module):
    """The rigid core S0.

    **Arguments:**

    - `mass`: m0 (kg), > 0.
    - `inertia`: principal moments [J1, J2, J3] (kg m^2) about the hub's own centre of mass,
      along the body axes; each > 0 and satisfying the triangle inequality.
    """

    mass: jax.Array = eqx.field(converter=as_float_array)
    inertia: jax.Array = eqx.field(converter=as_float_array)

    def __check_init__(self):
        check_shape("hub.mass", self.mass, _SCALAR, "must be a scalar")
        check_range("hub.mass", self.mass, gt=0)
        check_shape("hub.inertia", self.inertia, ((3,),), "must have 3 entries [J1, J2, J3]")
        check_range("hub.inertia", self.inertia, gt=0)
        check_that(
            lambda xp, j: xp.all(j <= xp.roll(j, -1) + xp.roll(j, -2) * (1 + 1e-12)),
            (self.inertia,),
            lambda j: (
                f"hub.inertia = {j.tolist()}: each moment must be <= the sum of the other two"
            ),
            "hub.inertia is out of range: each moment must be <= the sum of the other two",
        )


_SCALAR = ((),)


# Beyond any use (the assumed-mode series converges in a few modes), and a bound on the arrays a
# model builds (the state alone has 8n + 8 entries): a typo of `modes = 2000000000` is refused
# instead of allocating gigabytes.
MAX_MODES = 100


class Booms(eqx.Module):
    """The two identical elastic stabilizers S1, S2 with tip masses.

    **Arguments:**

    - `length`: L (m), > 0.
    - `mass`: m1, distributed mass of one boom (kg), > 0.
    - `tip_mass`: m2, point mass at each tip (kg), >= 0.
    - `bending_stiffness`: EJ (N m^2), > 0, the same in both bending planes.
    - `mount_angle`: g (rad), in (-pi/2, pi/2].
    - `root_offset`: [R2, R1] (m), the roots at (-R2, 0, +-R1) in body axes; R1 >= 0.
    - `log_decrement`: logarithmic decrement delta of free boom vibration, >= 0: a scalar or one
      per mode (shape (n,)). Damping ratio zeta = delta / sqrt(4 pi^2 + delta^2).
    - `n_modes`: n, assumed modes per bending plane (static, in [1, ``MAX_MODES``]).
    - `mode_shape`: ``"clamped_free_tip"`` (default), ``"clamped_free"`` or ``"polynomial"``
      (static).
    - `root_stiffness`: k_r (N m/rad) of a rotational spring at each boom root, > 0: a scalar or
      [in-plane, out-of-plane]. ``None`` (default): clamped roots. With a spring the mode
      families become those of the beam on the root spring.
    - `root_damping`: c_r (N m s/rad) of a rotational dashpot at each root, >= 0: a scalar or
      [in-plane, out-of-plane] (default 0); needs `root_stiffness`.
    """

    length: jax.Array = eqx.field(converter=as_float_array)
    mass: jax.Array = eqx.field(converter=as_float_array)
    tip_mass: jax.Array = eqx.field(converter=as_float_array)
    bending_stiffness: jax.Array = eqx.field(converter=as_float_array)
    mount_angle: jax.Array = eqx.field(converter=as_float_array, default=0.0)
    root_offset: jax.Array = eqx.field(converter=as_float_array, default=(0.0, 0.0))
    log_decrement: jax.Array = eqx.field(converter=as_float_array, default=0.0)
    n_modes: int = eqx.field(static=True, default=2)
    mode_shape: str = eqx.field(static=True, default="clamped_free_tip")
    root_stiffness: jax.Array | None = eqx.field(converter=as_optional_float_array, default=None)
    root_damping: jax.Array = eqx.field(converter=as_float_array, default=0.0)

    def __check_init__(self):
        for name in ("length", "mass", "tip_mass", "bending_stiffness", "mount_angle"):
            check_shape(f"booms.{name}", getattr(self, name), _SCALAR, "must be a scalar")
        check_range("booms.length", self.length, gt=0)
        check_range("booms.mass", self.mass, gt=0)
        check_range("booms.tip_mass", self.tip_mass, ge=0)
        check_range("booms.bending_stiffness", self.bending_stiffness, gt=0)
        check_range("booms.mount_angle", self.mount_angle, gt=-np.pi / 2, le=np.pi / 2)
        check_shape("booms.root_offset", self.root_offset, ((2,),), "must be [R2, R1]")
        check_range("booms.root_offset[R2]", self.root_offset[0])
        check_range("booms.root_offset[R1]", self.root_offset[1], ge=0)
        if (
            not isinstance(self.n_modes, (int, np.integer))
            or isinstance(self.n_modes, bool)
            or not 1 <= self.n_modes <= MAX_MODES
        ):
            raise ValueError(
                f"booms.modes = {self.n_modes!r}: must be an integer in [1, {MAX_MODES}]"
            )
        if self.mode_shape not in MODE_SHAPES:
            raise ValueError(
                f"booms.mode_shape = {self.mode_shape!r}: must be one of {', '.join(MODE_SHAPES)}"
            )
        if np.ndim(self.log_decrement) not in (0, 1) or (
            np.ndim(self.log_decrement) == 1 and np.shape(self.log_decrement)[0] != self.n_modes
        ):
            raise ValueError(
                f"booms.log_decrement must be a scalar or have one entry per mode ({self.n_modes}), "
                f"got shape {np.shape(self.log_decrement)}"
            )
        check_range("booms.log_decrement", self.log_decrement, ge=0)
        for name in ("root_stiffness", "root_damping"):
            value = getattr(self, name)
            if value is not None and np.shape(value) not in ((), (2,)):
                raise ValueError(
                    f"booms.{name} must be a scalar or [in-plane, out-of-plane], "
                    f"got shape {np.shape(value)}"
                )
        if self.root_stiffness is not None:
            check_range("booms.root_stiffness", self.root_stiffness, gt=0)
        check_range("booms.root_damping", self.root_damping, ge=0)
        if self.root_stiffness is None:
            message = (
                "booms.root_damping needs booms.root_stiffness (a clamped root does not rotate)"
            )
            check_that(
                lambda xp, c: xp.all(c == 0), (self.root_damping,), lambda c: message, message
            )

    @property
    def mass_ratio(self):
        """mu = m2 / m1."""
        return self.tip_mass / self.mass

    @property
    def root_springs(self) -> bool:
        """Whether the roots are rotational springs (``root_stiffness`` given), not clamped."""
        return self.root_stiffness is not None

    @property
    def root_stiffness_planes(self):
        """k_r per bending plane [in-plane, out-of-plane] (N m/rad), shape (2,); needs springs."""
        return jnp.broadcast_to(self.root_stiffness, (2,))

    @property
    def root_damping_planes(self):
        """c_r per bending plane [in-plane, out-of-plane] (N m s/rad), shape (2,)."""
        return jnp.broadcast_to(self.root_damping, (2,))


class Satellite(eqx.Module):
    """Hub plus two booms."""

    hub: Hub
    booms: Booms

    @property
    def n_modes(self) -> int:
        return self.booms.n_modes

    @property
    def n_coordinates(self) -> int:
        """N = 4n modal coordinates."""
        return 4 * self.booms.n_modes

    @property
    def total_mass(self):
        return self.hub.mass + 2.0 * (self.booms.mass + self.booms.tip_mass)


def boom_geometry(booms: Booms):
    """Root positions, axes and in-plane directions of both booms (body axes).

    **Returns:** `(roots, axes, inplane)`, each of shape (2, 3), row b for boom b + 1.
    """
    g = booms.mount_angle
    r2, r1 = booms.root_offset[0], booms.root_offset[1]
    sg, cg = jnp.sin(g), jnp.cos(g)
    zero = jnp.zeros_like(g)
    roots = jnp.stack([jnp.stack([-r2, zero, r1]), jnp.stack([-r2, zero, -r1])])
    axes = jnp.stack([jnp.stack([-sg, zero, cg]), jnp.stack([-sg, zero, -cg])])
    inplane = jnp.stack([jnp.stack([cg, zero, sg]), jnp.stack([-cg, zero, sg])])
    return roots, axes, inplane
