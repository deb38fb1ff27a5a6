"""Direction of the Sun and the Earth's cylindrical shadow.

Frames: the Earth-centred inertial (ECI) frame of ``Orbit.frame``, x towards the vernal equinox,
z along the Earth's spin axis (the orbit's inclination, RAAN and argument of perigee are taken in
it). The Sun is so far away that its direction is the same for the Earth and the satellite
(the parallax, ~5e-5 rad in low orbit, is neglected).

Two models of the unit vector s (ECI) from the Earth to the Sun:

- ``"inertial"``: s fixed in inertial space (a given vector, normalised).
- ``"annual"``: the mean Sun on the ecliptic. Mean longitude
  L(t) = 280.46 deg + (360 deg / 365.25 d) (d0 + t / 86400 s - 0.5 d), d0 the day of the year of
  the start of the run (fractional days since 1 January 0h UT; L = 280.46 deg at J2000.0, 1 January
  12h, Astronomical Almanac low-precision formula without the equation of the centre, so the
  longitude is good to ~2 deg), obliquity eps = 23.44 deg:
  s = (cos L, cos eps sin L, sin eps sin L).

Shadow: a cylinder of radius R_E (``EARTH_RADIUS``) behind the Earth along -s. The satellite at r
(ECI) is in it when r.s < 0 and rho^2 = |r|^2 - (r.s)^2 < R_E^2. The adaptive solver wants a
smooth right-hand side, so the step is replaced by a product of logistic functions
sigma(x) = 1 / (1 + e^-x) of width w (m):

    shadow = sigma(-(r.s) / w) sigma((R_E^2 - rho^2) / (2 R_E w)),    illumination = 1 - shadow,

which tends to the exact cylinder as w -> 0; near the cylinder's wall the second argument is
(R_E - rho) / w, so the 10 %-90 % transition is 4.4 w wide. The default w = 7 km makes that about
the 30 km penumbra of an 800 km orbit (2 x 4.65e-3 rad of solar radius x ~3300 km behind the
terminator). Units: m, s, rad.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from ._orbit import EARTH_RADIUS

# Python floats, not jax arrays: module import must not fix a dtype (x64 may be enabled later).
OBLIQUITY = math.radians(23.44)  # rad, of the ecliptic
SUN_MEAN_LONGITUDE_J2000 = math.radians(280.46)  # rad, at 1 January 2000 12h UT
YEAR_DAYS = 365.25  # d (Julian year; the mean longitude advances 2 pi per year)


def annual_sun_direction(day_of_year, t) -> jax.Array:
    """The mean Sun's unit vector (ECI) at time t of a run that starts on ``day_of_year``.

    **Arguments:**

    - `day_of_year`: d0, fractional days since 1 January 0h UT at t = 0.
    - `t`: time since the start of the run (s).

    **Returns:** s (3,), unit vector from the Earth to the Sun, ECI components.
    """
    days = day_of_year + t / 86400.0 - 0.5
    lon = SUN_MEAN_LONGITUDE_J2000 + 2.0 * math.pi * days / YEAR_DAYS
    return jnp.stack(
        [jnp.cos(lon), math.cos(OBLIQUITY) * jnp.sin(lon), math.sin(OBLIQUITY) * jnp.sin(lon)]
    )


def illumination(r_eci, sun, width, earth_radius=EARTH_RADIUS) -> jax.Array:
    """Smooth illuminated fraction (1 in sunlight, 0 in the Earth's cylindrical shadow).

    **Arguments:**

    - `r_eci`: position of the satellite (m, ECI), shape (3,).
    - `sun`: unit vector to the Sun (ECI), shape (3,).
    - `width`: w (m), > 0, of the logistic transition (module docstring).
    - `earth_radius`: R_E (m).

    **Returns:** a scalar in (0, 1).
    """
    along = r_eci @ sun
    rho2 = r_eci @ r_eci - along**2
    behind = jax.nn.sigmoid(-along / width)
    inside = jax.nn.sigmoid((earth_radius**2 - rho2) / (2.0 * earth_radius * width))
    return 1.0 - behind * inside
