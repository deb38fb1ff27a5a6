"""TOML configuration: the satellite, its orbit, the initial conditions and the solver settings.

A configuration is a TOML file with the tables ``[hub]``, ``[booms]``, ``[orbit]``,
``[attitude]`` and ``[simulation]`` (see ``DEFAULT_TOML`` for every key, its unit and its default).
Every key has a default, so a file need only name what differs from the built-in satellite; whole
tables may be left out. All values are SI (kg, m, s, N m^2) and angles are radians.

Parsing checks the TOML types here (a number where a number belongs, no unknown tables or keys)
and leaves the physical ranges to the ``__check_init__`` of ``flexsat.Hub``, ``Booms``, ``Orbit``
and ``InitialConditions``, whose one-line ``ValueError`` messages name the TOML field
(``booms.length = -1.0: must be finite and > 0``).
"""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from . import _aero, _control, _thermal
from ._orbit import Orbit
from ._sampling import MonteCarloSettings, parse_montecarlo
from ._satellite import Booms, Hub, Satellite
from ._simulate import InitialConditions, check_simulation_settings, initial_state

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
modes = 2                       # n, assumed modes per bending plane (integer >= 1): 4n coordinates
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
atol = 1e-10                    # absolute tolerance, > 0
solver = "dopri8"               # "dopri8", "dopri5", "tsit5" or "kvaerno5" (implicit, for stiff booms)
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
# entry maps a table name to a builder ``(table: dict, satellite, orbit) -> model``; "load"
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


def present_model_tables(raw: dict) -> dict:
    """The optional model tables (``[thermal]``, ``[aero]``, ``[control]``...) a configuration's
    tables ``raw`` holds, name -> table; empty if none."""
    return {name: raw[name] for name in (*_LOAD_TABLES, *_TORQUE_TABLES) if name in raw}


def model_tables(raw: dict, satellite: Satellite, orbit: Orbit) -> tuple[tuple, Any]:
    """The optional models of a configuration's tables, built for a satellite and an orbit.

    **Arguments:** `raw`, the configuration's tables (``Config.raw``); the `satellite` and
    `orbit` the models are for (their mode shapes, stiffness, orbital rate).

    **Returns:** `(loads, torque_law)`: the tuple of ``flexsat.Load`` models of the load tables
    and the control torque law of the torque tables (``None`` if there is none).
    """
    loads = tuple(
        build(raw[name], satellite, orbit) for name, build in _LOAD_TABLES.items() if name in raw
    )
    laws = [
        build(raw[name], satellite, orbit) for name, build in _TORQUE_TABLES.items() if name in raw
    ]
    torque_law = None
    if len(laws) == 1:
        torque_law = laws[0]
    elif laws:
        from ._dynamics import SumTorque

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
bounds = { length = [5.0, 25.0], tip_mass = [0.5, 10.0] }   # [lower, upper] per variable
optimizer = "lbfgs"             # "lbfgs" or "adam"
inner_steps = 30                # optimizer iterations per augmented-Lagrangian subproblem
outer_steps = 8                 # multiplier updates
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


def _normalise(name: str, kind: str, v):
    """The TOML value in canonical form (floats for numbers), or ValueError naming the field.

    Wrong TOML types are ``ValueError`` too (not ``TypeError``): to the user they are bad input
    like any other, and the CLI reports them as such.
    """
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
                raise ValueError(f"{name}.{key} = {b!r}: must be [lower, upper]")
            if not b[0] < b[1]:
                raise ValueError(f"{name}.{key} = {b!r}: lower must be < upper")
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


def _merge(data: dict) -> dict[str, dict[str, Any]]:
    """Defaults overlaid with ``data``, after checking table and key names and TOML types."""
    if not isinstance(data, dict):
        got = type(data).__name__
        raise ValueError(f"config: expected a table of tables, got {got}")  # noqa: TRY004
    for table, body in data.items():
        if table not in _SCHEMA:
            raise ValueError(
                f"config: unknown table [{table}]; allowed tables: {', '.join(_SCHEMA)}"
            )
        if not isinstance(body, dict):
            msg = f"config: {table} must be a table [{table}], got {body!r}"
            raise ValueError(msg)  # noqa: TRY004
        for key in body:
            if key not in _SCHEMA[table]:
                raise ValueError(
                    f"{table}.{key}: unknown key; allowed keys in [{table}]: "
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


@dataclasses.dataclass(frozen=True)
class Config:
    """A parsed configuration.

    **Fields:**

    - `satellite`, `orbit`, `initial`: the ``flexsat`` models.
    - `duration_s` or `orbits`: the run length (s, or orbital periods); exactly one is not None.
    - `saves`, `rtol`, `atol`, `solver`, `max_steps`: solver settings (see ``flexsat.simulate``).
    - `raw`: the full configuration as a dict of tables, defaults filled in (what ``to_toml``
      writes).
    - `montecarlo`: the ``[montecarlo]`` settings (``flexsat.MonteCarloSettings``), or ``None``
      when the file has no such table.
    - `loads`: the ``flexsat.Load`` models of the optional environment tables (empty: none).
    - `torque_law`: the control torque law of the optional control tables, or ``None``.
    """

    satellite: Satellite
    orbit: Orbit
    initial: InitialConditions
    duration_s: float | None
    orbits: float | None
    saves: int
    rtol: float
    atol: float
    solver: str
    max_steps: int
    raw: dict
    design: dict | None = None
    montecarlo: MonteCarloSettings | None = None
    loads: tuple = ()
    torque_law: Any = None

    @property
    def orientation(self) -> str:
        return self.initial.orientation

    @property
    def total_duration_s(self) -> float:
        """The run length in seconds."""
        if self.duration_s is not None:
            return self.duration_s
        return float(self.orbits) * float(self.orbit.period)

    def simulate_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of ``flexsat.simulate`` for these settings (config text included)."""
        return {
            "duration_s": self.duration_s,
            "orbits": self.orbits,
            "saves": self.saves,
            "rtol": self.rtol,
            "atol": self.atol,
            "solver": self.solver,
            "max_steps": self.max_steps,
            "torque_law": self.torque_law,
            "loads": self.loads,
            "config_toml": self.to_toml(),
        }

    def to_toml(self) -> str:
        """The full configuration (defaults filled in) as TOML text; parses back to this one."""
        header = "# flexsat configuration (SI units, radians); see `flexsat config --default`\n\n"
        return header + tomli_w.dumps(self.raw)


def parse_config(data: dict) -> Config:
    """Build a ``Config`` from a dict of tables (as ``tomllib`` reads them).

    **Raises:** ``ValueError`` (one line, naming the field, e.g. ``booms.length``) for unknown
    tables or keys, values of the wrong type, length or range.
    """
    montecarlo = None
    if isinstance(data, dict) and "montecarlo" in data:
        # The optional [montecarlo] table is parsed on its own (flexsat._sampling).
        data = dict(data)
        montecarlo = parse_montecarlo(data.pop("montecarlo"))
    raw = _merge(data)
    if montecarlo is not None:
        raw["montecarlo"] = montecarlo.to_table()
    hub, bm, orb, att, sim = (raw[t] for t in ("hub", "booms", "orbit", "attitude", "simulation"))
    # Ranges, lengths and names are checked by the models' __check_init__, whose messages use the
    # TOML names; only the settings that have no model are checked here.
    satellite = Satellite(
        Hub(hub["mass"], hub["inertia"]),
        Booms(
            length=bm["length"],
            mass=bm["mass"],
            tip_mass=bm["tip_mass"],
            bending_stiffness=bm["bending_stiffness"],
            mount_angle=bm["mount_angle"],
            root_offset=bm["root_offset"],
            log_decrement=bm["log_decrement"],
            n_modes=bm["modes"],
            mode_shape=bm["mode_shape"],
            root_stiffness=bm.get("root_stiffness"),
            root_damping=bm.get("root_damping", 0.0),
        ),
    )
    orbit = Orbit(
        orb["mu"],
        orb["semi_major_axis"],
        orb["eccentricity"],
        orb["true_anomaly"],
        inclination=orb["inclination"],
        raan=orb["raan"],
        arg_perigee=orb["arg_perigee"],
    )
    initial = InitialConditions(
        angles=att["angles"],
        rates=att["rates"],
        q=None if "modal_q" not in att else np.asarray(att["modal_q"], float),
        qdot=None if "modal_qdot" not in att else np.asarray(att["modal_qdot"], float),
        orientation=att["orientation"],
    )
    initial_state(satellite, orbit, initial)  # checks the lengths of modal_q, modal_qdot

    orbits, duration = sim.get("orbits"), sim.get("duration")
    check_simulation_settings(
        orbit,
        duration_s=duration,
        orbits=orbits,
        saves=sim["saves"],
        rtol=sim["rtol"],
        atol=sim["atol"],
        solver=sim["solver"],
        max_steps=sim["max_steps"],
    )
    loads, torque_law = model_tables(raw, satellite, orbit)
    return Config(
        satellite=satellite,
        orbit=orbit,
        initial=initial,
        duration_s=duration,
        orbits=orbits,
        saves=sim["saves"],
        rtol=sim["rtol"],
        atol=sim["atol"],
        solver=sim["solver"],
        max_steps=sim["max_steps"],
        raw=raw,
        design=raw.get("design"),
        montecarlo=montecarlo,
        loads=loads,
        torque_law=torque_law,
    )


def load_config(path: str | Path | None = None) -> Config:
    """Read a TOML configuration file (``None``: the built-in default, ``DEFAULT_TOML``).

    **Raises:** ``FileNotFoundError`` if the file does not exist; ``ValueError`` (one line) for
    invalid TOML or invalid values.
    """
    if path is None:
        return parse_config(tomllib.loads(DEFAULT_TOML))
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"config file not found: {path}")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"{path}: invalid TOML: {err}") from None
    except UnicodeDecodeError as err:
        raise ValueError(f"{path}: not a UTF-8 text file: {err}") from None
    return parse_config(data)


def _floats(x) -> float | list[float]:
    a = np.asarray(x, dtype=float)
    return float(a) if a.ndim == 0 else [float(v) for v in a.ravel()]


def config_from_models(
    satellite: Satellite,
    orbit: Orbit,
    initial: InitialConditions | None = None,
    **simulation,
) -> Config:
    """The ``Config`` of given models (for example to record the inputs of a ``Trajectory``).

    `simulation`: keys of the ``[simulation]`` table (``orbits`` or ``duration``, ``saves``, ...);
    those not given take their defaults.
    """
    initial = InitialConditions() if initial is None else initial
    hub, bm = satellite.hub, satellite.booms
    attitude: dict[str, Any] = {
        "orientation": initial.orientation,
        "angles": _floats(initial.angles),
        "rates": _floats(initial.rates),
    }
    if initial.q is not None:
        attitude["modal_q"] = _floats(initial.q)
    if initial.qdot is not None:
        attitude["modal_qdot"] = _floats(initial.qdot)
    data = {
        "hub": {"mass": _floats(hub.mass), "inertia": _floats(hub.inertia)},
        "booms": {
            "length": _floats(bm.length),
            "mass": _floats(bm.mass),
            "tip_mass": _floats(bm.tip_mass),
            "bending_stiffness": _floats(bm.bending_stiffness),
            "mount_angle": _floats(bm.mount_angle),
            "root_offset": _floats(bm.root_offset),
            "modes": int(bm.n_modes),
            "log_decrement": _floats(bm.log_decrement),
            "mode_shape": bm.mode_shape,
            **({} if bm.root_stiffness is None else {"root_stiffness": _floats(bm.root_stiffness)}),
            **({} if bm.root_stiffness is None else {"root_damping": _floats(bm.root_damping)}),
        },
        "orbit": {
            "mu": _floats(orbit.mu),
            "semi_major_axis": _floats(orbit.semi_major_axis),
            "eccentricity": _floats(orbit.eccentricity),
            "true_anomaly": _floats(orbit.true_anomaly),
            "inclination": _floats(orbit.inclination),
            "raan": _floats(orbit.raan),
            "arg_perigee": _floats(orbit.arg_perigee),
        },
        "attitude": attitude,
        "simulation": {k: v for k, v in simulation.items() if v is not None},
    }
    return parse_config(data)


__all__ = [
    "DEFAULT_TOML",
    "DESIGN_TOML_EXAMPLE",
    "Config",
    "config_from_models",
    "load_config",
    "parse_config",
]
