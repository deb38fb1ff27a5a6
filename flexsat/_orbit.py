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

from ._satellite import _as_float_array, _concrete, check_range

EARTH_MU = 3.986004418e14  # m^3 / s^2
EARTH_RADIUS = 6378137.0  # m, equatorial


class Orbit(eqx.Module):
    """Keplerian orbit about a point-mass Earth.

    **Arguments:**

    - `mu`: gravitational parameter (m^3/s^2), > 0.
    - `semi_major_axis`: a (m), > 0; the perigee a (1 - e) must lie above ``EARTH_RADIUS``.
    - `eccentricity`: e in [0, 1).
    - `true_anomaly`: initial true anomaly nu0 (rad).
    """

    mu: jax.Array = eqx.field(converter=_as_float_array, default=EARTH_MU)
    semi_major_axis: jax.Array = eqx.field(converter=_as_float_array, default=7178137.0)
    eccentricity: jax.Array = eqx.field(converter=_as_float_array, default=0.0)
    true_anomaly: jax.Array = eqx.field(converter=_as_float_array, default=0.0)

    def __check_init__(self):
        check_range("orbit.mu", self.mu, gt=0)
        check_range("orbit.semi_major_axis", self.semi_major_axis, gt=0)
        check_range("orbit.eccentricity", self.eccentricity, ge=0, lt=1)
        check_range("orbit.true_anomaly", self.true_anomaly)
        a, e = _concrete(self.semi_major_axis), _concrete(self.eccentricity)
        if a is not None and e is not None and a * (1 - e) <= EARTH_RADIUS:
            raise ValueError(
                f"orbit: perigee radius a(1 - e) = {float(a * (1 - e)):.1f} m is below the Earth's "
                f"radius {EARTH_RADIUS:.0f} m; raise orbit.semi_major_axis or lower orbit.eccentricity"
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
