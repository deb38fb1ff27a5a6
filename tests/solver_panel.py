"""The accuracy panel of the integrators: one-orbit runs that any solver must reproduce against a
tight reference (Dopri8 at rtol 1e-11), cached in ``tests/data/solver_panel.npz`` by
``python tests/data/make_solver_panel.py`` (not part of the test suite: a few minutes).

Each case is a configuration (TOML text over the built-in defaults) that stresses one thing the
integrator must get right: more modes (a stiffer top bending frequency), stiff or soft booms, an
eccentric orbit, an excited boom, large librations, a tumbling start, no structural damping, and
the environment and control options.
"""

from __future__ import annotations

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
