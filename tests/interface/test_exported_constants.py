"""The exported name tuples (``SOLVERS``, ``ORIENTATIONS``, ``MODE_SHAPES``, ``OBJECTIVES``,
``DESIGN_VARIABLES``, ``OBSERVABLES``, ``SENSITIVITY_OUTPUTS``, ``PARAMETER_NAMES``,
``PHYSICAL_PARAMETERS``) are exactly what the validators accept: each value in a tuple is
accepted, and a value not in it is refused with the one line that lists the tuple."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest
import xarray as xr

import flexsat as fs
from flexsat._interface._messages import error_line
from flexsat._numerics._parameters import parse_parameters
from flexsat._studies._design import check_design_names
from flexsat._studies._sensitivity import parse_outputs
from flexsat.config import parse_config


def _refused(check, value) -> str:
    """The one-line error ``flexsat`` prints for `check(value)`."""
    with pytest.raises(ValueError) as info:
        check(value)
    line = error_line(info.value)
    assert "\n" not in line and line.startswith("flexsat: error: "), line
    return line


def _config(toml: str):
    return parse_config(tomllib.loads(toml))


# (name, the config's TOML of one value, the table's key as the message spells it)
CONFIG_KEYS = [
    ("SOLVERS", '[simulation]\nsolver = "{}"', "simulation.solver"),
    ("ORIENTATIONS", '[attitude]\norientation = "{}"', "attitude.orientation"),
    ("MODE_SHAPES", '[booms]\nmode_shape = "{}"', "booms.mode_shape"),
    ("OBJECTIVES", '[design]\nobjective = "{}"', "design.objective"),
    ("DESIGN_VARIABLES", '[design]\nvariables = ["{}"]', "design.variables"),
]


@pytest.mark.parametrize("name, toml, key", CONFIG_KEYS, ids=[c[0] for c in CONFIG_KEYS])
def test_a_configuration_takes_every_exported_name_and_refuses_others(name, toml, key):
    values = tuple(getattr(fs, name))
    assert values and len(set(values)) == len(values)
    for value in values:
        _config(toml.format(value))  # accepted
    line = _refused(_config, toml.format("no_such_name"))
    assert key in line and "'no_such_name'" in line, line
    # The message lists the allowed values: the exported tuple, in its order.
    assert ", ".join(values) in line, line


def test_the_models_take_every_solver_orientation_and_mode_shape():
    for solver in fs.SOLVERS:
        assert fs.SolverSettings(solver=solver).solver == solver
    assert "simulation.solver" in _refused(lambda s: fs.SolverSettings(solver=s), "euler")
    for orientation in fs.ORIENTATIONS:
        assert fs.InitialConditions(orientation=orientation).orientation == orientation
    line = _refused(lambda o: fs.InitialConditions(orientation=o), "sideways")
    assert ", ".join(fs.ORIENTATIONS) in line
    hub = fs.Hub(100.0, [10.0, 12.0, 8.0])
    for shape in fs.MODE_SHAPES:
        booms = fs.Booms(length=15.0, mass=0.3, tip_mass=5.0, bending_stiffness=5.0,
                         mode_shape=shape)  # fmt: skip
        assert fs.Satellite(hub, booms).booms.mode_shape == shape
    line = _refused(lambda m: fs.Booms(15.0, 0.3, 5.0, 5.0, mode_shape=m), "free_free")
    assert ", ".join(fs.MODE_SHAPES) in line


def test_design_names():
    for objective in fs.OBJECTIVES:
        assert check_design_names(objective, list(fs.DESIGN_VARIABLES)) == list(
            fs.DESIGN_VARIABLES
        )
    assert ", ".join(fs.OBJECTIVES) in _refused(lambda o: check_design_names(o, []), "mass")
    line = _refused(lambda v: check_design_names("rms_pointing", [v]), "hub_mass")
    assert ", ".join(fs.DESIGN_VARIABLES) in line


def test_sensitivity_outputs():
    assert parse_outputs(",".join(fs.SENSITIVITY_OUTPUTS)) == tuple(fs.SENSITIVITY_OUTPUTS)
    for out in fs.SENSITIVITY_OUTPUTS:
        assert parse_outputs([out]) == (out,)
    line = _refused(parse_outputs, "mass")
    assert ", ".join(fs.SENSITIVITY_OUTPUTS) in line
    # The command line's default is every output.
    from flexsat._interface._cli._parser import _parser

    args = _parser().parse_args(["sensitivity"])
    assert parse_outputs(args.outputs) == tuple(fs.SENSITIVITY_OUTPUTS)


def test_observables_are_the_variables_a_fit_takes():
    n_coord, t = 4, np.arange(3.0)
    shapes = {"pitch": (), "yaw": (), "roll": (), "omega": (3,), "tip_deflection": (2, 3),
              "modal_q": (n_coord,), "modal_qdot": (n_coord,)}  # fmt: skip
    assert set(shapes) == set(fs.OBSERVABLES)
    ds = xr.Dataset(
        {k: (("time", *(f"{k}_{i}" for i in range(len(s)))), np.ones((3, *s)))
         for k, s in shapes.items()},  # fmt: skip
        coords={"time": t},
    )
    for name in fs.OBSERVABLES:
        obs = fs.observations_from_dataset(ds, [name], n_coordinates=n_coord)
        assert obs.variables == [name]
    line = _refused(lambda v: fs.observations_from_dataset(ds, [v], n_coordinates=n_coord), "jacobi")
    assert ", ".join(fs.OBSERVABLES) in line


def test_parameter_names_are_the_parameters_every_study_takes():
    cfg = _config("[booms]\nmodes = 1\nroot_stiffness = [1.0, 1.0]\n")
    model = (cfg.satellite, cfg.orbit, cfg.initial)
    for name in fs.PARAMETER_NAMES:
        assert parse_parameters(name, model)
    assert set(fs.PHYSICAL_PARAMETERS) <= set(fs.PARAMETER_NAMES)
    assert len(parse_parameters(list(fs.PHYSICAL_PARAMETERS), model)) == len(
        fs.PHYSICAL_PARAMETERS
    )
    line = _refused(lambda p: parse_parameters(p, model), "colour")
    assert ", ".join(fs.PARAMETER_NAMES) in line
