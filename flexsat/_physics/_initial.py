"""Initial conditions and the flat initial state vector.

The attitude starts as pitch, yaw, roll offsets (rad, 2-3-1 sequence, see ``_attitude``) from the
nominal orientation (``"along_track"`` or ``"radial"``, physics notes section 2) with body
rates relative to the orbital frame; the booms start at given modal displacements (m) and rates
(m/s), undeformed and at rest by default. The state vector's layout is ``_dynamics``'.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._attitude import dcm_from_quat, nominal_dcm, quat_from_dcm, quat_multiply
from ._checks import as_float_array, check_range, check_shape
from ._orbit import Orbit
from ._satellite import Satellite


class InitialConditions(eqx.Module):
    """Initial attitude and deformation.

    **Arguments:**

    - `angles`: [pitch, yaw, roll] (rad), offsets from the nominal orientation (2-3-1 sequence,
      see ``dcm_from_angles``).
    - `rates`: [w1, w2, w3] (rad/s), body rates relative to the orbital frame, body axes.
    - `q`: initial modal displacements (m), shape (4n,) or ``None`` for undeformed booms.
    - `qdot`: initial modal rates (m/s), shape (4n,) or ``None`` for zero.
    - `orientation`: ``"along_track"`` or ``"radial"`` (static).
    """

    angles: jax.Array = eqx.field(converter=as_float_array, default=(0.0, 0.0, 0.0))
    rates: jax.Array = eqx.field(converter=as_float_array, default=(0.0, 0.0, 0.0))
    q: jax.Array | None = None
    qdot: jax.Array | None = None
    orientation: str = eqx.field(static=True, default="along_track")

    def __check_init__(self):
        nominal_dcm(self.orientation)  # raises on an unknown orientation
        for name, v in (("attitude.angles", self.angles), ("attitude.rates", self.rates)):
            check_shape(name, v, ((3,),), "must have 3 entries")
            check_range(name, v)
        for name, v in (("attitude.modal_q", self.q), ("attitude.modal_qdot", self.qdot)):
            if v is not None:
                check_shape(name, v, ((np.size(v),),), "must be a vector of 4n entries")
                check_range(name, v)


def check_modal_start(ic: InitialConditions, n_coordinates: int) -> None:
    """Raise ``ValueError`` unless the initial modal displacements and rates have
    `n_coordinates` (4n) entries (a satellite's; the conditions alone do not know n)."""
    for name, v in (("attitude.modal_q", ic.q), ("attitude.modal_qdot", ic.qdot)):
        if v is not None:
            check_shape(name, v, ((n_coordinates,),), f"must have 4n = {n_coordinates} entries")


def _axis_quat(axis: int, angle):
    e = jnp.zeros(3).at[axis].set(1.0)
    return jnp.concatenate([jnp.atleast_1d(jnp.cos(0.5 * angle)), jnp.sin(0.5 * angle) * e])


def quat_from_angles(pitch, yaw, roll, orientation: str = "along_track"):
    """The state quaternion of given pitch/yaw/roll (differentiable; matches ``dcm_from_angles``)."""
    qstar = quat_multiply(
        quat_multiply(_axis_quat(1, pitch), _axis_quat(2, yaw)), _axis_quat(0, roll)
    )
    qnom = jnp.asarray(quat_from_dcm(nominal_dcm(orientation)))
    return quat_multiply(qstar, qnom)


def modal_start(ic: InitialConditions, n_coordinates: int):
    """The initial modal displacements (m) and rates (m/s), each (n_coordinates,): an absent
    `q` is undeformed booms and an absent `qdot` booms at rest, both zeros (the one place that
    says so: the initial state, the parameter registry and the Monte Carlo nominal values)."""
    q = jnp.zeros(n_coordinates) if ic.q is None else jnp.asarray(ic.q, float)
    qd = jnp.zeros(n_coordinates) if ic.qdot is None else jnp.asarray(ic.qdot, float)
    return q, qd


def initial_state(sat: Satellite, orbit: Orbit, ic: InitialConditions):
    """The flat state vector y0 (its layout: ``split_state``)."""
    big_n = sat.n_coordinates
    check_modal_start(ic, big_n)
    quat = quat_from_angles(ic.angles[0], ic.angles[1], ic.angles[2], ic.orientation)
    dcm = dcm_from_quat(quat)
    nu0 = orbit.true_anomaly
    omega = ic.rates + orbit.true_anomaly_rate(nu0) * dcm[:, 1]
    q, qd = modal_start(ic, big_n)
    return jnp.concatenate([quat, omega, q, qd, jnp.atleast_1d(nu0)])
