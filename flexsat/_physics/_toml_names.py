"""TOML names, in the standard library only (the command line names a bad key before it
imports JAX): keys as TOML writes them for one-line messages, and the keys of the model
tables ``[aero]``, ``[thermal]`` and ``[control]`` with their kinds (the models' modules
build from them)."""

from __future__ import annotations

import re

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def toml_key(key) -> str:
    """A key as TOML writes it, for messages: bare (``length``) or a quoted basic string with
    escapes (``"a\\nb"``), so a message naming a user's key stays on one line."""
    key = str(key)
    if _BARE_KEY.fullmatch(key):
        return key
    escaped = {'"': '\\"', "\\": "\\\\", "\n": "\\n", "\t": "\\t", "\r": "\\r"}
    out = []
    for c in key:
        if c in escaped:
            out.append(escaped[c])
        elif c.isprintable():
            out.append(c)
        else:
            out.append(f"\\u{ord(c):04X}" if ord(c) < 0x10000 else f"\\U{ord(c):08X}")
    return '"' + "".join(out) + '"'


AERO_TABLE = {
    "reference_density": "number",
    "reference_altitude": "number",
    "scale_height": "number",
    "density_table": "matrix",
    "drag_coefficient": "number",
    "hub_size": "vector",
    "hub_offset": "vector",
    "boom_diameter": "number",
    "tip_diameter": "number",
    "corotating": "bool",
    "earth_rate": "number",
}


THERMAL_TABLE = {
    "sun_model": "str",
    "sun_direction": "vector",
    "day_of_year": "number",
    "shadow_width": "number",
    "absorptivity": "number",
    "emissivity": "number",
    "solar_flux": "number",
    "expansion_coefficient": "number",
    "conductivity": "number",
    "wall_thickness": "number",
    "tube_radius": "number",
    "mean_temperature": "number",
    "time_constant": "number",
    "density": "number",
    "specific_heat": "number",
}


CONTROL_TABLE = {
    "rate_gain": "number_or_vector",
    "rate_sensor": "str",
    "wheel_momentum": "number",
    "bdot_gain": "number",
    "max_dipole": "number",
    "dipole_moment": "number",
    "dipole_tilt": "number",
    "dipole_longitude": "number",
    "earth_rate": "number",
    "greenwich_angle": "number",
}

# Each optional model table's keys, by table name.
MODEL_TABLES = {"aero": AERO_TABLE, "thermal": THERMAL_TABLE, "control": CONTROL_TABLE}

__all__ = ["AERO_TABLE", "CONTROL_TABLE", "MODEL_TABLES", "THERMAL_TABLE", "toml_key"]
