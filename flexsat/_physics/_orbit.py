"""Keplerian orbit of the satellite's centre of mass and the rotating orbital frame.

Orbital frame (seed Fig. 3, physics notes section 2): z3 = unit radius vector from the Earth's
centre to the satellite, z1 in the orbit plane perpendicular to z3, positive in the direction of
motion, z2 = z3 x z1 = orbit normal. The frame rotates about +z2 at the true-anomaly rate
nu' = sqrt(mu / p^3) (1 + e cos nu)^2, p = a (1 - e^2); the radius is r = p / (1 + e cos nu).
The true anomaly nu is integrated as a state. Units: m, s, rad.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from ._checks import as_float_array, check_range, check_shape, check_that

EARTH_MU = 3.986004418e14  # m^3 / s^2
EARTH_RADIUS = 6378137.0  # m, equatorial


class Orbit(eqx.Module):
    """Keplerian orbit about a point-mass Earth.

    **Arguments:**

    - `mu`: gravitational parameter (m^3/s^2), > 0.
    - `semi_major_axis`: a (m), > 0; the perigee a (1 - e) must lie above ``EARTH_RADIUS``.
    - `eccentricity`: e in [0, 1).
    - `true_anomaly`: initial true anomaly nu0 (rad).
    - `inclination`, `raan`, `arg_perigee`: orientation of the orbit in the Earth-centred
      inertial frame (rad; i in [0, pi]). They matter only to the environment models (sun,
      atmosphere, magnetic field); the gravity-gradient dynamics do not depend on them.
    """

    mu: jax.Array = eqx.field(converter=as_float_array, default=EARTH_MU)
    semi_major_axis: jax.Array = eqx.field(converter=as_float_array, default=7178137.0)
    eccentricity: jax.Array = eqx.field(converter=as_float_array, default=0.0)
    true_anomaly: jax.Array = eqx.field(converter=as_float_array, default=0.0)
    inclination: jax.Array = eqx.field(converter=as_float_array, default=0.0)
    raan: jax.Array = eqx.field(converter=as_float_array, default=0.0)
    arg_perigee: jax.Array = eqx.field(converter=as_float_array, default=0.0)

    def __check_init__(self):
        for name in _FIELDS:
            check_shape(f"orbit.{name}", getattr(self, name), ((),), "must be a scalar")
        check_range("orbit.mu", self.mu, gt=0)
        check_range("orbit.semi_major_axis", self.semi_major_axis, gt=0)
        check_range("orbit.eccentricity", self.eccentricity, ge=0, lt=1)
        check_range("orbit.true_anomaly", self.true_anomaly)
        check_range("orbit.inclination", self.inclination, ge=0, le=float(jnp.pi))
        check_range("orbit.raan", self.raan)
        check_range("orbit.arg_perigee", self.arg_perigee)
        check_that(
            lambda xp, a, e: a * (1 - e) > EARTH_RADIUS,
            (self.semi_major_axis, self.eccentricity),
            lambda a, e: (
                f"orbit: perigee radius a(1 - e) = {float(a * (1 - e)):.1f} m is below the Earth's "
                f"radius {EARTH_RADIUS:.0f} m; raise orbit.semi_major_axis or lower orbit.eccentricity"
            ),
            f"orbit: the perigee radius a(1 - e) is below the Earth's radius {EARTH_RADIUS:.0f} m",
        )

    @property
    def mean_motion(self):
        """n = sqrt(mu / a^3) (rad/s)."""
        return jnp.sqrt(self.mu / self.semi_major_axis**3)

    @property
    def period(self):
        """Orbital period 2 pi / n (s)."""
        return 2.0 * jnp.pi / self.mean_motion

    @property
    def semi_latus_rectum(self):
        return self.semi_major_axis * (1.0 - self.eccentricity**2)

    def radius(self, nu):
        """r(nu) (m)."""
        return self.semi_latus_rectum / (1.0 + self.eccentricity * jnp.cos(nu))

    def true_anomaly_rate(self, nu):
        """nu'(nu) (rad/s)."""
        p = self.semi_latus_rectum
        return jnp.sqrt(self.mu / p**3) * (1.0 + self.eccentricity * jnp.cos(nu)) ** 2

    def perifocal_to_inertial(self):
        """The (3, 3) rotation R3(-RAAN) R1(-i) R3(-argp): perifocal components to ECI."""
        co, so = jnp.cos(self.raan), jnp.sin(self.raan)
        ci, si = jnp.cos(self.inclination), jnp.sin(self.inclination)
        cw, sw = jnp.cos(self.arg_perigee), jnp.sin(self.arg_perigee)
        return jnp.array(
            [
                [co * cw - so * sw * ci, -co * sw - so * cw * ci, so * si],
                [so * cw + co * sw * ci, -so * sw + co * cw * ci, -co * si],
                [sw * si, cw * si, ci],
            ]
        )

    def frame(self, nu):
        """The orbital frame in the Earth-centred inertial frame at true anomaly nu.

        **Returns:** `(r, v, z)`: position (m) and velocity (m/s) of the centre of mass in ECI,
        and `z` (3, 3) whose columns are z1 (along track), z2 (orbit normal), z3 (radial) in ECI
        components, so that v_eci = z @ v_orbital.
        """
        rot = self.perifocal_to_inertial()
        r = self.radius(nu)
        p = self.semi_latus_rectum
        e = self.eccentricity
        c, s = jnp.cos(nu), jnp.sin(nu)
        radial = rot @ jnp.stack([c, s, jnp.zeros_like(c)])
        normal = rot[:, 2]
        along = jnp.cross(normal, radial)
        vscale = jnp.sqrt(self.mu / p)
        vel = rot @ jnp.stack([-vscale * s, vscale * (e + c), jnp.zeros_like(c)])
        return r * radial, vel, jnp.stack([along, normal, radial], axis=1)


_FIELDS = (
    "mu",
    "semi_major_axis",
    "eccentricity",
    "true_anomaly",
    "inclination",
    "raan",
    "arg_perigee",
)


def circular_orbit(orbit: Orbit) -> Orbit:
    """The circular orbit of the same semi-major axis and orientation (the orbit of the relative
    equilibrium that linear analyses of an elliptic orbit use)."""
    return Orbit(
        orbit.mu,
        orbit.semi_major_axis,
        jnp.zeros_like(orbit.eccentricity),
        0.0,
        inclination=orbit.inclination,
        raan=orbit.raan,
        arg_perigee=orbit.arg_perigee,
    )
