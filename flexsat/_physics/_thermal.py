"""Solar thermal bending of the booms: a ``Load`` with the booms' thermal curvature as states.

Model (the uncoupled thermal-structural analysis of a thin-walled circular tube, E.A. Thornton
and Y.A. Kim, "Thermally induced bending vibrations of a flexible rolled-up solar array",
J. Spacecraft Rockets 30(4), 438-448, 1993; E.A. Thornton, "Thermal Structures for Aerospace
Applications", AIAA 1996, ch. 11). A tube of radius R and wall thickness h << R, conductivity
k, absorptivity alpha_s, emissivity eps, in sunlight of flux S (W/m^2) whose direction makes the
angle beta with the tube's axis. The wall element at circumferential angle phi (phi = 0 facing
the Sun) absorbs alpha_s S sin(beta) max(cos phi, 0); its heat balance, with circumferential
conduction and the radiation linearised about a mean temperature T_m, is

    rho c h dT/dt = (k h / R^2) d^2T/dphi^2 + alpha_s S sin(beta) max(cos phi, 0)
                    - 4 eps sigma T_m^3 (T - T_m) + const.

Only the cos(phi) harmonic of the temperature bends the tube; the first Fourier coefficient of
max(cos phi, 0) is 1/2, so that harmonic T_1 cos(phi) obeys tau T_1' = T_1* - T_1 with

    T_1* = alpha_s S sin(beta) R^2 / (2 (k h + 4 eps sigma T_m^3 R^2)),
    tau  = rho c h / (k h / R^2 + 4 eps sigma T_m^3),

and the thermal curvature is kappa = alpha_T int T y dA / I = alpha_T T_1 / R (y = R cos phi,
I = pi R^3 h), i.e. in steady state

    kappa* = alpha_T alpha_s S sin(beta) R / (2 (k h + 4 eps sigma T_m^3 R^2))   (1/m),

uniform along the boom. The hot side faces the Sun and expands, so the boom curves away from it:
with s the unit vector to the Sun in body axes, the curvature in the bending direction d of a boom
(d = t_b in-plane, x2 out-of-plane; both perpendicular to the boom's axis e, so s.d is the
component on d of s - (s.e) e, whose length is sin(beta)) is

    kappa*_d = -C s.d,   C = alpha_T alpha_s S R / (2 (k h + 4 eps sigma T_m^3 R^2)),

times the illumination (``_sun.illumination``: 0 in the Earth's shadow). The four curvatures
[boom 1 in-plane, boom 1 out-of-plane, boom 2 in-plane, boom 2 out-of-plane] are the load's
auxiliary states, kappa' = (kappa* - kappa) / tau, starting from isothermal booms (kappa = 0) at
t = 0. The deflection does not change the heating (no thermal flutter feedback) and the hub does
not shade the booms.

Generalized force. With w the deflection in direction d, x = L s along the boom, the elastic
energy with a uniform thermal curvature kappa is 1/2 EJ int_0^L (w'' - kappa)^2 dx, so the modal
coordinates of that boom and plane receive, exactly for any assumed modes phi_a(s),

    Q_a = -d/dq_a [- EJ kappa int_0^L w'' dx] = (EJ kappa / L) (phi_a'(1) - phi_a'(0)),

and no torque (the thermal stresses are internal). Its static solution on a clamped boom is
w = kappa x^2 / 2 (tip kappa L^2 / 2), which the assumed modes approach as n grows and reproduce
exactly for the polynomial shapes. Units: SI (m, s, K, W).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._toml_names import THERMAL_TABLE
from ._checks import as_float_array, check_range, concrete
from ._dynamics import AbstractLoad, State
from ._satellite import Satellite
from ._sun import annual_sun_direction, illumination

SUN_MODELS = ("inertial", "annual")
STEFAN_BOLTZMANN = 5.670374419e-8  # W / (m^2 K^4)

# Defaults: the default satellite's 12.7 mm BeCu STEM booms (0.02 kg/m, EJ ~ 5 N m^2) seen as
# closed thin-walled tubes: R = 6.35 mm, h = 0.06 mm (2 pi R h rho = 0.02 kg/m), bare polished
# BeCu.
DEFAULTS = {
    "sun_model": "inertial",
    "sun_direction": [1.0, 0.0, 0.0],  # ECI; +x: the Sun at the March equinox
    "day_of_year": 79.0,  # days since 1 January 0h UT (annual model only)
    "shadow_width": 7000.0,  # m
    "absorptivity": 0.3,  # solar absorptivity alpha_s (bare BeCu; ~0.1 silver plated)
    "emissivity": 0.05,  # infrared emissivity eps
    "solar_flux": 1361.0,  # W/m^2 at 1 AU
    "expansion_coefficient": 17.0e-6,  # alpha_T (1/K), BeCu
    "conductivity": 105.0,  # k (W/m/K), BeCu C17200
    "wall_thickness": 6.0e-5,  # h (m)
    "tube_radius": 6.35e-3,  # R (m)
    "mean_temperature": 300.0,  # T_m (K) of the radiation linearisation
    "density": 8250.0,  # rho (kg/m^3), BeCu, for the default time constant
    "specific_heat": 420.0,  # c (J/kg/K), BeCu, for the default time constant
}

TABLE = THERMAL_TABLE  # the [thermal] table's keys and their kinds (``_toml_names``)

THERMAL_TOML_EXAMPLE = """\
[thermal]                       # optional: solar thermal bending of the booms (off unless given)
sun_model = "inertial"          # "inertial" (fixed sun_direction) or "annual" (mean Sun on day_of_year)
sun_direction = [1.0, 0.0, 0.0] # vector to the Sun in ECI, non-zero (inertial model); +x: March equinox
# day_of_year = 79.0            # days since 1 January 0h UT at t = 0, in [0, 366] (annual model)
shadow_width = 7000.0           # width w of the smoothed shadow edge (m), > 0
absorptivity = 0.3              # solar absorptivity alpha_s, in [0, 1] (bare BeCu; ~0.1 silver plated)
emissivity = 0.05               # infrared emissivity eps, in [0, 1]
solar_flux = 1361.0             # S (W/m^2), >= 0, at 1 AU
expansion_coefficient = 17.0e-6 # alpha_T (1/K), BeCu
conductivity = 105.0            # k (W/m/K), > 0, BeCu C17200
wall_thickness = 6.0e-5         # h (m), in (0, R]
tube_radius = 6.35e-3           # R (m), > 0 (12.7 mm STEM)
mean_temperature = 300.0        # T_m (K), > 0, of the radiation linearisation
# time_constant = 1.33          # tau (s), > 0; default rho c h / (k h / R^2 + 4 eps sigma T_m^3)
density = 8250.0                # rho (kg/m^3), > 0, BeCu: only for the default time constant
specific_heat = 420.0           # c (J/kg/K), > 0, BeCu: only for the default time constant
"""


class ThermalBending(AbstractLoad):
    """Solar thermal bending of both booms (module docstring), an optional ``Load`` with four
    auxiliary states: the thermal curvatures (1/m) [boom 1 in-plane, boom 1 out-of-plane,
    boom 2 in-plane, boom 2 out-of-plane]. Build it with ``thermal_bending``.

    **Arguments** (SI; the names are those of the ``[thermal]`` TOML table):

    - `absorptivity`: alpha_s in [0, 1]; `emissivity`: eps in [0, 1].
    - `solar_flux`: S (W/m^2), >= 0.
    - `expansion_coefficient`: alpha_T (1/K), finite.
    - `conductivity`: k (W/m/K), > 0; `wall_thickness`: h (m), in (0, R]; `tube_radius`: R (m),
      > 0; `mean_temperature`: T_m (K), > 0.
    - `time_constant`: tau (s), > 0, the lag of the curvature behind the heating.
    - `shadow_width`: w (m), > 0, of the smooth shadow boundary (``illumination``).
    - `sun_direction`: (3,) ECI vector to the Sun, non-zero (``"inertial"`` model; normalised).
    - `day_of_year`: d0 in [0, 366], days since 1 January 0h UT at t = 0 (``"annual"`` model).
    The booms' EJ and mode shapes come from the ``Coefficients`` the load is evaluated with
    (``Coefficients.bending_stiffness`` and ``.shapes``), so one load serves any satellite.
    - `sun_model`: ``"inertial"`` or ``"annual"`` (static).
    """

    absorptivity: jax.Array = eqx.field(converter=as_float_array)
    emissivity: jax.Array = eqx.field(converter=as_float_array)
    solar_flux: jax.Array = eqx.field(converter=as_float_array)
    expansion_coefficient: jax.Array = eqx.field(converter=as_float_array)
    conductivity: jax.Array = eqx.field(converter=as_float_array)
    wall_thickness: jax.Array = eqx.field(converter=as_float_array)
    tube_radius: jax.Array = eqx.field(converter=as_float_array)
    mean_temperature: jax.Array = eqx.field(converter=as_float_array)
    time_constant: jax.Array = eqx.field(converter=as_float_array)
    shadow_width: jax.Array = eqx.field(converter=as_float_array)
    sun_direction: jax.Array = eqx.field(converter=as_float_array)
    day_of_year: jax.Array = eqx.field(converter=as_float_array)
    sun_model: str = eqx.field(static=True, default="inertial")

    n_aux = 4

    def __check_init__(self):
        if self.sun_model not in SUN_MODELS:
            raise ValueError(
                f"thermal.sun_model = {self.sun_model!r}: must be one of {', '.join(SUN_MODELS)}"
            )
        check_range("thermal.absorptivity", self.absorptivity, ge=0, le=1)
        check_range("thermal.emissivity", self.emissivity, ge=0, le=1)
        check_range("thermal.solar_flux", self.solar_flux, ge=0)
        check_range("thermal.expansion_coefficient", self.expansion_coefficient)
        check_range("thermal.conductivity", self.conductivity, gt=0)
        check_range("thermal.tube_radius", self.tube_radius, gt=0)
        radius = concrete(self.tube_radius)
        check_range(
            "thermal.wall_thickness",
            self.wall_thickness,
            gt=0,
            le=None if radius is None else float(radius),
        )
        check_range("thermal.mean_temperature", self.mean_temperature, gt=0)
        check_range("thermal.time_constant", self.time_constant, gt=0)
        check_range("thermal.shadow_width", self.shadow_width, gt=0)
        check_range("thermal.day_of_year", self.day_of_year, ge=0, le=366)
        if np.shape(self.sun_direction) != (3,):
            raise ValueError(
                f"thermal.sun_direction must have 3 entries [x, y, z] (ECI), got shape "
                f"{np.shape(self.sun_direction)}"
            )
        check_range("thermal.sun_direction", self.sun_direction)
        s = concrete(self.sun_direction)
        if s is not None and not np.any(s != 0):
            raise ValueError(
                f"thermal.sun_direction = {s.tolist()}: must be a non-zero vector (ECI)"
            )

    def curvature_coefficient(self) -> jax.Array:
        """C = alpha_T alpha_s S R / (2 (k h + 4 eps sigma T_m^3 R^2)) (1/m): the steady
        curvature of a tube in full sunlight perpendicular to its axis."""
        radiation = 4.0 * self.emissivity * STEFAN_BOLTZMANN * self.mean_temperature**3
        return (
            self.expansion_coefficient
            * self.absorptivity
            * self.solar_flux
            * self.tube_radius
            / (2.0 * (self.conductivity * self.wall_thickness + radiation * self.tube_radius**2))
        )

    def sun_eci(self, t) -> jax.Array:
        """Unit vector from the Earth to the Sun (ECI) at time t (s) of the run."""
        if self.sun_model == "annual":
            return annual_sun_direction(self.day_of_year, t)
        return self.sun_direction / jnp.sqrt(self.sun_direction @ self.sun_direction)

    def sun_body(self, t, true_anomaly, dcm, orbit):
        """**Returns:** `(s_body (3,), illumination)`: the unit vector to the Sun in body axes and
        the illuminated fraction (0 in the Earth's shadow, 1 in sunlight)."""
        r_eci, _, z = orbit.frame(true_anomaly)
        s_eci = self.sun_eci(t)
        return dcm @ (z.T @ s_eci), illumination(r_eci, s_eci, self.shadow_width)

    def steady_curvature(self, t, state: State, dcm, coeffs, orbit) -> jax.Array:
        """kappa* (4,) (1/m): the curvatures the booms would reach in steady heating at this
        instant, ordered [boom 1 in-plane, boom 1 out-of-plane, boom 2 in-plane, boom 2
        out-of-plane]."""
        s_body, lit = self.sun_body(t, state.true_anomaly, dcm, orbit)
        x2 = jnp.array([0.0, 1.0, 0.0])
        dirs = jnp.stack([coeffs.inplane[0], x2, coeffs.inplane[1], x2])
        return -self.curvature_coefficient() * lit * (dirs @ s_body)

    def generalized_force(self, kappa, coeffs) -> jax.Array:
        """Q (N,) on the modal coordinates of the curvatures kappa (4,):
        Q = (EJ kappa / L) (phi_a'(1) - phi_a'(0)) for each boom, plane and mode."""
        shapes = coeffs.shapes
        change = shapes.tip_slope - shapes.root_slope  # (plane, mode)
        q = kappa.reshape(2, 2)[:, :, None] * change[None]  # (boom, plane, mode)
        return (coeffs.bending_stiffness / coeffs.length) * q.reshape(-1)

    def initial_aux(self, coeffs, orbit):
        """Isothermal booms at t = 0: kappa = 0."""
        return jnp.zeros(4)

    def __call__(self, t, state: State, aux, dcm, coeffs, orbit):
        kappa_ss = self.steady_curvature(t, state, dcm, coeffs, orbit)
        torque = jnp.zeros(3, state.omega.dtype)
        return torque, self.generalized_force(aux, coeffs), (kappa_ss - aux) / self.time_constant


def default_time_constant(
    wall_thickness=DEFAULTS["wall_thickness"],
    tube_radius=DEFAULTS["tube_radius"],
    conductivity=DEFAULTS["conductivity"],
    emissivity=DEFAULTS["emissivity"],
    mean_temperature=DEFAULTS["mean_temperature"],
    density=DEFAULTS["density"],
    specific_heat=DEFAULTS["specific_heat"],
):
    """tau = rho c h / (k h / R^2 + 4 eps sigma T_m^3) (s), the decay time of the tube's
    cos(phi) temperature harmonic (module docstring); ~1.3 s for the default BeCu booms."""
    radiation = 4.0 * emissivity * STEFAN_BOLTZMANN * mean_temperature**3
    return (
        density
        * specific_heat
        * wall_thickness
        / (conductivity * wall_thickness / tube_radius**2 + radiation)
    )


def thermal_bending(sat: Satellite | None = None, **keys) -> ThermalBending:
    """The ``ThermalBending`` load of the booms' tubes.

    **Arguments:**

    - `sat`: accepted for compatibility and not needed: the load reads the booms' EJ and
      assumed modes from the coefficients it is evaluated with.
    - `keys`: any of the ``[thermal]`` TOML keys (``DEFAULTS``; ``time_constant`` defaults to
      ``default_time_constant`` of the given tube, density and specific heat). Arrays may be
      traced (the load is differentiable in every number).

    **Returns:** a ``ThermalBending``.

    **Raises:** ``ValueError`` naming the ``thermal.*`` field for an unknown key or a value out of
    range.
    """
    unknown = sorted(set(keys) - set(TABLE))
    if unknown:
        raise ValueError(
            f"thermal.{unknown[0]}: unknown key; allowed keys in [thermal]: {', '.join(TABLE)}"
        )
    model = keys.get("sun_model", DEFAULTS["sun_model"])
    if model == "inertial" and "day_of_year" in keys:
        raise ValueError(
            "thermal.day_of_year: only used with thermal.sun_model = 'annual' (give "
            "thermal.sun_direction for the 'inertial' model)"
        )
    if model == "annual" and "sun_direction" in keys:
        raise ValueError(
            "thermal.sun_direction: only used with thermal.sun_model = 'inertial' (give "
            "thermal.day_of_year for the 'annual' model)"
        )
    v = {**DEFAULTS, **keys}
    check_range("thermal.density", v["density"], gt=0)
    check_range("thermal.specific_heat", v["specific_heat"], gt=0)
    tau = keys.get("time_constant")
    if tau is None:
        tau = default_time_constant(
            v["wall_thickness"],
            v["tube_radius"],
            v["conductivity"],
            v["emissivity"],
            v["mean_temperature"],
            v["density"],
            v["specific_heat"],
        )
    del sat
    return ThermalBending(
        absorptivity=v["absorptivity"],
        emissivity=v["emissivity"],
        solar_flux=v["solar_flux"],
        expansion_coefficient=v["expansion_coefficient"],
        conductivity=v["conductivity"],
        wall_thickness=v["wall_thickness"],
        tube_radius=v["tube_radius"],
        mean_temperature=v["mean_temperature"],
        time_constant=tau,
        shadow_width=v["shadow_width"],
        sun_direction=v["sun_direction"],
        day_of_year=v["day_of_year"],
        sun_model=model,
    )


def from_table(table: dict) -> ThermalBending:
    """The ``[thermal]`` TOML table's builder (``flexsat.config``)."""
    return thermal_bending(**table)
