"""The built-in configuration's text (standard library only: ``flexsat config --default``
prints it without importing JAX)."""

DEFAULT_TOML = """\
# flexsat configuration: a gravity-gradient satellite with two flexible booms.
# SI units throughout (kg, m, s, N m^2); angles in radians.
#
# The default satellite resembles the class of 1960s-70s gravity-gradient satellites with BeCu
# STEM booms and tip masses (e.g. GGSE, DODGE), at small-satellite scale: two 15 m, 12.7 mm
# BeCu STEM booms (EJ ~ 5 N m^2, ~0.02 kg/m) with 5 kg tip masses on a 100 kg hub in an 800 km
# circular orbit.

[hub]
mass = 100.0                    # m0 (kg), > 0
inertia = [10.0, 12.0, 8.0]     # [J1, J2, J3] (kg m^2), principal, about the hub's own centre of mass

[booms]
length = 15.0                   # L (m), > 0, each boom
mass = 0.3                      # m1 (kg), distributed mass of ONE boom, > 0
tip_mass = 5.0                  # m2 (kg), point mass at each tip, >= 0
bending_stiffness = 5.0         # EJ (N m^2), > 0, the same in both bending planes
mount_angle = 0.0               # gamma (rad), in (-pi/2, pi/2]; 0 = straight dumbbell along x3
root_offset = [0.0, 0.5]        # [R2, R1] (m): boom roots at (-R2, 0, +-R1) in body axes, R1 >= 0
modes = 2                       # n, assumed modes per bending plane (integer in [1, 100]): 4n coordinates
log_decrement = 0.03            # logarithmic decrement of free boom vibration, >= 0; scalar or one per mode
mode_shape = "clamped_free_tip" # "clamped_free_tip", "clamped_free" or "polynomial"
# root_stiffness = [1.0, 1.0]   # k_r (N m/rad), > 0: rotational root springs [in-plane, out-of-plane] or one
#                               # number; omit for clamped roots (default). See docs/beyond/root_springs.md
# root_damping = 0.0            # c_r (N m s/rad), >= 0: root dashpots (scalar or pair; needs root_stiffness)

[orbit]
mu = 3.986004418e14             # gravitational parameter (m^3/s^2), > 0 (Earth)
semi_major_axis = 7178137.0     # a (m); perigee a (1 - e) above the Earth's radius (800 km altitude)
eccentricity = 0.0              # e in [0, 1)
true_anomaly = 0.0              # initial true anomaly nu0 (rad)
inclination = 0.0               # i (rad), in [0, pi]; with raan and arg_perigee only the environment models use it
raan = 0.0                      # right ascension of the ascending node (rad)
arg_perigee = 0.0               # argument of perigee (rad)
# epoch = "2026-03-20T12:00:00Z" # UTC time of t = 0 (ISO 8601 string, Z or +00:00); omit for none:
#                               # the results then carry no UTC time (time_utc)

[attitude]
orientation = "along_track"     # nominal attitude: "along_track" (x3 = local vertical) or "radial" (x1 = local vertical)
angles = [0.1, 0.02, 0.05]      # initial [pitch, yaw, roll] (rad), offsets from the nominal attitude (2-3-1)
rates = [0.0, 0.0, 0.0]         # initial [w1, w2, w3] (rad/s), body rates relative to the orbital frame
# modal_q = [...]               # initial modal displacements (m), 4n entries; default undeformed
# modal_qdot = [...]            # initial modal rates (m/s), 4n entries; default zero
# Modal order: boom 1 in-plane (n), boom 1 out-of-plane (n), boom 2 in-plane (n), boom 2 out-of-plane (n).

[simulation]
orbits = 2.0                    # run length in orbital periods, > 0 ...
# duration = 12000.0            # ... or in seconds, > 0 (give one of orbits and duration, not both)
saves = 1001                    # number of equally spaced output times (integer >= 2), 0 and the end included
rtol = 1e-8                     # relative tolerance of the step-size controller, in (0, 1)
atol = 1e-9                     # absolute tolerance, > 0
solver = "exprk4"               # "exprk4" (exponential: exact boom oscillators), "dopri8", "dopri5", "tsit5" (explicit) or "kvaerno5" (implicit)
max_steps = 500000              # step budget (integer >= 1)
"""


DESIGN_TOML_EXAMPLE = """\
[design]                        # optional: `flexsat design` (gradient-based boom sizing)
variables = ["length", "tip_mass"]   # of length, tip_mass, bending_stiffness, mount_angle
objective = "rms_pointing"      # "rms_pointing", "peak_pointing" (rad) or "tip_deflection" (m)
orbits = 1.0                    # run length of the objective (orbits); use an eccentric [orbit]
saves = 101                     # samples of the objective over the run (integer >= 2)
mass_budget = 112.0             # total mass limit (kg); omit for none
min_frequency_ratio = 25.0      # first boom bending frequency / orbital rate >= this; omit for none
bounds = { length = [5.0, 25.0], tip_mass = [0.5, 10.0] }   # [lower, upper] per variable; an optimum on
#                               # a bound is reported as such ("on bounds: length >= 5"), stationary on the
#                               # projected gradient: widen the bounds if that is not the design intended
optimizer = "lbfgs"             # "lbfgs" or "adam"
inner_steps = 30                # optimizer iterations per augmented-Lagrangian subproblem
outer_steps = 8                 # multiplier updates
# rtol = 1e-8                   # relative tolerance of the objective's runs, in (0, 1); default [simulation]'s
# atol = 1e-9                   # absolute tolerance of the objective's runs, > 0; default [simulation]'s
"""


__all__ = ["DEFAULT_TOML", "DESIGN_TOML_EXAMPLE"]
