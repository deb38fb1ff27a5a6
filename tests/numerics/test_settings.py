"""The one solver-settings object: its checks, its use by every entry point, and one compilation
for equal settings."""

import diffrax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import default_like

import flexsat as fs


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"rtol": 0.0}, ["simulation.rtol", "> 0"]),
        ({"rtol": 1.0}, ["simulation.rtol", "< 1"]),
        ({"atol": -1.0}, ["simulation.atol", "> 0"]),
        ({"solver": "euler"}, ["simulation.solver", "dopri8"]),
        ({"max_steps": 0}, ["simulation.max_steps", ">= 1"]),
        ({"max_steps": 2.5}, ["simulation.max_steps", "integer"]),
    ],
)
def test_bad_settings_name_the_field(kwargs, words):
    with pytest.raises(ValueError) as info:
        fs.SolverSettings(**kwargs)
    assert all(w in str(info.value) for w in words) and "\n" not in str(info.value)


def test_equal_settings_are_one_static_argument():
    a, b = (
        fs.SolverSettings(rtol=1e-6, max_steps=1000),
        fs.SolverSettings(1e-6, 1e-10, "dopri8", 1000),
    )
    assert a == b and hash(a) == hash(b)
    assert a.replace(rtol=None) is a and a.replace(rtol=1e-7).rtol == 1e-7


def test_settings_and_keywords_give_the_same_run():
    """``settings=`` and the individual keywords are two spellings of one run; the config's
    settings are those of its [simulation] table."""
    sat = default_like(n_modes=1)
    orbit, ic = fs.Orbit(), fs.InitialConditions(angles=[0.1, 0.0, 0.0])
    kw = {"orbits": 0.05, "saves": 11}
    one = fs.simulate(sat, orbit, ic, settings=fs.SolverSettings(rtol=1e-7, solver="tsit5"), **kw)
    two = fs.simulate(sat, orbit, ic, rtol=1e-7, solver="tsit5", **kw)
    np.testing.assert_array_equal(one.pitch, two.pitch)
    assert one.settings == two.settings and one.rtol == 1e-7 and one.solver == "tsit5"
    three = fs.simulate(sat, orbit, ic, rtol=1e-9, **kw)
    assert np.max(np.abs(three.pitch - one.pitch)) > 0  # the settings reach the solver
    from flexsat.config import parse_config

    cfg = parse_config({"simulation": {"rtol": 1e-7, "solver": "tsit5", "max_steps": 1234}})
    assert cfg.settings == fs.SolverSettings(1e-7, 1e-10, "tsit5", 1234)
    ys, result, _ = fs.solve(sat, orbit, ic, jnp.linspace(0.0, 60.0, 3), settings=cfg.settings)
    assert result == diffrax.RESULTS.successful and np.all(np.isfinite(np.asarray(ys)))
