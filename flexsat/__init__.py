"""flexsat: differentiable simulation of gravity-gradient satellites with flexible booms.

The model is T.V. Kharitonova's (PMM 30(3), 1966): a rigid hub with two elastic booms and tip
masses, attitude fully coupled with boom bending, (4n+3) degrees of freedom. See the README and
the module docstrings for frames, units and equations.
"""

from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as _version

from ._aero import AeroLoad as AeroLoad
from ._aero import ExponentialAtmosphere as ExponentialAtmosphere
from ._aero import TabulatedAtmosphere as TabulatedAtmosphere
from ._aero import aero_forces as aero_forces
from ._aero import aero_load as aero_load
from ._attitude import ORIENTATIONS as ORIENTATIONS
from ._attitude import angles_from_dcm as angles_from_dcm
from ._attitude import dcm_from_angles as dcm_from_angles
from ._attitude import dcm_from_quat as dcm_from_quat
from ._coefficients import Coefficients as Coefficients
from ._coefficients import ModalIntegrals as ModalIntegrals
from ._coefficients import cantilever_frequencies as cantilever_frequencies
from ._coefficients import coefficients as coefficients
from ._coefficients import damping_ratio as damping_ratio
from ._coefficients import modal_integrals as modal_integrals
from ._control import BiasWheel as BiasWheel
from ._control import MagneticDamper as MagneticDamper
from ._control import RateDamping as RateDamping
from ._control import TiltedDipole as TiltedDipole
from ._control import rate_damping as rate_damping
from ._design import DESIGN_VARIABLES as DESIGN_VARIABLES
from ._design import OBJECTIVES as OBJECTIVES
from ._design import DesignProblem as DesignProblem
from ._design import DesignResult as DesignResult
from ._design import design as design
from ._design import design_problem as design_problem
from ._design import evaluate as evaluate_design  # noqa: F401 (public re-export)
from ._dynamics import Load as Load
from ._dynamics import NoTorque as NoTorque
from ._dynamics import Params as Params
from ._dynamics import State as State
from ._dynamics import energies as energies
from ._dynamics import forces as forces
from ._dynamics import inertia_tensor as inertia_tensor
from ._dynamics import jacobi_integral as jacobi_integral
from ._dynamics import mass_matrix as mass_matrix
from ._dynamics import solve_accelerations as solve_accelerations
from ._dynamics import split_state as split_state
from ._dynamics import tip_positions as tip_positions
from ._dynamics import vector_field as vector_field
from ._fit import FitResult as FitResult
from ._fit import Observations as Observations
from ._fit import fit as fit
from ._fit import misfit as misfit
from ._fit import observations as observations
from ._fit import observations_from_dataset as observations_from_dataset
from ._linear import Equilibrium as Equilibrium
from ._linear import Modes as Modes
from ._linear import equilibrium as equilibrium
from ._linear import linearize as linearize
from ._linear import modes as modes
from ._linear import state_matrix as state_matrix
from ._modes import MODE_SHAPES as MODE_SHAPES
from ._modes import beam_roots as beam_roots
from ._modes import frequency_function as frequency_function
from ._modes import mode_functions as mode_functions
from ._montecarlo import RESULT_CODES as RESULT_CODES
from ._montecarlo import draw_samples as draw_samples
from ._montecarlo import monte_carlo as monte_carlo
from ._montecarlo import open_monte_carlo as open_monte_carlo
from ._observables import OBSERVABLES as OBSERVABLES
from ._observables import observables as observables
from ._orbit import EARTH_MU as EARTH_MU
from ._orbit import EARTH_RADIUS as EARTH_RADIUS
from ._orbit import Orbit as Orbit
from ._parameters import PARAMETER_NAMES as PARAMETER_NAMES
from ._parameters import PHYSICAL_PARAMETERS as PHYSICAL_PARAMETERS
from ._report import monte_carlo_report as monte_carlo_report
from ._report import plot_monte_carlo as plot_monte_carlo
from ._report import summarize_monte_carlo as summarize_monte_carlo
from ._sampling import Dispersion as Dispersion
from ._sampling import MonteCarloSettings as MonteCarloSettings
from ._satellite import Booms as Booms
from ._satellite import Hub as Hub
from ._satellite import Satellite as Satellite
from ._satellite import boom_geometry as boom_geometry
from ._sensitivity import OUTPUTS as SENSITIVITY_OUTPUTS  # noqa: F401 (public re-export)
from ._sensitivity import Sensitivity as Sensitivity
from ._sensitivity import natural_frequencies as natural_frequencies
from ._sensitivity import rms_pointing as rms_pointing
from ._sensitivity import sensitivity as sensitivity
from ._simulate import SOLVERS as SOLVERS
from ._simulate import InitialConditions as InitialConditions
from ._simulate import IntegrationError as IntegrationError
from ._simulate import Trajectory as Trajectory
from ._simulate import initial_state as initial_state
from ._simulate import quat_from_angles as quat_from_angles
from ._simulate import simulate as simulate
from ._simulate import solve as solve
from ._stability import StabilityMap as StabilityMap
from ._stability import plot_stability as plot_stability
from ._stability import stability_map as stability_map
from ._sun import annual_sun_direction as annual_sun_direction
from ._sun import illumination as illumination
from ._thermal import ThermalBending as ThermalBending
from ._thermal import thermal_bending as thermal_bending

try:
    __version__ = _version("flexsat")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"
