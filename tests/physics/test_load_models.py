"""Loads and sensors read every model quantity from the coefficients and orbit they are
evaluated with: one load serves any satellite, and its numbers are those of that satellite's
own mode shapes (a second formulation, by quadrature of the shapes' curvature)."""

import jax.numpy as jnp
import numpy as np
import pytest

import flexsat as fs
from flexsat._physics._modes import gauss_legendre, mode_functions
from flexsat._physics._spring_modes import spring_mode_functions


def _booms(tip_mass, root_stiffness=None):
    return fs.Booms(
        length=12.0,
        mass=0.4,
        tip_mass=tip_mass,
        bending_stiffness=8.0,
        n_modes=3,
        root_stiffness=root_stiffness,
    )


@pytest.mark.verify
@pytest.mark.parametrize("root_stiffness", [None, [3.0, 30.0]])
def test_thermal_force_is_the_curvature_integral_of_each_satellites_shapes(root_stiffness):
    """Q_a = (EJ kappa / L) int_0^1 phi_a'' ds, with phi the shapes of the plane (clamped, or on
    that plane's root spring), for two satellites with one load."""
    load = fs.thermal_bending()
    kappa = jnp.array([1e-3, -2e-3, 0.5e-3, 4e-3])
    s, w = (jnp.asarray(a) for a in gauss_legendre(64))
    for tip_mass in (0.5, 6.0):
        booms = _booms(tip_mass, root_stiffness)
        sat = fs.Satellite(fs.Hub(50.0, [5.0, 6.0, 4.0]), booms)
        c = fs.coefficients(sat)
        got = np.asarray(load.generalized_force(kappa, c)).reshape(2, 2, 3)
        for plane in range(2):
            if root_stiffness is None:
                d2 = mode_functions(booms.mode_shape, 3, booms.mass_ratio, s)[2]
            else:
                k = root_stiffness[plane] * booms.length / booms.bending_stiffness
                d2 = spring_mode_functions(booms.mode_shape, 3, booms.mass_ratio, k, s)[2]
            integral = np.asarray(d2 @ w)
            for boom in range(2):
                want = 8.0 * float(kappa[2 * boom + plane]) / 12.0 * integral
                np.testing.assert_allclose(got[boom, plane], want, rtol=1e-9, atol=1e-14)


def test_tip_rate_sensor_reads_the_satellites_tip_slopes():
    """The tip sensor's bending rate is sum_a q'_a phi_a'(1) / L per plane (the slope of the
    plane's own shapes at the tip), for the satellite it is evaluated with."""
    law = fs.rate_damping(gain=1.0, sensor="tip")
    from flexsat._physics._control import tip_rotation

    for tip_mass in (0.5, 6.0):
        booms = _booms(tip_mass)
        c = fs.coefficients(fs.Satellite(fs.Hub(50.0, [5.0, 6.0, 4.0]), booms))
        slope = np.asarray(
            mode_functions(booms.mode_shape, 3, booms.mass_ratio, jnp.ones(1))[1][:, 0]
        )
        qd = np.zeros(12)
        qd[0:3] = [1.0, 0.5, -0.2]  # boom 1 in-plane
        got = np.asarray(tip_rotation(c, jnp.asarray(qd)))
        # boom 1 in-plane bending turns its tip about e1 x t1 = x2; half of it (the mean of two)
        np.testing.assert_allclose(got, [0.0, 0.5 * (qd[0:3] @ slope) / 12.0, 0.0], atol=1e-14)
    assert law.sensor == "tip"
