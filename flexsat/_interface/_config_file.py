"""The configuration file before JAX: reading it (a regular UTF-8 file, never blocking on a
named pipe), parsing its TOML, its nesting, and the names of its core tables and keys.

Standard library only, so that the command line reports a missing file, invalid TOML or a
mistyped key at once, before it imports JAX (``precheck``); ``flexsat.config`` uses the same
functions for the full check.
"""

from __future__ import annotations

import os
import stat
import tomllib
from pathlib import Path

from .._physics._toml_names import MODEL_TABLES, toml_key

# Kind of each key: "number", "vector" (list of numbers), "number_or_vector", "int", "str",
# "str_list" (list of strings), "bounds" (table of [lower, upper]), "bool", "matrix" (list of
# rows of numbers).
CORE_SCHEMA: dict[str, dict[str, str]] = {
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

# A valid configuration's values go at most 5 levels deep (montecarlo.dispersions.booms.inertia =
# {mean = [...]} unquoted); 32 leaves room and stays far below Python's recursion limit (1000),
# which the recursive checks below and tomllib itself would otherwise meet.
MAX_NESTING = 32


def check_nesting(data) -> None:
    """Refuse tables and arrays nested more than ``MAX_NESTING`` deep (walked without
    recursion, so any depth is measured).

    **Raises:** ``ValueError`` saying so.
    """
    stack = [(data, 0)]
    while stack:
        value, depth = stack.pop()
        if isinstance(value, (dict, list)):
            if depth >= MAX_NESTING:
                raise ValueError(
                    f"config: arrays or tables nested too deeply (more than {MAX_NESTING} levels)"
                )
            items = value.values() if isinstance(value, dict) else value
            stack.extend((v, depth + 1) for v in items)


_FILE_KINDS = (
    (stat.S_ISFIFO, "a named pipe, FIFO"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def read_regular_file(path: Path) -> str:
    """The UTF-8 text of the regular file `path`, judged by ``os.stat`` before opening it (a
    named pipe would block the open until a writer came) and again by ``fstat`` once open,
    without blocking (the path may have been replaced in between)."""
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        raise FileNotFoundError(f"config file not found: {path}") from None
    if stat.S_ISDIR(mode):
        raise IsADirectoryError(f"{path}: is a directory, not a TOML file")
    _refuse_irregular(path, mode)
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    with os.fdopen(fd, "rb") as fh:
        _refuse_irregular(path, os.fstat(fh.fileno()).st_mode)
        data = fh.read()
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ValueError(f"{path}: not a UTF-8 text file: {err}") from None


def _refuse_irregular(path: Path, mode: int) -> None:
    if not stat.S_ISREG(mode):
        what = next((name for test, name in _FILE_KINDS if test(mode)), "a special file")
        raise ValueError(f"{path}: not a regular file ({what}); give a TOML file")


def read_toml(path: str | Path) -> dict:
    """The tables of the TOML file `path` (``tomllib``), read by ``read_regular_file``.

    **Raises:** ``OSError`` (``FileNotFoundError``, ``IsADirectoryError``) or ``ValueError``
    (one line) for a file that is not a regular UTF-8 file, invalid TOML, or arrays or tables
    nested more than ``MAX_NESTING`` deep.
    """
    path = Path(path)
    text = read_regular_file(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"{path}: invalid TOML: {err}") from None
    except RecursionError:
        # tomllib parses nested arrays and inline tables recursively: ~500 levels (1 KB of
        # brackets) exhaust Python's stack, far beyond MAX_NESTING (check_nesting).
        raise ValueError(
            f"{path}: arrays or tables nested too deeply (more than {MAX_NESTING} levels)"
        ) from None
    return data


def check_names(data: dict, schema: dict[str, dict[str, str]], known_only: bool = False) -> None:
    """Refuse a table name that `schema` does not have (``known_only``: let it pass, for a check
    made before the model tables are registered), a table that is not a table, and a key that
    a table of `schema` does not have.

    **Raises:** ``ValueError`` (one line naming the table or the key, with the allowed names).
    """
    for table, body in data.items():
        if table not in schema:
            if known_only:
                continue
            raise ValueError(
                f"config: unknown table [{toml_key(table)}]; allowed tables: {', '.join(schema)}"
            )
        if not isinstance(body, dict):
            msg = f"config: {table} must be a table [{table}], got {body!r}"
            raise ValueError(msg)  # noqa: TRY004
        for key in body:
            if key not in schema[table]:
                raise ValueError(
                    f"{table}.{toml_key(key)}: unknown key; allowed keys in [{table}]: "
                    f"{', '.join(schema[table])}"
                )


def precheck(path: str | Path) -> None:
    """What can be judged of the configuration file `path` before JAX is imported: that it is
    a regular UTF-8 file of valid TOML, nested at most ``MAX_NESTING`` deep, whose tables of
    the core schema (``CORE_SCHEMA``) and model tables (``MODEL_TABLES``) have only their own
    keys. The command line calls it
    first, so that such an error takes a fraction of a second, not the import of JAX; the full
    check (``flexsat.config.load_config``) finds every error it finds, and the others.

    **Raises:** as ``read_toml``, ``check_nesting`` and ``check_names``.
    """
    data = read_toml(path)
    check_nesting(data)
    if "montecarlo" in data:  # checked on its own, before the other tables (its own schema)
        return
    check_names(data, {**CORE_SCHEMA, **MODEL_TABLES}, known_only=True)


__all__ = [
    "CORE_SCHEMA",
    "MAX_NESTING",
    "check_names",
    "check_nesting",
    "precheck",
    "read_regular_file",
    "read_toml",
]
