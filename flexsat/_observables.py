"""Observable outputs of a solved trajectory, as pure JAX functions of the saved states.

The same quantities ``simulate`` writes to a results file (``flexsat.io``), computed from the
states ``solve`` returns so that they can be differentiated: ``pitch``, ``yaw``, ``roll`` (rad,
2-3-1 offsets from the nominal orientation), ``omega`` (inertial body rates, rad/s, body axes),
``tip_deflection`` ((2, 3) per time, m, body axes), ``modal_q`` (m) and ``modal_qdot`` (m/s).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ._attitude import angles_from_dcm, dcm_from_quat
from ._coefficients import Coefficients
from ._dynamics import split_state, tip_positions

# name: shape of one sample given N = 4n
OBSERVABLES = ("pitch", "yaw", "roll", "omega", "tip_deflection", "modal_q", "modal_qdot")


def observables(coeffs: Coefficients, ys, orientation: str = "along_track") -> dict:
    """All ``OBSERVABLES`` of saved states ``ys`` (T, 7 + 8n), leading axis time."""
    big_n = coeffs.n_coordinates
    undeformed = coeffs.roots + coeffs.length * coeffs.axes

    def one(y):
        s = split_state(y, big_n)
        pitch, yaw, roll = angles_from_dcm(dcm_from_quat(s.quaternion), orientation)
        return {
            "pitch": pitch,
            "yaw": yaw,
            "roll": roll,
            "omega": s.omega,
            "tip_deflection": tip_positions(coeffs, s.q) - undeformed,
            "modal_q": s.q,
            "modal_qdot": s.qdot,
        }

    return jax.vmap(one)(ys)


def pointing_angles(coeffs: Coefficients, ys, orientation: str = "along_track"):
    """(T, 3) pitch, yaw, roll (rad)."""
    obs = observables(coeffs, ys, orientation)
    return jnp.stack([obs["pitch"], obs["yaw"], obs["roll"]], axis=1)
