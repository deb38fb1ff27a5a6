"""Observable outputs of saved states, as pure JAX functions: the one implementation of the
attitude angles, tip positions and pointing error that ``simulate``, the Monte Carlo summaries,
``fit``, ``design`` and ``sensitivity`` all use.

- ``pitch``, ``yaw``, ``roll`` (rad): 2-3-1 offsets from the nominal orientation
  (``_attitude.angles_from_dcm``);
- ``pointing_error`` (rad): the angle between the body axis that is nominally along the local
  vertical and the local vertical (z3);
- ``omega`` (rad/s, body axes) the inertial body rates; ``modal_q`` (m), ``modal_qdot`` (m/s);
- ``tip_position`` ((2, 3) per time, m, body axes, from the hub's centre of mass) and
  ``tip_deflection`` (the same minus the undeformed tips).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ._attitude import angles_from_dcm, dcm_from_quat, nominal_dcm
from ._coefficients import Coefficients
from ._dynamics import split_state, tip_positions

# The observables of ``observables`` (what a fit may match and a design minimise).
OBSERVABLES = ("pitch", "yaw", "roll", "omega", "tip_deflection", "modal_q", "modal_qdot")


def pointing_axis(orientation: str) -> tuple[int, float]:
    """The body axis (index) nominally along the local vertical z3, and its sign."""
    c_nom = np.asarray(nominal_dcm(orientation))
    axis = int(np.argmax(np.abs(c_nom[:, 2])))
    return axis, float(np.sign(c_nom[axis, 2]))


def pointing_error(dcm, orientation: str = "along_track"):
    """The tilt (rad) of the nominally vertical body axis from the local vertical."""
    axis, sign = pointing_axis(orientation)
    row = dcm[axis]
    return jnp.arctan2(jnp.sqrt(row[0] ** 2 + row[1] ** 2), sign * row[2])


def state_observables(coeffs: Coefficients, y, orientation: str = "along_track") -> dict:
    """Every observable of one state ``y`` (see the module docstring), plus its ``dcm``."""
    s = split_state(y, coeffs.n_coordinates)
    dcm = dcm_from_quat(s.quaternion)
    pitch, yaw, roll = angles_from_dcm(dcm, orientation)
    tips = tip_positions(coeffs, s.q)
    return {
        "dcm": dcm,
        "pitch": pitch,
        "yaw": yaw,
        "roll": roll,
        "pointing_error": pointing_error(dcm, orientation),
        "omega": s.omega,
        "tip_position": tips,
        "tip_deflection": tips - coeffs.undeformed_tips,
        "modal_q": s.q,
        "modal_qdot": s.qdot,
    }


def observables(coeffs: Coefficients, ys, orientation: str = "along_track") -> dict:
    """The ``OBSERVABLES`` of saved states ``ys`` (T, 8 + 8n + M), leading axis time."""
    everything = jax.vmap(lambda y: state_observables(coeffs, y, orientation))(ys)
    return {name: everything[name] for name in OBSERVABLES}


def pointing_angles(coeffs: Coefficients, ys, orientation: str = "along_track"):
    """(T, 3) pitch, yaw, roll (rad)."""
    obs = observables(coeffs, ys, orientation)
    return jnp.stack([obs["pitch"], obs["yaw"], obs["roll"]], axis=1)
