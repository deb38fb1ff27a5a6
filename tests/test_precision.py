"""Entry points refuse 32-bit JAX: ``PrecisionError`` naming the entry point and the one line
that enables 64-bit JAX, and the global flag left as it was.

The test process runs with x64 on (``conftest.py``), so the entry points are called in one
subprocess with JAX's defaults (x64 off), which reports each outcome as JSON.
"""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import jax
import pytest

import flexsat as fs
from flexsat._physics._checks import X64_LINE, require_x64

# Each entry point called with small valid inputs; the models are built with x64 off, except the
# inputs that are themselves the product of an entry point (a DesignProblem), built inside
# ``jax.enable_x64(True)``, which restores the flag on exit.
_SCRIPT = textwrap.dedent(
    """
    import json, sys, tempfile, warnings
    import jax
    import numpy as np
    import flexsat as fs
    from flexsat.config import load_config, parse_config

    before = bool(jax.config.jax_enable_x64)
    cfg = load_config(None)
    sat, orbit, ic = cfg.satellite, cfg.orbit, cfg.initial
    with jax.enable_x64(True):
        problem = fs.design_problem(sat, orbit, ic, orbits=0.01, saves=3)
    times = np.linspace(0.0, 10.0, 3)
    obs = fs.observations(times, {"pitch": np.zeros(3)}, sigma=1e-3)
    ts = np.array([0.0, 1.0])
    tiny = dict(solver="dopri5", max_steps=16)  # if a guard is missing: a short failed run
    store = tempfile.mkdtemp()
    mc = parse_config({"montecarlo": {"samples": 1}, "simulation": {"duration": 1.0, "saves": 2}})
    calls = {
        "simulate": lambda: fs.simulate(sat, orbit, ic, duration_s=1.0, saves=2, **tiny),
        "solve": lambda: fs.solve(sat, orbit, ic, ts, **tiny),
        "equilibrium": lambda: fs.equilibrium(sat, orbit),
        "state_matrix": lambda: fs.state_matrix(sat, orbit),
        "linearize": lambda: fs.linearize(sat, orbit),
        "modes": lambda: fs.modes(sat, orbit),
        "natural_frequencies": lambda: fs.natural_frequencies(sat, orbit),
        "rms_pointing": lambda: fs.rms_pointing(sat, orbit, ic, ts, solver="dopri5"),
        "misfit": lambda: fs.misfit(sat, orbit, ic, obs, "booms.tip_mass"),
        "fit": lambda: fs.fit(sat, orbit, ic, obs, "booms.tip_mass", max_steps=1),
        "design_problem": lambda: fs.design_problem(sat, orbit, ic, orbits=0.01, saves=3),
        "design": lambda: fs.design(problem, inner_steps=1, outer_steps=1),
        "evaluate_design": lambda: fs.evaluate_design(problem, np.array([15.0, 5.0])),
        "sensitivity": lambda: fs.sensitivity(sat, orbit, ic, outputs=("frequencies",)),
        "stability_map": lambda: fs.stability_map(sat, orbit, {"booms.tip_mass": [1.0, 5.0]}),
        "monte_carlo": lambda: fs.monte_carlo(mc, store + "/mc.zarr"),
    }
    out = {}
    for name, call in calls.items():
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                call()
            out[name] = {"type": None, "message": ""}
        except Exception as err:
            out[name] = {"type": type(err).__name__, "message": str(err)}
        out[name]["x64_after"] = bool(jax.config.jax_enable_x64)
    print(json.dumps({"x64_before": before, "results": out}))
    """
)

ENTRY_POINTS = [
    "simulate",
    "solve",
    "equilibrium",
    "state_matrix",
    "linearize",
    "modes",
    "natural_frequencies",
    "rms_pointing",
    "misfit",
    "fit",
    "design_problem",
    "design",
    "evaluate_design",
    "sensitivity",
    "stability_map",
    "monte_carlo",
]


@pytest.fixture(scope="module")
def x64_off_run():
    env = {k: v for k, v in os.environ.items() if not k.startswith("JAX_")}
    env["JAX_PLATFORMS"] = "cpu"
    root = Path(__file__).resolve().parents[1]
    proc = subprocess.run(
        [sys.executable, "-c", _SCRIPT],
        capture_output=True,
        text=True,
        cwd=root,
        env=env,
        timeout=600,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("name", ENTRY_POINTS)
def test_entry_point_refuses_float32(x64_off_run, name):
    assert x64_off_run["x64_before"] is False
    got = x64_off_run["results"][name]
    assert got["type"] == "PrecisionError", got
    message = got["message"]
    assert "\n" not in message
    assert f"flexsat.{name} " in message
    assert 'jax.config.update("jax_enable_x64", True)' in message
    assert got["x64_after"] is False  # read, never switched on behind the caller's back


def test_every_entry_point_is_run():
    """The list covers every entry point that computes (the public names of the brief)."""
    assert set(ENTRY_POINTS) <= set(dir(fs))


def test_precision_error_is_a_value_error():
    assert issubclass(fs.PrecisionError, ValueError)  # the CLI's exit code 2 covers it
    assert X64_LINE == 'jax.config.update("jax_enable_x64", True)'


def test_guard_passes_with_x64_and_under_transformations():
    assert jax.config.jax_enable_x64
    require_x64("simulate")  # no error

    def f(x):
        require_x64("simulate")  # runs at trace time: reads the flag only
        return 2.0 * x

    assert float(jax.jit(jax.grad(f))(1.0)) == 2.0
    assert jax.vmap(f)(jax.numpy.ones(3)).shape == (3,)
    with jax.enable_x64(False), pytest.raises(fs.PrecisionError, match="flexsat.simulate needs"):
        require_x64("simulate")
    assert jax.config.jax_enable_x64  # the context restored it; the guard did not touch it
