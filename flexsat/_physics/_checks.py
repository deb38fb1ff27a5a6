"""Validation helpers shared by the model classes and the entry points: float conversion,
one-line range and shape checks, and the 64-bit precision guard.

Range checks of concrete values raise a one-line ``ValueError`` that names the field with its
TOML name and its allowed range (``booms.length = -1.0: must be finite and > 0``). Under
``grad`` without ``jit`` the value is still known (the primal of the tracer) and is checked the
same way. Where a value is traced (``jit``, ``vmap``), a constructor has nothing to check; an
entry point that runs the checks inside ``collecting()`` gets each one as a traced condition
with its message instead (``booms.length is NaN``, ``booms.length is out of range: must be
finite and > 0``) and puts them in its program (``_numerics/_inputs.py``).

``require_x64`` is called first by every public entry point that computes (``simulate``,
``modes``, ``fit``, ...): flexsat's tolerances (``rtol = 1e-8``) and its linear algebra need
float64, and JAX computes in float32 unless ``jax_enable_x64`` is on. The library never turns
it on itself (a global switch that changes every other array of the process); it says how.
"""

from __future__ import annotations

import contextvars

import jax
import jax.numpy as jnp
import numpy as np

from ._toml_names import toml_key as toml_key


def as_float_array(x):
    """A float array: numpy for concrete values (a model built on the host, e.g. one per Monte
    Carlo sample, costs no device transfers), the traced array itself under a transformation."""
    if isinstance(x, jax.core.Tracer):
        return jnp.asarray(x, dtype=float)
    return np.asarray(x, dtype=float)


def as_optional_float_array(x):
    return None if x is None else as_float_array(x)


def concrete(x):
    """The value as numpy, or None where it is traced (under ``jit`` or ``vmap``). Under
    ``grad`` or ``jvp`` outside ``jit`` the value is known: the tracer's primal."""
    while isinstance(x, jax.core.Tracer) and hasattr(x, "primal"):
        x = x.primal
    try:
        return np.asarray(x)
    except (jax.errors.TracerArrayConversionError, jax.errors.ConcretizationTypeError, TypeError):
        return None


# The traced conditions of the checks run inside ``collecting()``: (bad, message, is_nan).
_TRACED = contextvars.ContextVar("flexsat_traced_checks", default=None)


class collecting:
    """Run checks that keep their traced conditions: ``with collecting() as sink`` gives the
    list that receives ``(bad, message, is_nan)`` for every check whose value is traced (``bad``
    a traced bool). A context variable holds it: threads and nested uses keep their own."""

    def __enter__(self) -> list:
        self._sink: list = []
        self._token = _TRACED.set(self._sink)
        return self._sink

    def __exit__(self, *exc) -> None:
        _TRACED.reset(self._token)


def keep_traced(bad, message: str, is_nan: bool = False) -> None:
    """Keep a traced condition `bad` (true: the input is invalid) with its message, where checks
    run inside ``collecting()``; elsewhere nothing."""
    sink = _TRACED.get()
    if sink is not None:
        sink.append((jnp.any(bad), message, is_nan))


def check_that(ok, values, message, traced_message: str) -> None:
    """A condition on several fields: raise ``ValueError(message(*values))`` unless
    ``ok(np, *values)``; where a value is traced, keep ``not ok(jnp, ...)`` with
    `traced_message` (see ``collecting``)."""
    vs = [concrete(v) for v in values]
    if all(v is not None for v in vs):
        if not ok(np, *vs):
            raise ValueError(message(*vs))
    elif _TRACED.get() is not None:
        keep_traced(~ok(jnp, *(jnp.asarray(v) for v in values)), traced_message)


def check_shape(name: str, value, shapes: tuple, rule: str) -> None:
    """Raise ``ValueError('name RULE, got shape s')`` (`rule`: ``"must be a scalar"``) unless
    the shape is one of `shapes` (shapes are known also under ``jit`` and ``vmap``)."""
    if np.shape(value) not in shapes:
        raise ValueError(f"{name} {rule}, got shape {np.shape(value)}")


def check_range(name, value, *, gt=None, ge=None, lt=None, le=None, finite=True):
    """Raise ``ValueError('name = v: must be ...')`` if a concrete value is out of range; a
    traced one is kept as two conditions, NaN and out of range (see ``collecting``)."""
    v = concrete(value)
    xp = np
    if v is None:
        if _TRACED.get() is None:
            return
        v, xp = jnp.asarray(value), jnp
    elif v.dtype == object:
        return
    bad = ~xp.isfinite(v) if finite else xp.zeros(v.shape, bool)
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
    if finite:
        parts.insert(0, "finite")
    rule = " and ".join(parts)
    if xp is jnp:
        if finite:
            keep_traced(jnp.isnan(v), f"{name} is NaN", is_nan=True)
        keep_traced(bad, f"{name} is out of range: must be {rule}")
    elif np.any(bad):
        raise ValueError(f"{name} = {v.tolist()}: must be {rule}{nan_note(v)}")


def nan_note(v) -> str:
    """`` (it is NaN)``, `` (entry 2 is NaN)``, or nothing: a NaN is named as such."""
    nan = np.flatnonzero(np.isnan(v)) if v.dtype.kind in "fc" else []
    if len(nan) == 0:
        return ""
    if v.ndim == 0:
        return " (it is NaN)"
    entries = [", ".join(str(int(k)) for k in np.unravel_index(i, v.shape)) for i in nan[:3]]
    if len(nan) == 1:
        return f" (entry {entries[0]} is NaN)"
    more = ", ..." if len(nan) > 3 else ""
    return f" (entries {', '.join(entries)}{more} are NaN)"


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
