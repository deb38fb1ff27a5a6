"""flexsat: differentiable simulation of gravity-gradient satellites with flexible booms.

The model is T.V. Kharitonova's (PMM 30(3), 1966): a rigid hub with two elastic booms and tip
masses, attitude fully coupled with boom bending, (4n+3) degrees of freedom. See the README and
the module docstrings for frames, units and equations.
"""

from importlib.metadata import PackageNotFoundError, version as _version

from ._attitude import (
    ORIENTATIONS as ORIENTATIONS,
    angles_from_dcm as angles_from_dcm,
    dcm_from_angles as dcm_from_angles,
    dcm_from_quat as dcm_from_quat,
)
from ._coefficients import (
    Coefficients as Coefficients,
    ModalIntegrals as ModalIntegrals,
    cantilever_frequencies as cantilever_frequencies,
    coefficients as coefficients,
    damping_ratio as damping_ratio,
    modal_integrals as modal_integrals,
)
from ._dynamics import (
    NoTorque as NoTorque,
    Params as Params,
    State as State,
    energies as energies,
    forces as forces,
    inertia_tensor as inertia_tensor,
    jacobi_integral as jacobi_integral,
    mass_matrix as mass_matrix,
    solve_accelerations as solve_accelerations,
    split_state as split_state,
    tip_positions as tip_positions,
    vector_field as vector_field,
)
from ._linear import (
    Equilibrium as Equilibrium,
    Modes as Modes,
    equilibrium as equilibrium,
    modes as modes,
    state_matrix as state_matrix,
)
from ._modes import (
    MODE_SHAPES as MODE_SHAPES,
    beam_roots as beam_roots,
    frequency_function as frequency_function,
    mode_functions as mode_functions,
)
from ._orbit import EARTH_MU as EARTH_MU, EARTH_RADIUS as EARTH_RADIUS, Orbit as Orbit
from ._satellite import Booms as Booms, Hub as Hub, Satellite as Satellite, boom_geometry as boom_geometry
from ._simulate import (
    SOLVERS as SOLVERS,
    InitialConditions as InitialConditions,
    IntegrationError as IntegrationError,
    Trajectory as Trajectory,
    initial_state as initial_state,
    quat_from_angles as quat_from_angles,
    simulate as simulate,
    solve as solve,
)

try:
    __version__ = _version("flexsat")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"
