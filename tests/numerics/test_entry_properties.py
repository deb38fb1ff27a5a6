"""Property-based tests of the library's entry points on models changed with ``eqx.tree_at``.

Random models from a valid one with one field pushed out of its range, given a wrong shape or a
NaN must be refused before anything is compiled, in one line naming that field, with the message
its constructor gives for the same value; models kept in range must run (one compiled program
serves them all: same shapes and settings, a short run). The README's gradient example is run
with perturbed parameters.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import flexsat as fs
from helpers import ENTRY_IC as IC
from helpers import ENTRY_ORBIT as ORBIT
from helpers import ENTRY_SAT as SAT
from helpers import ENTRY_SETTINGS as SETTINGS
from helpers import ENTRY_TS as TS

CHEAP = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _finite(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


def _outside(lo=None, hi=None, lo_open=False, hi_open=False):
    """Values outside [lo, hi] (an open end: the end itself is outside too), or inf."""
    parts = [st.sampled_from([math.inf, -math.inf])]
    if lo is not None:
        parts.append(st.floats(max_value=lo, exclude_max=not lo_open, allow_nan=False))
    if hi is not None:
        parts.append(st.floats(min_value=hi, exclude_min=not hi_open, allow_nan=False))
    return st.one_of(parts)


# name (TOML) -> (module index in (sat, orbit, ic), path in it, in range, out of range)
_SCALARS = {
    "hub.mass": (0, ("hub", "mass"), _finite(50.0, 200.0), _outside(0.0, lo_open=True)),
    "booms.length": (0, ("booms", "length"), _finite(10.0, 20.0), _outside(0.0, lo_open=True)),
    "booms.mass": (0, ("booms", "mass"), _finite(0.1, 1.0), _outside(0.0, lo_open=True)),
    "booms.tip_mass": (0, ("booms", "tip_mass"), _finite(0.0, 10.0), _outside(0.0)),
    "booms.bending_stiffness": (
        0,
        ("booms", "bending_stiffness"),
        _finite(3.0, 20.0),
        _outside(0.0, lo_open=True),
    ),
    "booms.log_decrement": (0, ("booms", "log_decrement"), _finite(0.0, 0.2), _outside(0.0)),
    "booms.mount_angle": (
        0,
        ("booms", "mount_angle"),
        _finite(-0.2, 0.2),
        _outside(-math.pi / 2, math.pi / 2, lo_open=True),
    ),
    "orbit.mu": (1, ("mu",), _finite(3.9e14, 4.1e14), _outside(0.0, lo_open=True)),
    "orbit.eccentricity": (
        1,
        ("eccentricity",),
        _finite(0.0, 0.01),
        _outside(0.0, 1.0, hi_open=True),
    ),
    "orbit.inclination": (1, ("inclination",), _finite(0.0, 3.0), _outside(0.0, math.pi)),
}
_VECTORS = {  # name -> (index, path, valid shape)
    "hub.inertia": (0, ("hub", "inertia"), (3,)),
    "booms.root_offset": (0, ("booms", "root_offset"), (2,)),
    "attitude.angles": (2, ("angles",), (3,)),
    "attitude.rates": (2, ("rates",), (3,)),
}
_ALL = {**{k: v[:2] for k, v in _SCALARS.items()}, **{k: v[:2] for k, v in _VECTORS.items()}}


def _changed(name, value, models=(SAT, ORBIT, IC)):
    """`models` (sat, orbit, ic) with field `name` set to `value` by ``eqx.tree_at``."""
    index, path = _ALL[name]
    models = list(models)

    def where(m):
        for p in path:
            m = getattr(m, p)
        return m

    models[index] = eqx.tree_at(where, models[index], jnp.asarray(value, float))
    return tuple(models)


def _constructor_message(name, value):
    """What the field's own constructor says of the same value (None: it accepts it)."""
    index, path = _ALL[name]
    module = [SAT, ORBIT, IC][index]
    for p in path[:-1]:
        module = getattr(module, p)
    kwargs = {f.name: getattr(module, f.name) for f in dataclasses.fields(module)}
    kwargs[path[-1]] = np.asarray(value, float)
    try:
        type(module)(**kwargs)
    except ValueError as err:
        return str(err)
    return None


@contextlib.contextmanager
def _nothing_compiled():
    from flexsat._numerics import _linear, _simulate

    def refuse(*args, **kwargs):
        raise AssertionError("the computation started: the input was not refused before")

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(_simulate, "_solve", refuse)
        mp.setattr(_linear, "_state_matrix_jit", refuse)
        yield


def _refused(models, entry):
    with _nothing_compiled(), pytest.raises(ValueError) as info:
        if entry == "solve":
            fs.solve(*models, TS, settings=SETTINGS)
        else:
            fs.modes(*models[:2])
    text = str(info.value)
    assert "\n" not in text
    return text


_ENTRIES = st.sampled_from(["solve", "modes"])


@CHEAP
@given(data=st.data(), entry=_ENTRIES)
def test_a_field_out_of_range_is_refused_with_its_constructors_message(data, entry):
    name = data.draw(st.sampled_from(sorted(_SCALARS)))
    value = data.draw(_SCALARS[name][3])
    text = _refused(_changed(name, value), entry)
    assert text.startswith(f"{name} = "), text
    assert text == _constructor_message(name, value)


@CHEAP
@given(data=st.data(), entry=_ENTRIES)
def test_a_wrong_shape_is_refused_naming_the_field(data, entry):
    names = sorted(_ALL) if entry == "solve" else sorted(k for k in _ALL if _ALL[k][0] < 2)
    name = data.draw(st.sampled_from(names))
    valid = [_VECTORS[name][2] if name in _VECTORS else ()]
    if name == "booms.log_decrement":
        valid.append((SAT.n_modes,))  # one per mode
    shape = data.draw(
        st.lists(st.integers(0, 4), min_size=0, max_size=2)
        .map(tuple)
        .filter(lambda s: s not in valid)
    )
    text = _refused(_changed(name, np.ones(shape)), entry)
    assert text.startswith(f"{name} must "), text
    assert text.endswith(f"got shape {shape}"), text


@CHEAP
@given(data=st.data(), entry=_ENTRIES)
def test_a_nan_anywhere_is_named_as_nan(data, entry):
    names = sorted(_ALL) if entry == "solve" else sorted(k for k in _ALL if _ALL[k][0] < 2)
    name = data.draw(st.sampled_from(names))
    index, path = _ALL[name]
    module = [SAT, ORBIT, IC][index]
    for p in path:
        module = getattr(module, p)
    value = np.array(module, float)
    if value.ndim:
        value[data.draw(st.integers(0, value.size - 1))] = np.nan
    else:
        value = np.float64(np.nan)
    text = _refused(_changed(name, value), entry)
    assert text.startswith(name), text  # booms.root_offset[R1] = nan: ...
    assert "is NaN)" in text, text


@CHEAP
@given(
    ts=st.lists(st.one_of(_finite(0.0, 100.0), st.just(math.nan)), min_size=2, max_size=5).filter(
        lambda t: any(math.isnan(x) for x in t) or any(b < a for a, b in zip(t, t[1:]))
    )
)
def test_save_times_with_a_nan_or_a_step_back_are_refused(ts):
    with _nothing_compiled(), pytest.raises(ValueError) as info:
        fs.solve(SAT, ORBIT, IC, jnp.asarray(ts), settings=SETTINGS)
    nan = [i for i, x in enumerate(ts) if math.isnan(x)]
    if nan:  # a NaN is named first, wherever it is
        expected = f"ts[{nan[0]}] = nan: save times must be finite and >= 0 (it is NaN)"
    else:
        i = next(i for i in range(1, len(ts)) if ts[i] < ts[i - 1])
        expected = (
            f"ts[{i}] = {ts[i]!r} < ts[{i - 1}] = {ts[i - 1]!r}: save times must not decrease"
        )
    assert str(info.value) == expected


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_a_model_kept_in_range_runs(data):
    # Every change keeps the shapes and settings: one compiled program serves every example.
    models = (SAT, ORBIT, IC)
    for name in data.draw(st.lists(st.sampled_from(sorted(_SCALARS)), max_size=3, unique=True)):
        value = data.draw(_SCALARS[name][2])
        assert _constructor_message(name, value) is None  # the constructor agrees it is valid
        models = _changed(name, value, models)
    ys, result, _ = fs.solve(*models, TS, settings=SETTINGS)
    assert result == diffrax.RESULTS.successful
    assert np.all(np.isfinite(np.asarray(ys)))


# --- the README's gradient example (README.md), perturbed.


def _mean_square_pitch(values):  # the README's function, over a shorter run
    tip_mass, bending_stiffness = values
    s = eqx.tree_at(lambda s: s.booms.tip_mass, SAT, tip_mass)
    s = eqx.tree_at(lambda s: s.booms.bending_stiffness, s, bending_stiffness)
    ys, _, _ = fs.solve(s, ORBIT, IC, jnp.linspace(0.0, 150.0, 6), settings=SETTINGS)
    return jnp.mean(fs.observables(fs.coefficients(s), ys)["pitch"] ** 2)


@CHEAP
@given(tip_mass=st.one_of(_outside(0.0), st.just(math.nan)), stiffness=_finite(3.0, 20.0))
def test_the_readme_gradient_of_an_out_of_range_parameter_is_refused_in_one_line(
    tip_mass, stiffness
):
    with _nothing_compiled(), pytest.raises(ValueError) as info:
        jax.grad(_mean_square_pitch)(jnp.asarray([tip_mass, stiffness]))
    text = str(info.value)
    assert "\n" not in text and text.startswith("booms.tip_mass = ")
    assert ("is NaN" in text) == math.isnan(tip_mass)


@pytest.mark.verify
@settings(max_examples=2, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tip_mass=_finite(1.0, 10.0), stiffness=_finite(3.0, 20.0))
def test_the_readme_gradient_of_perturbed_parameters_is_finite(tip_mass, stiffness):
    grad = jax.grad(_mean_square_pitch)(jnp.asarray([tip_mass, stiffness]))
    assert np.all(np.isfinite(np.asarray(grad))) and np.any(np.asarray(grad) != 0.0)
