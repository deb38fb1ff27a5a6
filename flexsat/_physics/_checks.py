"""Validation helpers shared by the model classes: float conversion and one-line range checks.

Range checks run only on concrete values (under a JAX transformation there is nothing to
check) and raise a one-line ``ValueError`` that names the field with its TOML name and its
allowed range (``booms.length = -1.0: must be finite and > 0``).
"""

from __future__ import annotations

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
        shown = v.tolist()
        allowed = " and ".join(parts) if parts else "finite"
        raise ValueError(f"{name} = {shown}: must be finite and {allowed}")
