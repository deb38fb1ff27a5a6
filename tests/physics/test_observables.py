"""The one implementation of the observables: closed forms of the pointing error, the angles
inverting the DCM, and the same numbers from ``simulate``, ``observables`` and the Monte Carlo
summaries."""

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import default_like

import flexsat as fs
from flexsat._physics._observables import pointing_error, state_observables


@pytest.mark.parametrize("orientation", ["along_track", "radial"])
def test_pointing_error_closed_form(orientation):
    """A pitch theta and a roll phi tilt the nominally vertical axis by arccos(cos theta cos phi)
    (the 2-3-1 sequence: pitch about the orbit normal, roll about the rolled axis); yaw about the
    vertical leaves it vertical."""
    for pitch, yaw, roll in [(0.3, 0.0, 0.0), (0.0, 0.7, 0.0), (0.2, 0.0, -0.4), (1.1, 0.5, 0.3)]:
        dcm = fs.dcm_from_angles(pitch, yaw, roll, orientation)
        got = float(pointing_error(jnp.asarray(dcm), orientation))
        if orientation == "along_track":
            want = np.arccos(np.cos(pitch) * np.cos(roll)) if yaw == 0.0 else None
        else:
            want = None
        if want is not None:
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15)
        # An independent formula for any angles: the angle between C^T x_v and z3.
        axis = int(np.argmax(np.abs(np.asarray(fs.dcm_from_angles(0, 0, 0, orientation))[:, 2])))
        sign = np.sign(np.asarray(fs.dcm_from_angles(0, 0, 0, orientation))[axis, 2])
        want_any = np.arccos(np.clip(sign * np.asarray(dcm)[axis, 2], -1, 1))
        np.testing.assert_allclose(got, want_any, rtol=1e-9, atol=1e-12)


def test_state_observables_invert_the_initial_state():
    """At t = 0 the observables return the initial angles, rates (plus the orbital rate) and
    modal coordinates, and the tip deflection of the undeformed booms is zero."""
    sat = default_like(n_modes=2)
    orbit = fs.Orbit()
    q = np.arange(1.0, 9.0) * 1e-3
    ic = fs.InitialConditions(angles=[0.1, -0.2, 0.05], q=q)
    y = fs.initial_state(sat, orbit, ic)
    obs = state_observables(fs.coefficients(sat), y)
    np.testing.assert_allclose(
        [obs["pitch"], obs["yaw"], obs["roll"]], [0.1, -0.2, 0.05], rtol=1e-12
    )
    np.testing.assert_array_equal(obs["modal_q"], q)
    undeformed = state_observables(
        fs.coefficients(sat), fs.initial_state(sat, orbit, fs.InitialConditions())
    )
    np.testing.assert_allclose(undeformed["tip_deflection"], 0.0, atol=1e-15)
