"""The library's entry points check their models as the constructors do, also for models
changed with ``eqx.tree_at`` (which bypasses the constructors): before tracing, with the
constructors' one-line message naming the field; inside the program where values are traced.

The facts: the message each constructor gives for the same value (one statement of each range),
and, under ``jit`` and ``grad``, the values and derivatives of the unchecked eager run.
"""

from __future__ import annotations

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import flexsat as fs
from flexsat import config
from helpers import ENTRY_IC as IC
from helpers import ENTRY_ORBIT as ORBIT
from helpers import ENTRY_SAT as SAT
from helpers import ENTRY_SETTINGS as SETTINGS
from helpers import ENTRY_TS as TS



def _set(model, where, value):
    return eqx.tree_at(where, model, jnp.asarray(value, float))


# (what, the changed inputs (sat, orbit, ic), the exact one-line message): the cases that
# were silent wrong answers or misleading diagnoses.
_BAD = {
    "negative hub mass": (
        (_set(SAT, lambda s: s.hub.mass, -1.0), ORBIT, IC),
        "hub.mass = -1.0: must be finite and > 0",
    ),
    "NaN initial angle": (
        (SAT, ORBIT, _set(IC, lambda i: i.angles, [np.nan, 0.0, 0.0])),
        "attitude.angles = [nan, 0.0, 0.0]: must be finite (entry 0 is NaN)",
    ),
    "NaN initial rate": (
        (SAT, ORBIT, _set(IC, lambda i: i.rates, [0.0, 0.0, np.nan])),
        "attitude.rates = [0.0, 0.0, nan]: must be finite (entry 2 is NaN)",
    ),
    "negative hub inertia": (
        (_set(SAT, lambda s: s.hub.inertia, [-10.0, 12.0, 8.0]), ORBIT, IC),
        "hub.inertia = [-10.0, 12.0, 8.0]: must be finite and > 0",
    ),
    "inertia against the triangle inequality": (
        (_set(SAT, lambda s: s.hub.inertia, [30.0, 12.0, 8.0]), ORBIT, IC),
        "hub.inertia = [30.0, 12.0, 8.0]: each moment must be <= the sum of the other two",
    ),
    "negative EJ": (
        (_set(SAT, lambda s: s.booms.bending_stiffness, -5.0), ORBIT, IC),
        "booms.bending_stiffness = -5.0: must be finite and > 0",
    ),
    "NaN EJ": (
        (_set(SAT, lambda s: s.booms.bending_stiffness, np.nan), ORBIT, IC),
        "booms.bending_stiffness = nan: must be finite and > 0 (it is NaN)",
    ),
    "e = 1.5": (
        (SAT, _set(ORBIT, lambda o: o.eccentricity, 1.5), IC),
        "orbit.eccentricity = 1.5: must be finite and >= 0 and < 1",
    ),
    "negative tip mass": (
        (_set(SAT, lambda s: s.booms.tip_mass, -1.0), ORBIT, IC),
        "booms.tip_mass = -1.0: must be finite and >= 0",
    ),
    "zero length": (
        (_set(SAT, lambda s: s.booms.length, 0.0), ORBIT, IC),
        "booms.length = 0.0: must be finite and > 0",
    ),
    "negative decrement": (
        (_set(SAT, lambda s: s.booms.log_decrement, -0.1), ORBIT, IC),
        "booms.log_decrement = -0.1: must be finite and >= 0",
    ),
    "negative mu": (
        (SAT, _set(ORBIT, lambda o: o.mu, -1.0), IC),
        "orbit.mu = -1.0: must be finite and > 0",
    ),
    "inertia of 4 entries": (
        (_set(SAT, lambda s: s.hub.inertia, [10.0, 12.0, 8.0, 1.0]), ORBIT, IC),
        "hub.inertia must have 3 entries [J1, J2, J3], got shape (4,)",
    ),
    "angles of 2 entries": (
        (SAT, ORBIT, _set(IC, lambda i: i.angles, [0.1, 0.0])),
        "attitude.angles must have 3 entries, got shape (2,)",
    ),
    "length of shape (2,)": (
        (_set(SAT, lambda s: s.booms.length, [15.0, 15.0]), ORBIT, IC),
        "booms.length must be a scalar, got shape (2,)",
    ),
    "modal_q of the wrong length": (
        (SAT, ORBIT, eqx.tree_at(lambda i: i.q, IC, jnp.zeros(3), is_leaf=lambda x: x is None)),
        "attitude.modal_q must have 4n = 4 entries, got shape (3,)",
    ),
}


def _no_compile(monkeypatch):
    """Fail if the integration is compiled or run (the input must be refused before)."""
    from flexsat._numerics import _simulate

    def refuse(*args, **kwargs):
        raise AssertionError("the integration was started: the input was not refused before")

    monkeypatch.setattr(_simulate, "_solve", refuse)
    monkeypatch.setattr(_simulate, "_integrate_in_segments", refuse)


def _one_line(info) -> str:
    text = str(info.value)
    assert "\n" not in text
    return text


@pytest.mark.parametrize("case", list(_BAD))
def test_solve_and_simulate_refuse_a_changed_model_in_one_line_naming_the_field(case, monkeypatch):
    (sat, orbit, ic), message = _BAD[case]
    _no_compile(monkeypatch)
    with pytest.raises(ValueError) as info:
        fs.solve(sat, orbit, ic, TS)
    assert _one_line(info) == message
    with pytest.raises(ValueError) as info:
        fs.simulate(sat, orbit, ic, duration_s=20.0, saves=3)
    assert _one_line(info) == message


def test_the_messages_are_the_constructors_own():
    # One statement of each range: the same value given to the constructor says the same.
    with pytest.raises(ValueError) as info:
        fs.Booms(length=15.0, mass=0.3, tip_mass=-1.0, bending_stiffness=5.0)
    assert str(info.value) == _BAD["negative tip mass"][1]
    with pytest.raises(ValueError) as info:
        fs.Hub(mass=100.0, inertia=[10.0, 12.0, 8.0, 1.0])
    assert str(info.value) == _BAD["inertia of 4 entries"][1]


@pytest.mark.parametrize("case", ["negative EJ", "NaN EJ", "e = 1.5", "negative hub inertia"])
def test_the_linear_entry_points_refuse_a_changed_model(case):
    (sat, orbit, _), message = _BAD[case]
    for entry in (fs.modes, fs.linear_model, fs.linearize, fs.equilibrium):
        with pytest.raises(ValueError) as info:
            entry(sat, orbit)
        assert _one_line(info) == message, entry


def test_the_studies_refuse_a_changed_model():
    (sat, orbit, ic), message = _BAD["negative tip mass"]
    calls = {
        "sensitivity": lambda: fs.sensitivity(sat, orbit, ic, outputs=("frequencies",)),
        "design_problem": lambda: fs.design_problem(sat, orbit, ic),
        "stability_map": lambda: fs.stability_map(
            sat, orbit, {"tip_mass": [1.0, 2.0], "length": [10.0, 15.0]}
        ),
        "fit": lambda: fs.fit(
            sat, orbit, ic, fs.observations([0.0, 10.0], {"pitch": [0.1, 0.1]}), "tip_mass"
        ),
    }
    for name, call in calls.items():
        with pytest.raises(ValueError) as info:
            call()
        assert _one_line(info) == message, name
    problem = fs.design_problem(SAT, ORBIT, IC)
    bad = eqx.tree_at(lambda p: p.base[0].booms.tip_mass, problem, jnp.asarray(-1.0))
    with pytest.raises(ValueError) as info:
        fs.design(bad)
    assert _one_line(info) == message


@pytest.mark.parametrize(
    "ts, message",
    [
        ([0.0, np.nan, 20.0], "ts[1] = nan: save times must be finite and >= 0 (it is NaN)"),
        ([0.0, 20.0, 10.0], "ts[2] = 10.0 < ts[1] = 20.0: save times must not decrease"),
        ([-1.0, 20.0], "ts[0] = -1.0: save times must be finite and >= 0"),
        ([0.0], "ts[-1] = 0.0: the last save time must be > 0 (runs start at 0)"),
        ([[0.0, 20.0]], "ts must be a vector of save times (s), got shape (1, 2)"),
    ],
)
def test_solve_refuses_bad_save_times_in_one_line(ts, message, monkeypatch):
    _no_compile(monkeypatch)
    with pytest.raises(ValueError) as info:
        fs.solve(SAT, ORBIT, IC, jnp.asarray(ts))
    assert _one_line(info) == message


def test_simulate_under_jit_says_to_use_solve():
    with pytest.raises(ValueError) as info:
        jax.jit(lambda s: fs.simulate(s, ORBIT, IC, duration_s=20.0, saves=3).pitch)(SAT)
    assert _one_line(info).startswith("flexsat.simulate cannot run under jax.jit")
    assert "use flexsat.solve" in str(info.value)
    with pytest.raises(ValueError) as info:
        jax.grad(lambda m: fs.simulate(_set(SAT, lambda s: s.booms.tip_mass, m), ORBIT).pitch[-1])(
            5.0
        )
    assert "use flexsat.solve" in _one_line(info)


# --- traced values: one compiled program (the whole model is an argument) serves every case.

_solve_jit = jax.jit(lambda sat, orbit, ic, ts: fs.solve(sat, orbit, ic, ts, settings=SETTINGS))


@pytest.mark.verify
def test_under_jit_a_valid_model_computes_what_the_eager_solve_does_and_a_bad_one_fails():
    ys_jit, result, _ = _solve_jit(SAT, ORBIT, IC, TS)
    ys, _, _ = fs.solve(SAT, ORBIT, IC, TS, settings=SETTINGS)
    assert result == diffrax.RESULTS.successful
    np.testing.assert_array_equal(np.asarray(ys_jit), np.asarray(ys))  # the check changes nothing
    traced = {
        "negative tip mass": "booms.tip_mass is out of range: must be finite and >= 0",
        "NaN EJ": "booms.bending_stiffness is NaN",
        "e = 1.5": "orbit.eccentricity is out of range: must be finite and >= 0 and < 1",
        "negative decrement": "booms.log_decrement is out of range: must be finite and >= 0",
        "inertia against the triangle inequality": (
            "hub.inertia is out of range: each moment must be <= the sum of the other two"
        ),
        "NaN initial rate": "attitude.rates is NaN",
    }
    for case, message in traced.items():
        (sat, orbit, ic), _ = _BAD[case]
        with pytest.raises(Exception) as info:
            jax.block_until_ready(_solve_jit(sat, orbit, ic, TS))
        assert message in str(info.value), case
    with pytest.raises(Exception) as info:
        jax.block_until_ready(_solve_jit(SAT, ORBIT, IC, TS.at[1].set(jnp.nan)))
    assert "ts is NaN" in str(info.value)
    with pytest.raises(Exception) as info:
        jax.block_until_ready(_solve_jit(SAT, ORBIT, IC, TS[::-1]))
    assert "ts is out of range: save times must not decrease" in str(info.value)


def test_a_nan_is_named_before_a_range_it_also_breaks():
    # NaN inertia also fails the triangle inequality; NaN is what the message names.
    sat = _set(SAT, lambda s: s.hub.inertia, [np.nan, 12.0, 8.0])
    with pytest.raises(Exception) as info:
        jax.block_until_ready(_solve_jit(sat, ORBIT, IC, TS))
    assert "hub.inertia is NaN" in str(info.value)


def test_under_vmap_a_bad_sample_is_named():
    masses = jnp.asarray([5.0, -1.0])

    def run(m):
        return fs.solve(_set(SAT, lambda s: s.booms.tip_mass, m), ORBIT, IC, TS, settings=SETTINGS)[
            0
        ]

    with pytest.raises(Exception) as info:
        jax.block_until_ready(jax.vmap(run)(masses))
    assert "booms.tip_mass is out of range: must be finite and >= 0" in str(info.value)


def test_under_eager_grad_the_primal_values_are_checked_before_anything_runs(monkeypatch):
    # (Derivatives through the in-program checks: tests/studies/test_fit.py and test_design.py
    # differentiate solve under jit.)
    _no_compile(monkeypatch)

    def rate_end(m):
        sat = _set(SAT, lambda s: s.booms.tip_mass, m)
        return fs.solve(sat, ORBIT, IC, TS, settings=SETTINGS)[0][-1, 5]

    with pytest.raises(ValueError) as info:
        jax.grad(rate_end)(-1.0)
    assert _one_line(info) == "booms.tip_mass = -1.0: must be finite and >= 0"


def test_monte_carlo_takes_its_models_through_the_constructors():
    # monte_carlo reads its models from a configuration's TOML, whose parsing builds them with
    # the constructors: a changed model is refused when its configuration is made.
    with pytest.raises(ValueError) as info:
        config.config_from_models(_set(SAT, lambda s: s.booms.tip_mass, -1.0), ORBIT, IC)
    assert "booms.tip_mass = -1.0: must be finite and >= 0" in _one_line(info)
