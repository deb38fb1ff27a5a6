"""The checks at the library's entry points: every model checked as its constructor checks it.

``eqx.tree_at``, the way the README changes a model, builds a Module without its constructor, so
a model reaching ``solve`` or ``modes`` may hold any value. Each entry point therefore starts
with ``check_model``: the constructors' own checks run again (the ``__check_init__`` of the hub,
the booms, the orbit and the initial conditions, the one statement of each range), with the
types and the shape that ties the initial conditions to the satellite; ``solve`` adds
``check_save_times``.

- Concrete values (also under ``grad`` outside ``jit``, whose primal values are known) fail
  with the constructors' one-line ``ValueError`` naming the field, before anything is traced
  or compiled; a NaN is named as such (``booms.length = nan: must be finite and > 0 (it is
  NaN)``).
- Traced values (``solve`` under ``jit`` or ``vmap``: ``fit``, ``design``, a user's own
  program) are checked inside the program: ``check_model`` returns each check as a traced
  condition and ``guarded`` puts them on an array the computation uses
  (``eqx.branched_error_if``), NaN first. An invalid model fails with the same field's message
  (``booms.tip_mass is out of range: must be finite and >= 0``, ``booms.length is NaN``) in the
  ``EquinoxRuntimeError``; a valid one computes the same values and derivatives as before.
- ``refuse_traced``: the entry points that compute on the host (``simulate``, ``modes``,
  ``linear_model``) say in one line which function to use under a transformation, instead of a
  ``ConcretizationTypeError``.
"""

from __future__ import annotations

import contextlib

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._physics._checks import collecting, concrete, keep_traced, nan_note
from .._physics._initial import InitialConditions, check_modal_start
from .._physics._orbit import Orbit
from .._physics._satellite import Booms, Hub, Satellite


def _require_type(entry: str, name: str, value, cls) -> None:
    if not isinstance(value, cls):
        raise TypeError(
            f"flexsat.{entry}: {name} must be a flexsat.{cls.__name__}, got {type(value).__name__}"
        )


def _rerun_checks(module) -> None:
    """The module's ``__check_init__`` (of each class that defines one, base first)."""
    for cls in reversed(type(module).__mro__):
        check = cls.__dict__.get("__check_init__")
        if check is not None:
            check(module)


def check_model(entry: str, sat, orbit, ic=None, *, in_program: bool = True) -> list:
    """Check a model at the entry point `entry` (its public name, for messages).

    **Arguments:** `sat`, `orbit` and `ic` (``None``: not an input of this entry point);
    `in_program`: keep the checks of traced values (``False``: skip them, as the constructors
    do).

    **Returns:** the traced conditions, for ``guarded`` (empty where every value is concrete).

    **Raises:** ``TypeError`` for a model of the wrong type; ``ValueError`` (the constructors'
    one-line message) for a value out of range, a NaN or a wrong shape.
    """
    _require_type(entry, "sat", sat, Satellite)
    _require_type(entry, "sat.hub", sat.hub, Hub)
    _require_type(entry, "sat.booms", sat.booms, Booms)
    _require_type(entry, "orbit", orbit, Orbit)
    modules = [sat.hub, sat.booms, orbit]
    if ic is not None:
        _require_type(entry, "ic", ic, InitialConditions)
        modules.append(ic)
    with collecting() if in_program else contextlib.nullcontext([]) as traced:
        for module in modules:
            _rerun_checks(module)
        if ic is not None:
            check_modal_start(ic, sat.n_coordinates)
    return traced


def check_save_times(ts) -> list:
    """Check ``solve``'s save times: a vector of finite times >= 0 that never decrease, the
    last > 0 (the run goes from 0 to ``ts[-1]``).

    **Returns:** the traced conditions, for ``guarded``. **Raises:** ``ValueError`` naming the
    first bad entry.
    """
    if np.ndim(ts) != 1 or np.shape(ts)[0] < 1:
        raise ValueError(f"ts must be a vector of save times (s), got shape {np.shape(ts)}")
    v = concrete(ts)
    if v is None:
        with collecting() as traced:
            t = jnp.asarray(ts, float)
            keep_traced(jnp.isnan(t), "ts is NaN: save times must be finite", is_nan=True)
            keep_traced(~jnp.isfinite(t) | (t < 0), "ts is out of range: must be finite and >= 0")
            keep_traced(t[1:] < t[:-1], "ts is out of range: save times must not decrease")
            keep_traced(t[-1] <= 0, "ts is out of range: the last save time must be > 0")
        return traced
    v = np.asarray(v, float)
    bad = np.flatnonzero(~np.isfinite(v) | (v < 0))
    if len(bad):
        i = int(bad[0])
        raise ValueError(
            f"ts[{i}] = {float(v[i])!r}: save times must be finite and >= 0{nan_note(v[i])}"
        )
    down = np.flatnonzero(v[1:] < v[:-1])
    if len(down):
        i = int(down[0])
        raise ValueError(
            f"ts[{i + 1}] = {float(v[i + 1])!r} < ts[{i}] = {float(v[i])!r}: save times must not decrease"
        )
    if not v[-1] > 0:
        raise ValueError(
            f"ts[-1] = {float(v[-1])!r}: the last save time must be > 0 (runs start at 0)"
        )
    return []


def guarded(x, traced: list):
    """`x`, unchanged, carrying the traced conditions of ``check_model`` and
    ``check_save_times``: the program fails with the first bad one's message (NaN first)."""
    if not traced:
        return x
    ordered = sorted(traced, key=lambda c: not c[2])
    bad = jnp.stack([c[0] for c in ordered])
    return eqx.branched_error_if(x, jnp.any(bad), jnp.argmax(bad), tuple(c[1] for c in ordered))


def refuse_traced(entry: str, instead: str, *inputs) -> None:
    """Raise a one-line ``ValueError`` if any input holds a JAX tracer (the entry point was
    called under ``jit``, ``vmap`` or ``grad``, but computes on the host); `instead` says what to
    use there."""
    if any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree_util.tree_leaves(inputs)):
        raise ValueError(
            f"flexsat.{entry} cannot run under jax.jit, jax.vmap or jax.grad (its inputs are "
            f"traced): {instead}"
        )
