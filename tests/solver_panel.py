"""The accuracy panel of the integrators: one-orbit runs that any solver must reproduce against a
tight reference (Dopri8 at rtol 1e-11), cached in ``tests/data/solver_panel.npz`` by
``python tests/data/make_solver_panel.py`` (not part of the test suite: a few minutes).

Each case is a configuration (TOML text over the built-in defaults) that stresses one thing the
integrator must get right: more modes (a stiffer top bending frequency), stiff or soft booms, an
eccentric orbit, an excited boom, large librations, a tumbling start, no structural damping, and
the environment and control options.

What the cached panel's numbers depend on, and how ``solver_panel.npz`` records it (checked by
``tests/numerics/test_solver_accuracy.py``, which names the command that regenerates it):

- its driver (``tests/data/make_solver_panel.py``: the tight settings, what is stored) and these
  case definitions, by the sha256 of their text (``PANEL_SOURCES``);
- flexsat's model, since the runs are flexsat's own equations solved tightly: the built-in
  defaults, the TOML-to-model mapping, the equations and the observables. They are recorded by
  what they compute, not by the text of the thirty modules they span (an edit of a docstring or a
  refactor is no change of the data): ``model_fingerprint``, each case's start, and the vector
  field and observables at a perturbation of it, compared to 1e-10 relative (a change of the model
  moves them far more, rounding far less);
- not the integration's plumbing (segments, step-size control): the stored runs come with their
  own error estimate (the difference from a tenfold tighter run), which the tests check is far
  below every bound they apply; a change there moves them within it. Nor the library versions
  (jax, diffrax).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

SAVES = 201

# EJ = 60 N m^2 booms on a heavier hub: the top bending mode far above the orbit.
STIFF = """
[hub]
mass = 100.0
inertia = [20.0, 25.0, 15.0]
[booms]
length = 15.0
mass = 1.5
tip_mass = 4.0
bending_stiffness = 60.0
modes = 2
"""

CASES: dict[str, str] = {
    **{f"default_n{n}": f"[booms]\nmodes = {n}\n" for n in (1, 2, 3, 4)},
    "stiff_ej60": STIFF,
    "soft_100m": "[booms]\nlength = 100.0\nmass = 2.0\nmodes = 2\n",
    "eccentric_e01": "[orbit]\neccentricity = 0.1\n",
    "modal_1cm": "[attitude]\nmodal_q = [0.01, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\n",
    "libration_rate_1e-3": "[attitude]\nrates = [0.0, 1e-3, 0.0]\n",
    "tumbling_0.01": "[attitude]\nrates = [0.0, 0.01, 0.0]\n",
    "undamped": "[booms]\nlog_decrement = 0.0\n",
    "thermal": "[thermal]\n",
    "aero": "[aero]\n",
    "control": "[control]\nrate_gain = 0.5\nwheel_momentum = 0.2\n",
}


def case_config(name: str):
    """The ``Config`` of a panel case (one orbit, ``SAVES`` saves)."""
    import tomllib

    from flexsat.config import parse_config

    data = tomllib.loads(CASES[name])
    data.setdefault("simulation", {}).update({"orbits": 1.0, "saves": SAVES})
    return parse_config(data)


ROOT = Path(__file__).resolve().parents[1]
PANEL_SOURCES = ("tests/data/make_solver_panel.py", "tests/solver_panel.py")
REGENERATE = "python tests/data/make_solver_panel.py"


def sources_sha256() -> dict[str, str]:
    """{repository path: sha256 (hex) of its bytes} of ``PANEL_SOURCES``."""
    return {p: hashlib.sha256((ROOT / p).read_bytes()).hexdigest() for p in PANEL_SOURCES}


def model_fingerprint(name: str):
    """What flexsat's model computes for a panel case, as one float64 array: the start state, and
    the vector field and the observables (angles, tip deflections) at a fixed perturbation of it
    (booms deflected, rates changed). No integration: a few seconds a case, uncompiled, most of
    it the coefficients' quadrature."""
    import jax.numpy as jnp
    import numpy as np

    from flexsat._numerics._problem import _problem
    from flexsat._physics._dynamics import vector_field
    from flexsat._physics._observables import state_observables

    cfg = case_config(name)
    settings = cfg.settings.replace(solver="dopri8")  # no linear part: not what is compared
    params, y0, _, _ = _problem(
        cfg.satellite, cfg.orbit, cfg.initial, settings, cfg.torque_law, cfg.loads
    )
    perturbed = y0 + 1e-3 * jnp.sin(jnp.arange(1.0, y0.size + 1.0))
    obs = state_observables(params.coeffs, perturbed, cfg.orientation)
    parts = [y0, vector_field(1000.0, perturbed, params)]
    parts += [jnp.ravel(obs[k]) for k in ("pitch", "yaw", "roll", "tip_deflection")]
    return np.concatenate([np.atleast_1d(np.asarray(x, dtype=np.float64)) for x in parts])
