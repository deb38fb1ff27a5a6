"""Aerodynamic drag torque and generalized forces on the booms (optional ``[aero]`` load).

Model (beyond the seed). Free-molecular drag in the simplest "drag-only"
form: every surface element moving at velocity v relative to the atmosphere feels

    dF = -1/2 rho C_D dA_proj |v| v,

a force along the flow, with dA_proj the element's area projected on the plane normal to v
(no lift, no shadowing between parts). The satellite is split into

- the hub: a box of sides (a, b, c) along x1, x2, x3 centred at ``hub_offset`` from the hub's
  centre of mass P; A_proj = b c |v1| + a c |v2| + a b |v3| (per unit |v|). Each lit face pushes at
  its centre +-(a/2, b/2, c/2) e_i with a force proportional to A_i |v_i|, and since A_i (side_i /
  2) = abc / 2 for every face the face torques about the box centre sum to (abc/2) v x v = 0:
  the box acts at its centre. Its velocity is that of the box centre;
- each boom: a cylinder of diameter d; per unit length A_proj = d |sin a| with a the angle
  between the flow and the local (deflected) boom axis t = e_b + sum_k U_k'(s) q_k / L, so
  f(s) = -1/2 rho C_D d |v(s) x t(s)| v(s) (N/m);
- each tip mass: a sphere of diameter D, F = -1/2 rho C_D (pi D^2 / 4) |v| v.

Velocities (body axes): v(p) = v_C + w x (p - c) + sum_k U_k q'_k - a.q'/M, with v_C the
centre-of-mass velocity of the Keplerian orbit (``Orbit.frame``), rotated to body axes by
v_body = C z^T v_eci (z the orbital axes in ECI, C the DCM), minus the corotating atmosphere
omega_E e_z x r_eci when ``corotating`` (evaluated at the centre of mass: omega_E x (p - c) is
~1e-3 m/s and neglected); w the inertial body rate; U_k q'_k the bending rate; c(q) = c0 + a.q / M
the centre of mass of the deformed satellite (a_k = int U_k dm, ``coeffs.a1``). Positions are
p = r0_b + L s e_b + sum_k U_k q_k, to first order in q (the second-order foreshortening is
left out of this small load).

Results about the satellite's centre of mass C, body axes:

- torque tau = int (p - c) x dF over booms, tips and hub;
- generalized forces Q_k = int f . dp/dq_k = L int_0^1 f(s) . U_k(s) ds + F_tip . U_k(1) - F . a_k / M,
  the virtual work of the drag through the CoM-relative displacement dp/dq_k - a_k / M of the
  free body (the last term is the recoil: F accelerates the centre of mass, and the frame that
  moves with it adds the inertial load -F dm / M). The boom integral uses Gauss-Legendre
  quadrature on [0, 1] at the nodes of the coefficients' ``ModeSamples`` (``Coefficients.shapes``:
  the very mode shapes of the equations of motion, per bending plane).

Atmosphere: exponential rho(h) = rho0 exp(-(h - h0) / H) or a table of (h_i, rho_i)
interpolated linearly in log rho (log-linearly extrapolated from the end segments), with the
altitude h = |r_eci| - ``EARTH_RADIUS`` (spherical Earth). The drag force is not fed back into
the orbit (the orbit stays Keplerian; at 400 km the decay is ~100 m per orbit). Units SI.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._toml_names import AERO_TABLE
from ._checks import as_float_array, check_range, concrete
from ._coefficients import SHAPE_NODES
from ._dynamics import AbstractLoad, State
from ._orbit import EARTH_RADIUS, Orbit
from ._satellite import Satellite

EARTH_ROTATION_RATE = 7.2921159e-5  # rad/s, sidereal

# Defaults of the [aero] table. The exponential atmosphere is the 800-900 km band of the
# CIRA-72-based table in Vallado, "Fundamentals of Astrodynamics and Applications", Table 8-4.
DEFAULTS = {
    "reference_density": 1.170e-14,  # kg/m^3 at the reference altitude
    "reference_altitude": 800e3,  # m
    "scale_height": 124.64e3,  # m
    "drag_coefficient": 2.2,
    # A uniform box with about the default hub's principal inertia [10, 12, 8] kg m^2 at 100 kg.
    "hub_size": [0.8, 0.6, 0.9],  # m, along x1, x2, x3
    "hub_offset": [0.0, 0.0, 0.0],  # m, the box centre from the hub's centre of mass
    "boom_diameter": 0.0127,  # m, a 1/2-inch STEM tube
    "tip_diameter": 0.2,  # m
    "corotating": False,
    "earth_rate": EARTH_ROTATION_RATE,  # rad/s
}

TABLE = AERO_TABLE  # the [aero] table's keys and their kinds (``_toml_names``)

AERO_TOML_EXAMPLE = """\
[aero]                          # optional: aerodynamic torque and boom drag (off unless given)
reference_density = 1.170e-14   # rho0 (kg/m^3), > 0, exponential atmosphere ...
reference_altitude = 800e3      # h0 (m)
scale_height = 124.64e3         # H (m), > 0 (defaults: Vallado Table 8-4, 800-900 km band)
# density_table = [[300e3, 2.4e-11], [500e3, 5.2e-13], [900e3, 5.0e-15]]  # ... or [altitude (m), density (kg/m^3)] rows, >= 2, altitudes increasing
drag_coefficient = 2.2          # C_D, > 0
hub_size = [0.8, 0.6, 0.9]      # hub box sides along x1, x2, x3 (m), >= 0 (~ the default hub's inertia)
hub_offset = [0.0, 0.0, 0.0]    # box centre relative to the hub's centre of mass (m)
boom_diameter = 0.0127          # d (m), >= 0
tip_diameter = 0.2              # tip spheres' diameter D (m), >= 0
corotating = false              # subtract the corotating atmosphere omega_E e_z x r
earth_rate = 7.2921159e-5       # omega_E (rad/s), Earth rotation rate
"""


class ExponentialAtmosphere(eqx.Module):
    """rho(h) = rho0 exp(-(h - h0) / H).

    **Arguments:**

    - `reference_density`: rho0 (kg/m^3), > 0.
    - `reference_altitude`: h0 (m).
    - `scale_height`: H (m), > 0.
    """

    reference_density: jax.Array = eqx.field(
        converter=as_float_array, default=DEFAULTS["reference_density"]
    )
    reference_altitude: jax.Array = eqx.field(
        converter=as_float_array, default=DEFAULTS["reference_altitude"]
    )
    scale_height: jax.Array = eqx.field(converter=as_float_array, default=DEFAULTS["scale_height"])

    def __check_init__(self):
        check_range("aero.reference_density", self.reference_density, gt=0)
        check_range("aero.reference_altitude", self.reference_altitude)
        check_range("aero.scale_height", self.scale_height, gt=0)

    def density(self, altitude_m):
        """Density (kg/m^3) at altitude `altitude_m` (m)."""
        return self.reference_density * jnp.exp(
            -(altitude_m - self.reference_altitude) / self.scale_height
        )


class TabulatedAtmosphere(eqx.Module):
    """Density interpolated linearly in log rho between tabulated altitudes.

    **Arguments:**

    - `altitude`: h_i (m), shape (K,), K >= 2, strictly increasing.
    - `density`: rho_i (kg/m^3), shape (K,), > 0.

    Outside [h_1, h_K] the end segments are extrapolated (exponentially in h).
    """

    altitude: jax.Array
    log_density: jax.Array

    def __init__(self, altitude, density):
        self.altitude = jnp.asarray(altitude, float)
        h, rho = concrete(self.altitude), concrete(jnp.asarray(density, float))
        if h is not None and rho is not None:
            if h.ndim != 1 or rho.shape != h.shape or h.shape[0] < 2:
                raise ValueError(
                    "aero.density_table must be a list of at least 2 rows [altitude_m, density]"
                )
            check_range("aero.density_table[altitude]", h)
            check_range("aero.density_table[density]", rho, gt=0)
            if np.any(np.diff(h) <= 0):
                raise ValueError(
                    f"aero.density_table altitudes = {h.tolist()}: must be strictly increasing"
                )
        self.log_density = jnp.log(jnp.asarray(density, float))

    def density(self, altitude_m):
        """Density (kg/m^3) at altitude `altitude_m` (m)."""
        h = self.altitude
        i = jnp.clip(jnp.searchsorted(h, altitude_m) - 1, 0, h.shape[0] - 2)
        slope = (self.log_density[i + 1] - self.log_density[i]) / (h[i + 1] - h[i])
        return jnp.exp(self.log_density[i] + slope * (altitude_m - h[i]))


def _safe_norm(x):
    # |x| with a finite gradient at x = 0 (flow exactly along a boom); the floor, 1e-9 m/s, is
    # far below any flow speed here.
    return jnp.sqrt(jnp.sum(x * x, axis=-1) + 1e-18)


class AeroState(eqx.Module):
    """Diagnostics of one drag evaluation (body axes, about the centre of mass C).

    `torque` (3,) N m; `generalized_force` (N,) N; `force` (3,) total drag (N); `density`
    (kg/m^3); `altitude` (m); `velocity` (3,) centre-of-mass velocity relative to the
    atmosphere (m/s).
    """

    torque: jax.Array
    generalized_force: jax.Array
    force: jax.Array
    density: jax.Array
    altitude: jax.Array
    velocity: jax.Array


class AeroLoad(AbstractLoad):
    """Free-molecular drag on hub, booms and tip masses (see the module docstring).

    Build it with ``aero_load(...)``; the boom's mode shapes and quadrature nodes come from the
    ``Coefficients`` it is evaluated with (``Coefficients.shapes``). The fields:

    - `atmosphere`: ``ExponentialAtmosphere`` or ``TabulatedAtmosphere``.
    - `drag_coefficient`: C_D, > 0.
    - `hub_size`: [a, b, c] (m) box sides along x1, x2, x3, each >= 0.
    - `hub_offset`: (3,) box centre from the hub's centre of mass (m).
    - `boom_diameter`: d (m), >= 0. `tip_diameter`: D (m), >= 0.
    - `earth_rate`: omega_E (rad/s), used when `corotating` (static) is true.
    """

    atmosphere: eqx.Module
    drag_coefficient: jax.Array
    hub_size: jax.Array
    hub_offset: jax.Array
    boom_diameter: jax.Array
    tip_diameter: jax.Array
    earth_rate: jax.Array
    corotating: bool = eqx.field(static=True, default=False)

    n_aux = 0

    def __check_init__(self):
        check_range("aero.drag_coefficient", self.drag_coefficient, gt=0)
        if np.shape(self.hub_size) != (3,):
            raise ValueError(
                f"aero.hub_size must be [a, b, c] (m), got shape {np.shape(self.hub_size)}"
            )
        if np.shape(self.hub_offset) != (3,):
            raise ValueError(
                f"aero.hub_offset must have 3 entries (m), got shape {np.shape(self.hub_offset)}"
            )
        check_range("aero.hub_size", self.hub_size, ge=0)
        check_range("aero.hub_offset", self.hub_offset)
        check_range("aero.boom_diameter", self.boom_diameter, ge=0)
        check_range("aero.tip_diameter", self.tip_diameter, ge=0)
        check_range("aero.earth_rate", self.earth_rate)

    def initial_aux(self, coeffs, orbit):
        return jnp.zeros(0)

    def __call__(self, t, state: State, aux, dcm, coeffs, orbit):
        out = aero_forces(self, state, dcm, coeffs, orbit)
        return out.torque, out.generalized_force, jnp.zeros(0, state.omega.dtype)


def aero_load(
    satellite: Satellite | None = None,
    *,
    atmosphere: eqx.Module | None = None,
    drag_coefficient=DEFAULTS["drag_coefficient"],
    hub_size=DEFAULTS["hub_size"],
    hub_offset=DEFAULTS["hub_offset"],
    boom_diameter=DEFAULTS["boom_diameter"],
    tip_diameter=DEFAULTS["tip_diameter"],
    corotating: bool = False,
    earth_rate=EARTH_ROTATION_RATE,
    n_quad: int = SHAPE_NODES,
) -> AeroLoad:
    """The drag load of a satellite.

    **Arguments:**

    - `satellite`: accepted for compatibility and not needed: the load reads the boom mode
      shapes from the coefficients it is evaluated with, so one load serves any satellite.
    - `atmosphere`: ``ExponentialAtmosphere`` (default: the 800 km band, see ``DEFAULTS``) or
      ``TabulatedAtmosphere``.
    - `drag_coefficient`, `hub_size` (m), `hub_offset` (m), `boom_diameter` (m),
      `tip_diameter` (m), `corotating`, `earth_rate` (rad/s): see ``AeroLoad``.
    - `n_quad`: Gauss-Legendre nodes along each boom: those of ``Coefficients.shapes``
      (``SHAPE_NODES``); another number is refused.

    **Returns:** an ``AeroLoad`` to pass in ``simulate(..., loads=(load,))``.
    """
    if n_quad != SHAPE_NODES:
        raise ValueError(
            f"aero n_quad = {n_quad!r}: the drag quadrature uses the {SHAPE_NODES} nodes of the "
            "coefficients' mode samples (Coefficients.shapes)"
        )
    del satellite
    return AeroLoad(
        atmosphere=ExponentialAtmosphere() if atmosphere is None else atmosphere,
        drag_coefficient=jnp.asarray(drag_coefficient, float),
        hub_size=jnp.asarray(hub_size, float),
        hub_offset=jnp.asarray(hub_offset, float),
        boom_diameter=jnp.asarray(boom_diameter, float),
        tip_diameter=jnp.asarray(tip_diameter, float),
        earth_rate=jnp.asarray(earth_rate, float),
        corotating=bool(corotating),
    )


def relative_velocity(load: AeroLoad, orbit: Orbit, nu, dcm):
    """Centre-of-mass velocity relative to the atmosphere in body axes (m/s), and the altitude (m).

    v_body = C z^T (v_eci - [omega_E e_z x r_eci if corotating]).
    """
    r, v, z = orbit.frame(nu)
    if load.corotating:
        v = v - load.earth_rate * jnp.stack([-r[1], r[0], jnp.zeros_like(r[0])])
    return dcm @ (z.T @ v), jnp.sqrt(r @ r) - EARTH_RADIUS


@eqx.filter_jit
def aero_forces(load: AeroLoad, state: State, dcm, coeffs, orbit: Orbit) -> AeroState:
    """Drag torque about the centre of mass and generalized forces at one state.

    **Arguments:** the load; `state` (``flexsat.State``); `dcm` (3, 3) orbital-to-body; the
    satellite's ``Coefficients``; the ``Orbit``.

    **Returns:** an ``AeroState``.
    """
    c = coeffs
    shapes = c.shapes
    n = shapes.phi.shape[1]
    mass = c.mass
    length = c.length
    qb = state.q.reshape(2, 2, n)  # boom, plane, mode
    qdb = state.qdot.reshape(2, 2, n)
    x2 = jnp.broadcast_to(jnp.array([0.0, 1.0, 0.0]), (2, 3))
    dirs = jnp.stack([c.inplane, x2], axis=1)  # (boom, plane, 3)
    cm = c.c0 + c.a1.T @ state.q / mass  # centre of mass from P (first order)
    cm_rate = c.a1.T @ state.qdot / mass

    v_c, altitude = relative_velocity(load, orbit, state.true_anomaly, dcm)
    rho = load.atmosphere.density(altitude)
    kq = 0.5 * rho * load.drag_coefficient
    w = state.omega

    # Booms at the quadrature nodes: (boom, node, 3).
    defl = jnp.einsum("bpa,pam,bpi->bmi", qb, shapes.phi, dirs)
    defl_rate = jnp.einsum("bpa,pam,bpi->bmi", qdb, shapes.phi, dirs)
    tangent = c.axes[:, None, :] + jnp.einsum("bpa,pam,bpi->bmi", qb, shapes.dphi, dirs) / length
    pos = (
        c.roots[:, None, :] + length * shapes.nodes[None, :, None] * c.axes[:, None, :] + defl - cm
    )
    vel = v_c + jnp.cross(w, pos) + defl_rate - cm_rate
    f = -kq * load.boom_diameter * _safe_norm(jnp.cross(vel, tangent))[..., None] * vel  # N/m
    fw = f * (length * shapes.weights)[None, :, None]  # quadrature-weighted forces (N)

    # Tip spheres: (boom, 3).
    tip_pos = c.roots + length * c.axes + jnp.einsum("bpa,pa,bpi->bi", qb, shapes.tip, dirs) - cm
    tip_vel = (
        v_c + jnp.cross(w, tip_pos) + jnp.einsum("bpa,pa,bpi->bi", qdb, shapes.tip, dirs) - cm_rate
    )
    sphere = 0.25 * jnp.pi * load.tip_diameter**2
    f_tip = -kq * sphere * _safe_norm(tip_vel)[:, None] * tip_vel

    # Hub box, acting at its centre (the face torques about it cancel, module docstring).
    a, b, cc = load.hub_size[0], load.hub_size[1], load.hub_size[2]
    hub_pos = load.hub_offset - cm
    hub_vel = v_c + jnp.cross(w, hub_pos) - cm_rate
    proj = jnp.stack([b * cc, a * cc, a * b]) @ jnp.abs(hub_vel)  # A_proj |v| (m^3/s)
    f_hub = -kq * proj * hub_vel

    force = fw.sum((0, 1)) + f_tip.sum(0) + f_hub
    torque = (
        jnp.cross(pos, fw).sum((0, 1))
        + jnp.cross(tip_pos, f_tip).sum(0)
        + jnp.cross(hub_pos, f_hub)
    )
    # Q_bpa = sum_m (L w_m f_bm . d_bp) phi_a(s_m) + (f_tip_b . d_bp) phi_a(1).
    q_boom = jnp.einsum("bmi,bpi,pam->bpa", fw, dirs, shapes.phi) + jnp.einsum(
        "bi,bpi,pa->bpa", f_tip, dirs, shapes.tip
    )
    gen = q_boom.reshape(-1) - c.a1 @ force / mass
    return AeroState(torque, gen, force, rho, altitude, v_c)


def from_table(table: dict) -> AeroLoad:
    """Build the ``AeroLoad`` of a parsed ``[aero]`` TOML table (keys in ``TABLE``)."""
    exp_keys = ("reference_density", "reference_altitude", "scale_height")
    if "density_table" in table:
        given = [k for k in exp_keys if k in table]
        if given:
            raise ValueError(
                f"aero.density_table and aero.{given[0]} are both given: give a table or the "
                "exponential model's reference_density, reference_altitude, scale_height"
            )
        rows = table["density_table"]
        if len(rows) < 2 or any(len(r) != 2 for r in rows):
            raise ValueError(
                f"aero.density_table = {rows!r}: must be at least 2 rows [altitude_m, density_kg_m3]"
            )
        atmosphere = TabulatedAtmosphere([r[0] for r in rows], [r[1] for r in rows])
    else:
        atmosphere = ExponentialAtmosphere(*(table.get(k, DEFAULTS[k]) for k in exp_keys))
    opts = {**DEFAULTS, **table}
    return aero_load(
        atmosphere=atmosphere,
        drag_coefficient=opts["drag_coefficient"],
        hub_size=opts["hub_size"],
        hub_offset=opts["hub_offset"],
        boom_diameter=opts["boom_diameter"],
        tip_diameter=opts["tip_diameter"],
        corotating=opts["corotating"],
        earth_rate=opts["earth_rate"],
    )
