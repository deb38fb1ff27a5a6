"""Ready guidance/damping torque laws M^C (seed (1.5)): rate damping, a pitch bias momentum
wheel and a magnetic damper in a tilted-dipole Earth field; the optional TOML table ``[control]``.

Every law is an ``eqx.Module`` with the torque-law signature
``(t, state, dcm, coeffs, orbit) -> torque`` (N m, body axes; see ``flexsat.NoTorque``), pure
JAX, so ``simulate``, ``state_matrix`` and ``modes`` take it as ``torque_law`` and gradients flow
through its gains. A law holds only its own gains and settings: the orbit (the orbital rate, the
satellite's position in the Earth's field) and the booms' mode shapes (``coeffs.shapes``) are
those it is evaluated with, so one law serves every sample of a dispersed study.

Frames and signs (physics notes section 2): w = state.omega is the inertial body rate and
w_rel = w - nu' C z2 the rate relative to the orbital frame (body axes, rad/s); C = dcm maps
orbital to body components; ``Orbit.frame(nu)`` gives the position r (ECI) and the orbital axes z
(columns z1, z2, z3 in ECI), so a vector b_eci has body components C z^T b_eci.

**Rate damping.** M^C = -K_d w_meas, K_d (3,) >= 0 (N m s), per body axis. With the collocated
sensor (``sensor="hub"``) w_meas = w_rel. Then the Jacobi integral J (energy in the orbiting
frame, ``flexsat.jacobi_integral``) obeys dJ/dt = M^C . w_rel = -w_rel . K_d w_rel <= 0 on a
circular orbit: collocated rate damping can only remove energy, for rigid and flexible booms
alike. ``sensor="tip"`` measures instead the mean rate of the two boom-tip frames (a rate sensor
carried on the tips, non-collocated with the hub's actuator): w_meas = w_rel + (d/dt) delta with
delta = 1/2 sum_b [u_b'(L) (e_b x t_b) + v_b'(L) (e_b x x2)] the small rotation of the tip
element of boom b by its in-plane slope u' and out-of-plane slope v' (dy/dx at the tip,
sum_a q_a phi_a'(1) / L). For rigid booms this is the hub rate; for flexible ones it is not,
and the loop can pump energy into the bending mode that couples with the controlled axis (the
clamped-pinned S shape of a heavy-tipped boom turns its tip against the hub: a sign reversal at
the bending frequency).

**Pitch bias momentum wheel.** A wheel spinning at constant speed relative to the hub about x2
with momentum h_w = h x2 (N m s; h > 0 along the orbit normal, the sense of the orbital
rotation). The total angular momentum is H = Theta w + G q' + h_w; Euler's law in the rotating
body frame, dH/dt + w x H = tau_external, with h_w' = 0 in body axes, gives the hub's equations
with the extra gyroscopic torque M^C = -w x h_w (the motor's reaction torque on the hub is zero
for a constant wheel speed). It does no work on w (w . (w x h_w) = 0); with a Lagrangian term
w . h_w the orbiting-frame energy becomes J_w = J - nu' (C z2) . h_w, which is conserved on a
circular orbit. Linearised about the nominal attitude it adds n h to the roll and yaw
stiffnesses and -h to their gyroscopic coupling (the classical momentum-bias result).

**Magnetic damper (B-dot style).** Earth field: a tilted dipole, B(r) = (mu0 / 4 pi)
(3 (m . r^) r^ - m) / |r|^3, moment m (A m^2) pointing to geographic south along the geomagnetic
axis, whose north end (the geomagnetic north pole, where m points away from) is at colatitude
`tilt` and east longitude `longitude` in Earth-fixed axes; the Earth turns at `earth_rate` about
ECI z, Greenwich at angle `greenwich_angle` from ECI x at t = 0. B_body = C z^T B_eci(r(nu)).
The commanded dipole m_c = -k dB_body/dt is approximated by its rotational part relative to the
orbital frame, dB_body/dt ~ -w_rel x B_body (the field seen from the orbiting frame changes at
about twice the orbital rate, slowly against librations), so m_c = k (w_rel x B_body) and
M^C = m_c x B_body = k [(w_rel . B) B - |B|^2 w_rel]: dJ/dt = M^C . w_rel
= -k |w_rel x B|^2 <= 0 on a circular orbit. A magnetorquer saturates: with `max_dipole` given
the dipole is limited smoothly, m = m_c / sqrt(1 + |m_c|^2 / m_max^2) (same direction, |m| < m_max;
smooth, so gradients exist everywhere). The field is time-varying along the orbit, so this law has
no constant-coefficient linearisation; use it in simulations.

All quantities SI; angles in radians.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._toml_names import CONTROL_TABLE
from ._attitude import dcm_from_quat
from ._checks import as_float_array, check_range
from ._dynamics import (
    AbstractTorqueLaw,
    NoTorque,
    State,
    SumTorque,
    jacobi_integral,
    split_state,
)
from ._orbit import Orbit
from ._satellite import Satellite

MU0_OVER_4PI = 1e-7  # T m / A
EARTH_DIPOLE_MOMENT = 7.94e22  # A m^2 (IGRF dipole term, |B| ~ 3.0e-5 T at the equator)
EARTH_DIPOLE_TILT = float(np.radians(11.0))  # rad, colatitude of the geomagnetic north pole
EARTH_DIPOLE_LONGITUDE = float(np.radians(-72.6))  # rad, its east longitude
EARTH_ROTATION_RATE = 7.2921159e-5  # rad/s, sidereal

SENSORS = ("hub", "tip")


def relative_rate(orbit: Orbit, state: State, dcm):
    """w_rel = w - nu' C z2, the body rate relative to the orbital frame (rad/s, body axes)."""
    return state.omega - orbit.true_anomaly_rate(state.true_anomaly) * dcm[:, 1]


def tip_rotation(coeffs, q):
    """delta, the mean small rotation (rad, body axes) of the two boom-tip elements by bending.

    **Arguments:** `coeffs`: ``flexsat.Coefficients`` (the tip slopes phi_a'(1) of each plane's
    mode shapes, ``coeffs.shapes.tip_slope``); `q` (N,) modal coordinates (m) or their rates
    (then the result is d delta / dt, rad/s).
    """
    slopes = coeffs.shapes.tip_slope  # (plane, mode)
    n = slopes.shape[1]
    qb = q.reshape(2, 2, n)  # boom, plane, mode
    s_in = qb[:, 0] @ slopes[0] / coeffs.length  # dy/dx at the tips, (2,)
    s_out = qb[:, 1] @ slopes[1] / coeffs.length
    x2 = jnp.array([0.0, 1.0, 0.0])
    ax_in = jnp.cross(coeffs.axes, coeffs.inplane)  # e_b x t_b (= x2 for these booms)
    ax_out = jnp.cross(coeffs.axes, jnp.broadcast_to(x2, coeffs.axes.shape))
    return 0.5 * (s_in @ ax_in + s_out @ ax_out)


class RateDamping(AbstractTorqueLaw):
    """M^C = -K_d w_meas: rate damping relative to the orbital frame (see the module docstring).

    **Arguments:**

    - `gain`: K_d (N m s), >= 0; a scalar (all axes) or one per body axis (3,).
    - `sensor`: ``"hub"`` (collocated, default) or ``"tip"`` (the mean of the two boom-tip frames'
      rates; non-collocated; it reads the tip slopes of the mode shapes from the coefficients).
      Static.

    The orbital rate nu' is that of the orbit the law is evaluated with.
    """

    gain: jax.Array = eqx.field(converter=as_float_array)
    sensor: str = eqx.field(static=True, default="hub")

    def __check_init__(self):
        if np.ndim(self.gain) not in (0, 1) or np.size(self.gain) not in (1, 3):
            raise ValueError(
                f"control.rate_gain must be a number or [K1, K2, K3], got shape "
                f"{np.shape(self.gain)}"
            )
        check_range("control.rate_gain", self.gain, ge=0)
        if self.sensor not in SENSORS:
            raise ValueError(
                f"control.rate_sensor = {self.sensor!r}: must be one of {', '.join(SENSORS)}"
            )

    def measured_rate(self, state: State, dcm, coeffs, orbit: Orbit):
        """w_meas (rad/s, body axes): w_rel, plus the tip frames' bending rate for ``"tip"``."""
        w = relative_rate(orbit, state, dcm)
        if self.sensor == "tip":
            w = w + tip_rotation(coeffs, state.qdot)
        return w

    def __call__(self, t, state: State, dcm, coeffs, orbit: Orbit):
        return -self.gain * self.measured_rate(state, dcm, coeffs, orbit)


def rate_damping(
    sat: Satellite | None = None, orbit: Orbit | None = None, gain=0.0, sensor: str = "hub"
) -> RateDamping:
    """A ``RateDamping`` law. `sat` and `orbit` are accepted for compatibility and not needed:
    the law reads the orbital rate and the tip slopes from what it is evaluated with."""
    del sat, orbit
    return RateDamping(gain, sensor)


class BiasWheel(AbstractTorqueLaw):
    """A constant-speed pitch momentum wheel: M^C = -w x h_w, h_w = `momentum` x2 (N m s).

    ``momentum`` > 0 points along +x2, the orbit normal at the nominal attitude.
    """

    momentum: jax.Array = eqx.field(converter=as_float_array)

    def __check_init__(self):
        check_range("control.wheel_momentum", self.momentum)

    def __call__(self, t, state: State, dcm, coeffs, orbit: Orbit):
        h_w = jnp.stack([0.0 * self.momentum, self.momentum, 0.0 * self.momentum])
        return -jnp.cross(state.omega, h_w)


def wheel_jacobi_integral(coeffs, orbit: Orbit, y, momentum):
    """J_w = J - nu' (C z2) . h_w (J), conserved with a ``BiasWheel`` on a circular orbit."""
    s = split_state(y, coeffs.n_coordinates)
    dcm = dcm_from_quat(s.quaternion)
    nudot = orbit.true_anomaly_rate(s.true_anomaly)
    return jacobi_integral(coeffs, orbit, y) - nudot * dcm[1, 1] * momentum


class TiltedDipole(eqx.Module):
    """The Earth's magnetic field as a tilted dipole rotating with the Earth.

    **Arguments:** `moment` (A m^2, > 0), `tilt` (rad, colatitude of the geomagnetic north pole,
    in [0, pi]), `longitude` (rad, its east longitude), `earth_rate` (rad/s), `greenwich_angle`
    (rad, Greenwich meridian from ECI x at t = 0).
    """

    moment: jax.Array = eqx.field(converter=as_float_array, default=EARTH_DIPOLE_MOMENT)
    tilt: jax.Array = eqx.field(converter=as_float_array, default=EARTH_DIPOLE_TILT)
    longitude: jax.Array = eqx.field(converter=as_float_array, default=EARTH_DIPOLE_LONGITUDE)
    earth_rate: jax.Array = eqx.field(converter=as_float_array, default=EARTH_ROTATION_RATE)
    greenwich_angle: jax.Array = eqx.field(converter=as_float_array, default=0.0)

    def __check_init__(self):
        check_range("control.dipole_moment", self.moment, gt=0)
        check_range("control.dipole_tilt", self.tilt, ge=0, le=float(np.pi))
        check_range("control.dipole_longitude", self.longitude)
        check_range("control.earth_rate", self.earth_rate)
        check_range("control.greenwich_angle", self.greenwich_angle)

    def moment_eci(self, t):
        """The dipole moment vector (A m^2, ECI) at time t (s): towards geographic south."""
        lon = self.longitude + self.greenwich_angle + self.earth_rate * t
        st = jnp.sin(self.tilt)
        north_pole = jnp.stack([st * jnp.cos(lon), st * jnp.sin(lon), jnp.cos(self.tilt)])
        return -self.moment * north_pole

    def field_eci(self, t, r_eci):
        """B (T, ECI) at position r_eci (m, ECI) and time t (s)."""
        m = self.moment_eci(t)
        r2 = r_eci @ r_eci
        r = jnp.sqrt(r2)
        return MU0_OVER_4PI * (3.0 * (m @ r_eci) * r_eci / r2 - m) / (r2 * r)


class MagneticDamper(AbstractTorqueLaw):
    """Magnetic libration damper: m = k (w_rel x B_body) (smoothly limited), M^C = m x B_body.

    **Arguments:** `gain` k (A m^2 s / T), >= 0; `orbit`: accepted for compatibility and not
    needed (the satellite's position is that of the orbit the law is evaluated with); `field` a
    ``TiltedDipole``; `max_dipole` m_max (A m^2), > 0, or ``inf`` for no saturation.
    """

    gain: jax.Array
    field: TiltedDipole
    max_dipole: jax.Array

    def __init__(self, gain, orbit: Orbit | None = None, field=None, max_dipole=np.inf):
        del orbit
        self.gain = as_float_array(gain)
        self.field = TiltedDipole() if field is None else field
        self.max_dipole = as_float_array(max_dipole)

    def __check_init__(self):
        check_range("control.bdot_gain", self.gain, ge=0)
        check_range("control.max_dipole", self.max_dipole, gt=0, finite=False)

    def field_body(self, t, state: State, dcm, orbit: Orbit):
        """B in body axes (T) at the satellite's position on `orbit`."""
        r_eci, _, z = orbit.frame(state.true_anomaly)
        return dcm @ (z.T @ self.field.field_eci(t, r_eci))

    def dipole(self, t, state: State, dcm, orbit: Orbit):
        """The (limited) commanded dipole m (A m^2, body axes)."""
        b = self.field_body(t, state, dcm, orbit)
        m = self.gain * jnp.cross(relative_rate(orbit, state, dcm), b)
        return m / jnp.sqrt(1.0 + (m @ m) / self.max_dipole**2)

    def __call__(self, t, state: State, dcm, coeffs, orbit: Orbit):
        b = self.field_body(t, state, dcm, orbit)
        return jnp.cross(self.dipole(t, state, dcm, orbit), b)


# --- the optional TOML table [control] ---------------------------------------------------------


def component_laws(law) -> tuple:
    """The individual torque laws of a law (a ``SumTorque``'s terms, or the law itself)."""
    return law.laws if isinstance(law, SumTorque) else (law,)


def check_linearisable(law, command: str, target: str) -> None:
    """Raise ``ValueError`` if `law` contains the time-varying magnetic damper, which has no
    constant-coefficient linearisation (`command`, `target`: for the one-line message)."""
    if law is not None and any(isinstance(x, MagneticDamper) for x in component_laws(law)):
        raise ValueError(
            f"{command}: the magnetic damper (control.bdot_gain) is time-varying along the orbit "
            f"and has no constant-coefficient linearisation; set bdot_gain = 0 for the {target}"
        )


TABLE = CONTROL_TABLE  # the [control] table's keys and their kinds (``_toml_names``)

CONTROL_TOML_EXAMPLE = """\
[control]                       # optional: guidance/damping torques M^C (all off unless given)
rate_gain = 0.0                 # K_d (N m s), >= 0, scalar or [K1, K2, K3]: M = -K_d w_rel
rate_sensor = "hub"             # "hub" (collocated) or "tip" (mean boom-tip frame rate)
wheel_momentum = 0.0            # h (N m s) of a constant-speed wheel along +x2: M = -w x h x2
bdot_gain = 0.0                 # k (A m^2 s / T), >= 0: m = k (w_rel x B), M = m x B
# max_dipole = 10.0             # m_max (A m^2), > 0: smooth limit of |m|; omit for none
dipole_moment = 7.94e22         # Earth dipole (A m^2), > 0
dipole_tilt = 0.19199           # colatitude of the geomagnetic north pole (rad), ~11 deg
dipole_longitude = -1.26711     # its east longitude (rad), ~-72.6 deg
earth_rate = 7.2921159e-5       # Earth rotation rate (rad/s)
greenwich_angle = 0.0           # Greenwich meridian from ECI x at t = 0 (rad)
"""


def from_table(table: dict):
    """The torque law of a ``[control]`` table: the sum of the laws whose gain is non-zero.

    **Raises:** ``ValueError`` naming the field (``control.rate_gain`` ...) for values out of range.
    """
    laws = []
    gain = table.get("rate_gain", 0.0)
    sensor = table.get("rate_sensor", "hub")
    law = RateDamping(gain, sensor)  # checks gain and sensor
    if np.any(np.asarray(gain) != 0):
        laws.append(law)
    h = table.get("wheel_momentum", 0.0)
    wheel = BiasWheel(h)  # checks the momentum
    if np.any(np.asarray(h, float) != 0):  # the table's value: this builder may run under jit
        laws.append(wheel)
    field = TiltedDipole(
        table.get("dipole_moment", EARTH_DIPOLE_MOMENT),
        table.get("dipole_tilt", EARTH_DIPOLE_TILT),
        table.get("dipole_longitude", EARTH_DIPOLE_LONGITUDE),
        table.get("earth_rate", EARTH_ROTATION_RATE),
        table.get("greenwich_angle", 0.0),
    )
    k = table.get("bdot_gain", 0.0)
    damper = MagneticDamper(k, field=field, max_dipole=table.get("max_dipole", np.inf))
    if k != 0:
        laws.append(damper)
    if not laws:
        return NoTorque()
    return laws[0] if len(laws) == 1 else SumTorque(tuple(laws))


__all__ = [
    "BiasWheel",
    "MagneticDamper",
    "RateDamping",
    "TiltedDipole",
    "from_table",
    "rate_damping",
    "relative_rate",
    "tip_rotation",
    "wheel_jacobi_integral",
]
