"""TOML configuration: the satellite, its orbit, the initial conditions and the solver settings.

A configuration is a TOML file with the tables ``[hub]``, ``[booms]``, ``[orbit]``,
``[attitude]`` and ``[simulation]`` (see ``DEFAULT_TOML`` for every key, its unit and its default).
Every key has a default, so a file need only name what differs from the built-in satellite; whole
tables may be left out. All values are SI (kg, m, s, N m^2) and angles are radians.

Parsing checks the TOML types here (a finite number where a number belongs: TOML's ``nan`` and
``inf`` are refused; integers within 64 bits; no unknown tables or keys) and leaves the physical
ranges to the ``__check_init__`` of ``flexsat.Hub``, ``Booms``, ``Orbit`` and
``InitialConditions``, whose one-line ``ValueError`` messages name the TOML field
(``booms.length = -1.0: must be finite and > 0``).
"""

from __future__ import annotations

import dataclasses
import datetime
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from .._numerics._parameters import REGISTRY
from .._numerics._settings import SolverSettings, run_length_s
from .._physics._initial import InitialConditions, initial_state
from .._physics._orbit import Orbit
from .._physics._satellite import Booms, Hub, Satellite
from ._config_file import read_toml
from ._schema import (
    DEFAULT_TOML,
    DESIGN_TOML_EXAMPLE,
    check_integers,
    check_nesting,
    merge,
    model_tables,
)
from .._studies._sampling import MonteCarloSettings, parse_montecarlo


@dataclasses.dataclass(frozen=True)
class Config:
    """A parsed configuration.

    **Fields:**

    - `satellite`, `orbit`, `initial`: the ``flexsat`` models.
    - `duration_s` or `orbits`: the run length (s, or orbital periods); exactly one is not None.
    - `saves`: the number of output times; `settings`: the integrator's ``SolverSettings``
      (``rtol``, ``atol``, ``solver``, ``max_steps``; also readable one by one as properties).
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
    settings: SolverSettings
    raw: dict
    design: dict | None = None
    montecarlo: MonteCarloSettings | None = None
    loads: tuple = ()
    torque_law: Any = None

    rtol = property(lambda self: self.settings.rtol)
    atol = property(lambda self: self.settings.atol)
    solver = property(lambda self: self.settings.solver)
    max_steps = property(lambda self: self.settings.max_steps)

    @property
    def orientation(self) -> str:
        return self.initial.orientation

    @property
    def epoch(self) -> datetime.datetime | None:
        """The UTC time of t = 0 (``[orbit] epoch``), or ``None`` when not given."""
        text = self.raw["orbit"].get("epoch")
        return None if text is None else parse_epoch(text)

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
            "settings": self.settings,
            "torque_law": self.torque_law,
            "loads": self.loads,
            "config_toml": self.to_toml(),
        }

    def to_toml(self) -> str:
        """The full configuration (defaults filled in) as TOML text; parses back to this one."""
        header = "# flexsat configuration (SI units, radians); see `flexsat config --default`\n\n"
        return header + tomli_w.dumps(self.raw)


def parse_epoch(text: str, name: str = "orbit.epoch") -> datetime.datetime:
    """The UTC epoch of ``[orbit] epoch``: an ISO 8601 date and time in UTC (``Z`` or
    ``+00:00``), e.g. ``"2026-03-20T12:00:00Z"``, as an aware ``datetime``.

    **Raises:** ``ValueError`` (one line naming the field) for text that is not such a time.
    """
    example = "e.g. 2026-03-20T12:00:00Z"
    try:
        when = datetime.datetime.fromisoformat(str(text).strip())
    except ValueError:
        raise ValueError(f"{name} = {text!r}: not an ISO 8601 date and time ({example})") from None
    if when.tzinfo is None or when.utcoffset() != datetime.timedelta(0):
        raise ValueError(f"{name} = {text!r}: must be in UTC, ending in Z or +00:00 ({example})")
    return when.astimezone(datetime.UTC)


def parse_config(data: dict) -> Config:
    """Build a ``Config`` from a dict of tables (as ``tomllib`` reads them).

    **Raises:** ``ValueError`` (one line, naming the field, e.g. ``booms.length``) for unknown
    tables or keys, values of the wrong type, length or range, non-finite numbers and integers
    beyond 64 bits.
    """
    check_nesting(data)
    check_integers(data)
    montecarlo = None
    if isinstance(data, dict) and "montecarlo" in data:
        # The optional [montecarlo] table is parsed on its own (flexsat._studies._sampling).
        data = dict(data)
        montecarlo = parse_montecarlo(data.pop("montecarlo"))
    raw = merge(data)
    if montecarlo is not None:
        raw["montecarlo"] = montecarlo.to_table()
    bm, orb, att, sim = (raw[t] for t in ("booms", "orbit", "attitude", "simulation"))
    # Ranges, lengths and names are checked by the models' __check_init__, whose messages use the
    # TOML names; only the settings that have no model are checked here.
    fields = _registry_fields(raw)
    satellite = Satellite(
        Hub(**fields["hub"]),
        Booms(**fields["booms"], n_modes=bm["modes"], mode_shape=bm["mode_shape"]),
    )
    orbit = Orbit(
        **fields["orbit"],
        inclination=orb["inclination"],
        raan=orb["raan"],
        arg_perigee=orb["arg_perigee"],
    )
    initial = InitialConditions(**fields["initial"], orientation=att["orientation"])
    initial_state(satellite, orbit, initial)  # checks the lengths of modal_q, modal_qdot
    if "epoch" in orb:
        parse_epoch(orb["epoch"])

    orbits, duration = sim.get("orbits"), sim.get("duration")
    run_length_s(orbit, duration_s=duration, orbits=orbits, saves=sim["saves"])
    settings = SolverSettings(sim["rtol"], sim["atol"], sim["solver"], sim["max_steps"])
    loads, torque_law = model_tables(raw)
    if raw.get("design"):
        # The names `flexsat design` would refuse, refused here too (`flexsat config` checks).
        from .._studies._design import check_design_names

        d = raw["design"]
        check_design_names(d.get("objective", "rms_pointing"), d.get("variables", []))
    return Config(
        satellite=satellite,
        orbit=orbit,
        initial=initial,
        duration_s=duration,
        orbits=orbits,
        saves=sim["saves"],
        settings=settings,
        raw=raw,
        design=raw.get("design"),
        montecarlo=montecarlo,
        loads=loads,
        torque_law=torque_law,
    )


def _registry_fields(raw: dict) -> dict[str, dict[str, np.ndarray]]:
    """The physical parameters given in the tables `raw`, read under their TOML keys from the
    registry, as constructor keywords of the ``hub``, ``booms``, ``orbit`` and ``initial``
    models (an absent optional key, such as ``attitude.modal_q``, is left to the model's
    default)."""
    fields: dict[str, dict[str, np.ndarray]] = {"hub": {}, "booms": {}, "orbit": {}, "initial": {}}
    for p in REGISTRY.values():
        table, key = p.toml.split(".")
        if key in raw[table]:
            parts = p.field.split(".")
            model = parts[0] if p.model == "satellite" else p.model
            fields[model][parts[-1]] = np.asarray(raw[table][key], float)
    return fields


def load_config(path: str | Path | None = None) -> Config:
    """Read a TOML configuration file (``None``: the built-in default, ``DEFAULT_TOML``).

    **Raises:** ``FileNotFoundError`` if the file does not exist, ``IsADirectoryError`` if the
    path is a directory (both ``OSError``); ``ValueError`` (one line) for a path that is not a
    regular file (a named pipe, a device, a socket: refused without opening it, which could
    block), invalid TOML, arrays or tables nested more than ``MAX_NESTING`` deep, or invalid
    values (non-finite numbers included).
    """
    if path is None:
        return parse_config(tomllib.loads(DEFAULT_TOML))
    data = read_toml(path)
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
    bm = satellite.booms
    # The keys the registry does not cover (counts, names, the orbit's orientation) ...
    data: dict[str, dict[str, Any]] = {
        "hub": {},
        "booms": {"modes": int(bm.n_modes), "mode_shape": bm.mode_shape},
        "orbit": {
            "inclination": _floats(orbit.inclination),
            "raan": _floats(orbit.raan),
            "arg_perigee": _floats(orbit.arg_perigee),
        },
        "attitude": {"orientation": initial.orientation},
        "simulation": {k: v for k, v in simulation.items() if v is not None},
    }
    # ... and every physical parameter under its TOML key, from the registry; an absent one
    # (undeformed booms, clamped roots) stays absent.
    for p in REGISTRY.values():
        value = p.get((satellite, orbit, initial))
        if value is None or (p.needs_root_springs and not bm.root_springs):
            continue
        table, key = p.toml.split(".")
        data[table][key] = _floats(value)
    return parse_config(data)


__all__ = [
    "DEFAULT_TOML",
    "DESIGN_TOML_EXAMPLE",
    "parse_epoch",
    "Config",
    "config_from_models",
    "load_config",
    "parse_config",
]
