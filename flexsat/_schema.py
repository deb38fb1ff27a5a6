"""The configuration's schema: the default TOML text, the kind of every key, the registry of
optional model tables, and the checks of TOML types (``flexsat.config`` builds the models).

Every key of every table has a kind (``_SCHEMA``): "number", "vector" (list of numbers),
"number_or_vector", "int", "str", "str_list" (list of strings), "bounds" (table of
[lower, upper]), "bool", "matrix" (list of rows of numbers). ``merge`` overlays the defaults
with a file's tables after checking table and key names and these kinds; wrong TOML types are
``ValueError`` naming the field.
"""

from __future__ import annotations

import math
import tomllib
from typing import Any

from ._physics import _aero, _control, _thermal
from ._physics._checks import toml_key
from ._physics._dynamics import SumTorque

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

# Kind of each key: "number", "vector" (list of numbers), "number_or_vector", "int", "str",
# "str_list" (list of strings), "bounds" (table of [lower, upper]), "bool", "matrix" (list of
# rows of numbers).
_SCHEMA: dict[str, dict[str, str]] = {
    "hub": {"mass": "number", "inertia": "vector"},
    "booms": {
        "length": "number",
        "mass": "number",
        "tip_mass": "number",
        "bending_stiffness": "number",
        "mount_angle": "number",
        "root_offset": "vector",
        "modes": "int",
        "log_decrement": "number_or_vector",
        "mode_shape": "str",
        "root_stiffness": "number_or_vector",
        "root_damping": "number_or_vector",
    },
    "orbit": {
        "mu": "number",
        "semi_major_axis": "number",
        "eccentricity": "number",
        "true_anomaly": "number",
        "inclination": "number",
        "raan": "number",
        "arg_perigee": "number",
        "epoch": "str",
    },
    "attitude": {
        "orientation": "str",
        "angles": "vector",
        "rates": "vector",
        "modal_q": "vector",
        "modal_qdot": "vector",
    },
    "simulation": {
        "orbits": "number",
        "duration": "number",
        "saves": "int",
        "rtol": "number",
        "atol": "number",
        "solver": "str",
        "max_steps": "int",
    },
    # Optional (``flexsat design``); absent from the defaults and from ``raw`` unless given.
    "design": {
        "variables": "str_list",
        "objective": "str",
        "orbits": "number",
        "saves": "int",
        "mass_budget": "number",
        "min_frequency_ratio": "number",
        "bounds": "bounds",
        "optimizer": "str",
        "inner_steps": "int",
        "outer_steps": "int",
        "rtol": "number",
        "atol": "number",
    },
}

# Tables that may be absent (then they are absent from ``raw`` too): [design] and the optional
# model tables below.
_OPTIONAL_TABLES = ["design"]

# Optional model tables (environment and control models, off unless their table is given). Each
# entry maps a table name to a builder ``(table: dict) -> model``; "load"
# builders return a ``flexsat.Load`` (added to ``Config.loads``), "torque" builders a torque law
# (summed into ``Config.torque_law``). ``register_model_table`` adds a table's keys to
# ``_SCHEMA``; flexsat's own model modules export their TOML schema and builder and are
# registered right below.
_LOAD_TABLES: dict[str, Any] = {}
_TORQUE_TABLES: dict[str, Any] = {}


def register_model_table(name: str, schema: dict[str, str], builder, kind: str = "load") -> None:
    """Register an optional model table ``[name]`` with its key kinds and model builder."""
    if kind not in ("load", "torque"):
        raise ValueError(f"kind = {kind!r}: must be 'load' or 'torque'")
    _SCHEMA[name] = dict(schema)
    if name not in _OPTIONAL_TABLES:
        _OPTIONAL_TABLES.append(name)
    (_LOAD_TABLES if kind == "load" else _TORQUE_TABLES)[name] = builder


def model_tables(raw: dict) -> tuple[tuple, Any]:
    """The optional models of a configuration's tables.

    The models hold only their own settings: the mode shapes, stiffness and orbital rate they
    use are those of the coefficients and orbit they are evaluated with, so the same models
    serve every satellite and orbit (every sample of a Monte Carlo study).

    **Arguments:** `raw`, the configuration's tables (``Config.raw``).

    **Returns:** `(loads, torque_law)`: the tuple of ``flexsat.Load`` models of the load tables
    and the control torque law of the torque tables (``None`` if there is none).
    """
    loads = tuple(build(raw[name]) for name, build in _LOAD_TABLES.items() if name in raw)
    laws = [build(raw[name]) for name, build in _TORQUE_TABLES.items() if name in raw]
    torque_law = None
    if len(laws) == 1:
        torque_law = laws[0]
    elif laws:
        torque_law = SumTorque(tuple(laws))
    return loads, torque_law


register_model_table("aero", _aero.TABLE, _aero.from_table)
register_model_table("thermal", _thermal.TABLE, _thermal.from_table)
register_model_table("control", _control.TABLE, _control.from_table, kind="torque")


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

_INT_MIN = {
    "booms.modes": 1,
    "simulation.saves": 2,
    "simulation.max_steps": 1,
    "design.saves": 2,
    "design.inner_steps": 1,
    "design.outer_steps": 1,
}

_DEFAULTS: dict[str, dict[str, Any]] = tomllib.loads(DEFAULT_TOML)


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _finite(name: str, v, out):
    """`out` if every number in it is finite, else ValueError naming the field: TOML spells
    ``nan`` and ``inf`` literally, and no model value may be either (a NaN initial condition
    would otherwise surface only after compilation, as a failed integration naming nothing)."""
    if not all(math.isfinite(x) for x in _numbers(out)):
        raise ValueError(f"{name} = {v!r}: must be finite")
    return out


def _numbers(out):
    """The numbers of a canonical value (a float, a list, rows, a table of pairs), flattened."""
    if isinstance(out, dict):
        out = list(out.values())
    if isinstance(out, list):
        for x in out:
            yield from _numbers(x)
    else:
        yield out


def _normalise(name: str, kind: str, v):
    """The TOML value in canonical form (floats for numbers), or ValueError naming the field.

    Wrong TOML types are ``ValueError`` too (not ``TypeError``): to the user they are bad input
    like any other, and the CLI reports them as such. Numbers must be finite.
    """
    out = _canonical(name, kind, v)
    if kind in ("number", "vector", "number_or_vector", "matrix", "bounds"):
        return _finite(name, v, out)
    return out


def _canonical(name: str, kind: str, v):
    if kind == "number":
        if not _is_number(v):
            raise ValueError(f"{name} = {v!r}: must be a number")
        return float(v)
    if kind == "vector" or (kind == "number_or_vector" and isinstance(v, list)):
        if not isinstance(v, list) or not all(_is_number(x) for x in v):
            raise ValueError(f"{name} = {v!r}: must be a list of numbers")
        return [float(x) for x in v]
    if kind == "number_or_vector":
        if not _is_number(v):
            raise ValueError(f"{name} = {v!r}: must be a number or a list of numbers")
        return float(v)
    if kind == "str_list":
        if not isinstance(v, list) or not v or not all(isinstance(x, str) for x in v):
            raise ValueError(f"{name} = {v!r}: must be a non-empty list of strings")
        return list(v)
    if kind == "bounds":
        if not isinstance(v, dict):
            raise ValueError(f"{name} = {v!r}: must be a table {{variable = [lower, upper]}}")
        out = {}
        for key, b in v.items():
            if not (isinstance(b, list) and len(b) == 2 and all(_is_number(x) for x in b)):
                raise ValueError(f"{name}.{toml_key(key)} = {b!r}: must be [lower, upper]")
            if not b[0] < b[1]:
                raise ValueError(f"{name}.{toml_key(key)} = {b!r}: lower must be < upper")
            out[key] = [float(b[0]), float(b[1])]
        return out
    if kind == "int":
        if not isinstance(v, int) or isinstance(v, bool) or v < _INT_MIN[name]:
            raise ValueError(f"{name} = {v!r}: must be an integer >= {_INT_MIN[name]}")
        return v
    if kind == "bool":
        if not isinstance(v, bool):
            raise ValueError(f"{name} = {v!r}: must be true or false")
        return v
    if kind == "matrix":  # a list of rows, each a list of numbers
        if not (
            isinstance(v, list)
            and v
            and all(isinstance(r, list) and r and all(_is_number(x) for x in r) for r in v)
        ):
            raise ValueError(f"{name} = {v!r}: must be a list of rows of numbers")
        return [[float(x) for x in r] for r in v]
    if not isinstance(v, str):
        raise ValueError(f"{name} = {v!r}: must be a string")  # noqa: TRY004
    return v


def check_integers(data, name: str = "config") -> None:
    """Refuse integers outside TOML's 64-bit range anywhere in `data` (``tomllib`` reads any
    length; no float holds one beyond 1.8e308, and no count needs one beyond 2**63).

    **Raises:** ``ValueError`` naming the field (``hub.mass``, ``hub.inertia[0]``).
    """
    if isinstance(data, dict):
        for key, value in data.items():
            sub = toml_key(key) if name == "config" else f"{name}.{toml_key(key)}"
            check_integers(value, sub)
    elif isinstance(data, list):
        for i, value in enumerate(data):
            check_integers(value, f"{name}[{i}]")
    elif isinstance(data, int) and not isinstance(data, bool) and not _INT64 <= data < -_INT64:
        raise ValueError(f"{name}: a {data.bit_length()}-bit integer, outside TOML's 64-bit range")


_INT64 = -(2**63)


def merge(data: dict) -> dict[str, dict[str, Any]]:
    """Defaults overlaid with ``data``, after checking table and key names and TOML types."""
    if not isinstance(data, dict):
        got = type(data).__name__
        raise ValueError(f"config: expected a table of tables, got {got}")  # noqa: TRY004
    for table, body in data.items():
        if table not in _SCHEMA:
            raise ValueError(
                f"config: unknown table [{toml_key(table)}]; allowed tables: {', '.join(_SCHEMA)}"
            )
        if not isinstance(body, dict):
            msg = f"config: {table} must be a table [{table}], got {body!r}"
            raise ValueError(msg)  # noqa: TRY004
        for key in body:
            if key not in _SCHEMA[table]:
                raise ValueError(
                    f"{table}.{toml_key(key)}: unknown key; allowed keys in [{table}]: "
                    f"{', '.join(_SCHEMA[table])}"
                )
    merged: dict[str, dict[str, Any]] = {}
    for table, kinds in _SCHEMA.items():
        if table in _OPTIONAL_TABLES and table not in data:
            continue
        given = data.get(table, {})
        body = {k: v for k, v in _DEFAULTS.get(table, {}).items() if k in kinds}
        if table == "simulation" and "duration" in given:
            if "orbits" in given:
                raise ValueError(
                    "simulation.orbits and simulation.duration are both given: give one "
                    "(the run length in orbital periods or in seconds)"
                )
            body.pop("orbits", None)
        body.update(given)
        merged[table] = {
            k: _normalise(f"{table}.{k}", kinds[k], body[k]) for k in kinds if k in body
        }
    return merged
