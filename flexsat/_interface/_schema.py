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

from ._default_toml import DEFAULT_TOML as DEFAULT_TOML
from ._default_toml import DESIGN_TOML_EXAMPLE as DESIGN_TOML_EXAMPLE
from ._config_file import CORE_SCHEMA, check_names
from ._config_file import MAX_NESTING as MAX_NESTING
from ._config_file import check_nesting as check_nesting
from .._physics import _aero, _control, _thermal
from .._physics._checks import toml_key
from .._physics._dynamics import SumTorque
from .._numerics._settings import TOML_INTEGERS, check_int
from .._studies._sampling import is_number

# Kind of each key (``_config_file.CORE_SCHEMA``, and the model tables registered below).
_SCHEMA: dict[str, dict[str, str]] = {table: dict(keys) for table, keys in CORE_SCHEMA.items()}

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


_INT_MIN = {
    "booms.modes": 1,
    "simulation.saves": 2,
    "simulation.max_steps": 1,
    "design.saves": 2,
    "design.inner_steps": 1,
    "design.outer_steps": 1,
}

_DEFAULTS: dict[str, dict[str, Any]] = tomllib.loads(DEFAULT_TOML)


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
        if not is_number(v):
            raise ValueError(f"{name} = {v!r}: must be a number")
        return float(v)
    if kind == "vector" or (kind == "number_or_vector" and isinstance(v, list)):
        if not isinstance(v, list) or not all(is_number(x) for x in v):
            raise ValueError(f"{name} = {v!r}: must be a list of numbers")
        return [float(x) for x in v]
    if kind == "number_or_vector":
        if not is_number(v):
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
            if not (isinstance(b, list) and len(b) == 2 and all(is_number(x) for x in b)):
                raise ValueError(f"{name}.{toml_key(key)} = {b!r}: must be [lower, upper]")
            if not b[0] < b[1]:
                raise ValueError(f"{name}.{toml_key(key)} = {b!r}: lower must be < upper")
            out[key] = [float(b[0]), float(b[1])]
        return out
    if kind == "int":
        check_int(name, v, _INT_MIN[name], TOML_INTEGERS)
        return v
    if kind == "bool":
        if not isinstance(v, bool):
            raise ValueError(f"{name} = {v!r}: must be true or false")
        return v
    if kind == "matrix":  # a list of rows, each a list of numbers
        if not (
            isinstance(v, list)
            and v
            and all(isinstance(r, list) and r and all(is_number(x) for x in r) for r in v)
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
    check_names(data, _SCHEMA)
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
