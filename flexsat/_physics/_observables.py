"""Observable outputs of saved states, as pure JAX functions: the one home of the attitude
angles, tip positions and deflections, pointing error and coordinate names that ``simulate``,
the linearisation, the linear model, the Monte Carlo summaries, ``fit``, ``design``,
``sensitivity`` and the figures all use.

Frames and units: body axes, m, rad; boom 1 first, boom 2 second.

- ``pitch``, ``yaw``, ``roll`` (rad): 2-3-1 offsets from the nominal orientation
  (``attitude_angles``, inverting ``_attitude.dcm_from_angles``);
- ``pointing_error`` (rad): the angle between the body axis that is nominally along the local
  vertical and the local vertical (z3);
- ``omega`` (rad/s, body axes) the inertial body rates; ``modal_q`` (m), ``modal_qdot`` (m/s);
- ``tip_position`` ((2, 3) per time, m, body axes, from the hub's centre of mass) and
  ``tip_deflection`` (``tip_deflection``: the same minus the undeformed tips, (2, 3) per time).

Scalar measures of a tip deflection (one function per meaning, each taking the deflection
vectors of shape (..., 2, 3)):

- ``tip_deflection_norm``: the Euclidean length of each boom's tip deflection, (..., 2) (m);
- ``max_tip_deflection_norm``: the larger of the two booms' lengths, (...) (m): the Monte Carlo
  series of that name, and (its largest value over the run) the summary ``max_tip_deflection``;
- ``rms_tip_deflection``: the RMS over saves and both booms of the length, a scalar (m): the
  design objective ``tip_deflection``.

Coordinate names (``coordinate_names``): ``theta_x1..3`` (rad, the small rotation about the body
axes) and ``q_boom{1,2}_{in_plane,out_of_plane}_{k}`` (m, mode k from 1), in the order of the
state's q (boom, plane, mode). ``deprecated_coordinate_names`` gives the older spelling
(``dtheta_1``, ``q_b1_in_1``) that linear-model files carried until now, for one release.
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


def attitude_angles(dcm, orientation: str = "along_track"):
    """The attitude angles (pitch, yaw, roll) of an orbital-to-body DCM.

    **Arguments:** `dcm` (3, 3) orbital-to-body matrix; `orientation` the nominal orientation.

    **Returns:** (3,) pitch, yaw, roll (rad), the 2-3-1 offsets from the nominal orientation.
    """
    return jnp.stack(angles_from_dcm(dcm, orientation))


def tip_deflection(coeffs: Coefficients, q):
    """The tip deflection of both booms: tip positions minus the undeformed tips.

    **Arguments:** `coeffs` the satellite's ``Coefficients``; `q` (N,) modal coordinates (m).

    **Returns:** (2, 3) per boom, body axes (m).
    """
    return tip_positions(coeffs, q) - coeffs.undeformed_tips


def _xp(x):
    # numpy in, numpy out (the figures run without x64); jax arrays and tracers use jnp.
    return np if isinstance(x, np.ndarray) else jnp


def tip_deflection_norm(deflection):
    """The length of each boom's tip deflection.

    **Arguments:** `deflection` (..., 2, 3) tip deflections (m, body axes), e.g. a trajectory's
    ``tip_deflection`` (T, 2, 3).

    **Returns:** (..., 2) per boom (m).
    """
    xp = _xp(deflection)
    return xp.sqrt(xp.sum(deflection**2, axis=-1))


def max_tip_deflection_norm(deflection):
    """The larger of the two booms' tip deflection lengths (``tip_deflection_norm``).

    **Arguments:** `deflection` (..., 2, 3) tip deflections (m, body axes).

    **Returns:** (...) (m): per save for a trajectory (the Monte Carlo series
    ``max_tip_deflection_norm``; its largest value is the summary ``max_tip_deflection``).
    """
    xp = _xp(deflection)
    return xp.max(tip_deflection_norm(deflection), axis=-1)


def rms_tip_deflection(deflection):
    """The RMS over saves and both booms of the tip deflection length.

    **Arguments:** `deflection` (T, 2, 3) tip deflections of T saves (m, body axes).

    **Returns:** a scalar (m): sqrt(mean over saves of (|d_1|^2 + |d_2|^2) / 2) (the design
    objective ``tip_deflection``).
    """
    xp = _xp(deflection)
    booms = deflection.shape[-2]
    return xp.sqrt(xp.mean(xp.sum(deflection**2, axis=(-2, -1)) / booms))


def coordinate_names(n: int) -> tuple[str, ...]:
    """The names of the displacement coordinates (dtheta, q) for `n` modes per plane.

    ``theta_x1``, ``theta_x2``, ``theta_x3`` (rad), then ``q_boom{b}_{plane}_{k}`` (m) ordered
    (boom b = 1, 2; plane ``in_plane`` then ``out_of_plane``; mode k = 1..n), the order of q.
    """
    names = [f"theta_x{i}" for i in (1, 2, 3)]
    for boom in (1, 2):
        for plane in ("in_plane", "out_of_plane"):
            names += [f"q_boom{boom}_{plane}_{k}" for k in range(1, n + 1)]
    return tuple(names)


def coordinate_units(n: int) -> tuple[str, ...]:
    """The units of ``coordinate_names(n)``: rad (3), then m (4 n)."""
    return ("rad",) * 3 + ("m",) * (4 * n)


def deprecated_coordinate_names(n: int) -> tuple[str, ...]:
    """The older spelling of ``coordinate_names(n)`` (``dtheta_1``, ``q_b1_in_1``, ...), as
    linear-model files wrote it before; files keep it readable for one release (docs/linearize.md)
    and it will then be removed."""
    names = ["dtheta_1", "dtheta_2", "dtheta_3"]
    names += [f"q_b{b}_{p}_{a}" for b in (1, 2) for p in ("in", "out") for a in range(1, n + 1)]
    return tuple(names)


def state_observables(coeffs: Coefficients, y, orientation: str = "along_track") -> dict:
    """Every observable of one state ``y`` (see the module docstring), plus its ``dcm``."""
    s = split_state(y, coeffs.n_coordinates)
    dcm = dcm_from_quat(s.quaternion)
    pitch, yaw, roll = attitude_angles(dcm, orientation)
    tips = tip_positions(coeffs, s.q)
    return {
        "dcm": dcm,
        "pitch": pitch,
        "yaw": yaw,
        "roll": roll,
        "pointing_error": pointing_error(dcm, orientation),
        "omega": s.omega,
        "tip_position": tips,
        "tip_deflection": tip_deflection(coeffs, s.q),
        "modal_q": s.q,
        "modal_qdot": s.qdot,
    }


def observables(coeffs: Coefficients, ys, orientation: str = "along_track") -> dict:
    """The ``OBSERVABLES`` of saved states ``ys`` (T, 8 + 8n + M), leading axis time."""
    everything = jax.vmap(lambda y: state_observables(coeffs, y, orientation))(ys)
    return {name: everything[name] for name in OBSERVABLES}


def pointing_angles(coeffs: Coefficients, ys, orientation: str = "along_track"):
    """(T, 3) pitch, yaw, roll (rad) of saved states ``ys``."""
    obs = observables(coeffs, ys, orientation)
    return jnp.stack([obs["pitch"], obs["yaw"], obs["roll"]], axis=1)
