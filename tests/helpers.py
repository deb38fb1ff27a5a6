"""Shared test helpers: small satellites, tolerances, finite differences."""

import contextlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import flexsat as fs


def default_like(
    n_modes=2, mount_angle=0.0, log_decrement=0.0, mode_shape="clamped_free_tip", **kw
):
    """The built-in default satellite's physics, with overrides."""
    hub = fs.Hub(kw.pop("hub_mass", 100.0), kw.pop("inertia", [10.0, 12.0, 8.0]))
    booms = fs.Booms(
        length=kw.pop("length", 15.0),
        mass=kw.pop("boom_mass", 0.3),
        tip_mass=kw.pop("tip_mass", 5.0),
        bending_stiffness=kw.pop("EJ", 5.0),
        mount_angle=mount_angle,
        root_offset=kw.pop("root_offset", [0.0, 0.5]),
        log_decrement=log_decrement,
        n_modes=n_modes,
        mode_shape=mode_shape,
    )
    assert not kw, kw
    return fs.Satellite(hub, booms)


def central_difference(f, x, eps):
    """Central finite difference of scalar f at scalar x."""
    return (f(x + eps) - f(x - eps)) / (2 * eps)


def rel_err(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def tree_allclose(x, y, rtol=1e-10, atol=0.0):
    lx, ly = jax.tree_util.tree_leaves(x), jax.tree_util.tree_leaves(y)
    return len(lx) == len(ly) and all(
        np.allclose(np.asarray(a), np.asarray(b), rtol=rtol, atol=atol) for a, b in zip(lx, ly)
    )


# A tiny Monte Carlo study (n = 1, 0.05 orbits, Tsit5 at rtol 1e-5), format(samples=, chunk=).
MONTE_CARLO_TOML = """\
[booms]
modes = 1

[simulation]
orbits = 0.05
saves = 21
rtol = 1e-5
atol = 1e-7
solver = "tsit5"
max_steps = 3000

[montecarlo]
samples = {samples}
seed = 7
chunk_size = {chunk}
series_saves = 6

[montecarlo.dispersions]
"booms.tip_mass" = {{ distribution = "normal", mean = 5.0, std = 4.0 }}
"attitude.rates" = {{ distribution = "normal", mean = 0.0, std = 5e-4 }}
"booms.log_decrement" = {{ distribution = "lognormal", median = 0.03, sigma = 0.3 }}
"booms.bending_stiffness" = {{ distribution = "truncated_normal", mean = 5.0, std = 1.0, low = 3.0, high = 7.0 }}
"attitude.modal_q" = {{ distribution = "uniform", low = 0.0, high = [6.0, 0.0, 0.0, 0.0] }}
"""

MONTE_CARLO_PARAMS = (  # the parameters MONTE_CARLO_TOML disperses
    "booms.tip_mass",
    "attitude.rates",
    "booms.log_decrement",
    "booms.bending_stiffness",
    "attitude.modal_q",
)


__all__ = [
    "MONTE_CARLO_PARAMS",
    "MONTE_CARLO_TOML",
    "central_difference",
    "default_like",
    "jnp",
    "rel_err",
    "tree_allclose",
]


@contextlib.contextmanager
def no_integration():
    """Fail if ``simulate`` gets as far as compiling and starting the integration (an input it
    must refuse before that)."""
    from flexsat._numerics import _simulate

    def refuse(*args, **kwargs):
        raise AssertionError("the integration was started: the input was not refused before")

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(_simulate, "_integrate_in_segments", refuse)
        yield


# Runs the command line in a fresh interpreter for each argument list of argv[1] (JSON) and fails
# if JAX or equinox was imported (a SystemExit of --help ends each one).
_NO_JAX_SCRIPT = """
import json, sys
from flexsat.cli import main
for argv in json.loads(sys.argv[1]):
    try:
        status = main(argv)
    except SystemExit as stop:
        status = stop.code
    print(f"exit {status}")
    assert "jax" not in sys.modules, argv
    assert "equinox" not in sys.modules, argv
print("no jax", file=sys.stderr)
"""


def run_without_jax(argvs, env):
    """Run ``flexsat.cli.main`` on each of `argvs` in one new process, checking after each that
    neither JAX nor equinox was imported. **Returns:** the ``CompletedProcess`` (stdout and
    stderr captured; stdout has a line ``exit STATUS`` after each command's own output, and
    stderr ends with ``no jax`` when every check held)."""
    import json
    import subprocess
    import sys

    return subprocess.run(  # noqa: S603
        [sys.executable, "-c", _NO_JAX_SCRIPT, json.dumps([list(a) for a in argvs])],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
        check=False,
    )


def store_values(ds) -> dict:
    """A Monte Carlo dataset's values: name -> array (coordinates included)."""
    return {name: np.asarray(ds[name].values) for name in [*ds.data_vars, *ds.coords]}


def assert_same_values(ds, values):
    """`ds` holds the very `values` (``store_values``) of another run of the same study."""
    got = store_values(ds)
    assert set(got) == set(values)
    for name, v in values.items():
        # The same compiled program on the same inputs: the very same bits.
        equal_nan = v.dtype.kind == "f"
        assert np.array_equal(got[name], v, equal_nan=equal_nan), name


# A one-mode default satellite with a short run of fixed steps: the entry-point checks' model
# (tests/numerics/test_entry_checks.py, test_entry_properties.py), one compiled program for all.
ENTRY_SAT = fs.Satellite(
    fs.Hub(mass=100.0, inertia=[10.0, 12.0, 8.0]),
    fs.Booms(
        length=15.0,
        mass=0.3,
        tip_mass=5.0,
        bending_stiffness=5.0,
        root_offset=[0.0, 0.5],
        n_modes=1,
    ),
)
ENTRY_ORBIT = fs.Orbit()
ENTRY_IC = fs.InitialConditions(angles=[0.1, 0.0, 0.0])
ENTRY_TS = jnp.linspace(0.0, 20.0, 3)
# Fixed steps: the discrete solution is a smooth function of the parameters (a central
# difference checks its derivative), and one compiled program serves the whole file.
ENTRY_SETTINGS = fs.SolverSettings(fixed_steps=8)

# A short command-line run of the default satellite (one mode, 0.05 orbits, 21 saves).
SHORT_TOML = """\
[booms]
modes = 1

[simulation]
orbits = 0.05
saves = 21
"""
