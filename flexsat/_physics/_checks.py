"""Validation helpers shared by the model classes and the entry points: float conversion,
one-line range checks, and the 64-bit precision guard.

Range checks run only on concrete values (under a JAX transformation there is nothing to
check) and raise a one-line ``ValueError`` that names the field with its TOML name and its
allowed range (``booms.length = -1.0: must be finite and > 0``).

``require_x64`` is called first by every public entry point that computes (``simulate``,
``modes``, ``fit``, ...): flexsat's tolerances (``rtol = 1e-8``) and its linear algebra need
float64, and JAX computes in float32 unless ``jax_enable_x64`` is on. The library never turns
it on itself (a global switch that changes every other array of the process); it says how.
"""

from __future__ import annotations

import re

import jax
import jax.numpy as jnp
import numpy as np


def as_float_array(x):
    """A float array: numpy for concrete values (a model built on the host, e.g. one per Monte
    Carlo sample, costs no device transfers), the traced array itself under a transformation."""
    if isinstance(x, jax.core.Tracer):
        return jnp.asarray(x, dtype=float)
    return np.asarray(x, dtype=float)


def as_optional_float_array(x):
    return None if x is None else as_float_array(x)


def concrete(x):
    """The value as numpy, or None under a JAX transformation (no checks possible there)."""
    try:
        return np.asarray(x)
    except (jax.errors.TracerArrayConversionError, jax.errors.ConcretizationTypeError, TypeError):
        return None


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


def check_range(name, value, *, gt=None, ge=None, lt=None, le=None, finite=True):
    """Raise ``ValueError('name = v: must be ...')`` if a concrete value is out of range."""
    v = concrete(value)
    if v is None or v.dtype == object:
        return
    bad = ~np.isfinite(v) if finite else np.zeros(v.shape, bool)
    parts = []
    if gt is not None:
        bad |= ~(v > gt)
        parts.append(f"> {gt:g}")
    if ge is not None:
        bad |= ~(v >= ge)
        parts.append(f">= {ge:g}")
    if lt is not None:
        bad |= ~(v < lt)
        parts.append(f"< {lt:g}")
    if le is not None:
        bad |= ~(v <= le)
        parts.append(f"<= {le:g}")
    if np.any(bad):
        if finite:
            parts.insert(0, "finite")
        raise ValueError(f"{name} = {v.tolist()}: must be {' and '.join(parts)}")


X64_LINE = 'jax.config.update("jax_enable_x64", True)'


class PrecisionError(ValueError):
    """JAX computes in float32 (``jax_enable_x64`` is off) where flexsat needs float64.

    A ``ValueError``: to a caller it is bad input like any other (the CLI exits with code 2).
    """


def require_x64(entry_point: str) -> None:
    """Raise ``PrecisionError`` unless 64-bit JAX is on (``jax_enable_x64``).

    Only reads the flag (also under ``jit``, ``vmap`` and ``grad``, where it runs at trace
    time), and never changes it: turning it on belongs to the application, before it builds any
    array.

    **Arguments:** `entry_point`, the public name for the message (``"simulate"``).

    **Raises:** ``PrecisionError`` (a ``ValueError``) naming the entry point and the line that
    enables 64-bit JAX.
    """
    if not jax.config.jax_enable_x64:
        raise PrecisionError(
            f"flexsat.{entry_point} needs 64-bit JAX (float32 cannot meet its tolerances): "
            f"call {X64_LINE} at the start of the program, before creating any array"
        )
