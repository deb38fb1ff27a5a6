"""flexsat: differentiable simulation of gravity-gradient satellites with flexible booms.

The model is T.V. Kharitonova's (PMM 30(3), 1966): a rigid hub with two elastic booms and tip
masses, attitude fully coupled with boom bending, (4n+3) degrees of freedom. See the README and
the module docstrings for frames, units and equations.
"""

from . import io as io  # registers the results layout of Trajectory.to_xarray
from ._montecarlo import draw_samples as draw_samples
from ._montecarlo import monte_carlo as monte_carlo
from ._montecarlo import open_monte_carlo as open_monte_carlo
from ._numerics._linear import Equilibrium as Equilibrium
from ._numerics._linear import Modes as Modes
from ._numerics._linear import equilibrium as equilibrium
from ._numerics._linear import linearize as linearize
from ._numerics._linear import modes as modes
from ._numerics._linear import state_matrix as state_matrix
from ._numerics._parameters import PARAMETER_NAMES as PARAMETER_NAMES
from ._numerics._parameters import PHYSICAL_PARAMETERS as PHYSICAL_PARAMETERS
from ._numerics._settings import SOLVERS as SOLVERS
from ._numerics._settings import SolverSettings as SolverSettings
from ._numerics._simulate import IntegrationError as IntegrationError
from ._numerics._simulate import Trajectory as Trajectory
from ._numerics._simulate import simulate as simulate
from ._numerics._simulate import solve as solve
from ._physics._aero import AeroLoad as AeroLoad
from ._physics._aero import ExponentialAtmosphere as ExponentialAtmosphere
from ._physics._aero import TabulatedAtmosphere as TabulatedAtmosphere
from ._physics._aero import aero_forces as aero_forces
from ._physics._aero import aero_load as aero_load
from ._physics._attitude import ORIENTATIONS as ORIENTATIONS
from ._physics._attitude import angles_from_dcm as angles_from_dcm
from ._physics._attitude import dcm_from_angles as dcm_from_angles
from ._physics._attitude import dcm_from_quat as dcm_from_quat
from ._physics._checks import PrecisionError as PrecisionError
from ._physics._coefficients import Coefficients as Coefficients
from ._physics._coefficients import ModalIntegrals as ModalIntegrals
from ._physics._coefficients import cantilever_frequencies as cantilever_frequencies
from ._physics._coefficients import coefficients as coefficients
from ._physics._coefficients import damping_ratio as damping_ratio
from ._physics._coefficients import modal_integrals as modal_integrals
from ._physics._control import BiasWheel as BiasWheel
from ._physics._control import MagneticDamper as MagneticDamper
from ._physics._control import RateDamping as RateDamping
from ._physics._control import TiltedDipole as TiltedDipole
from ._physics._control import rate_damping as rate_damping
from ._physics._dynamics import Load as Load
from ._physics._dynamics import NoTorque as NoTorque
from ._physics._dynamics import Params as Params
from ._physics._dynamics import State as State
from ._physics._dynamics import energies as energies
from ._physics._dynamics import forces as forces
from ._physics._dynamics import inertia_tensor as inertia_tensor
from ._physics._dynamics import jacobi_integral as jacobi_integral
from ._physics._dynamics import mass_matrix as mass_matrix
from ._physics._dynamics import solve_accelerations as solve_accelerations
from ._physics._dynamics import split_state as split_state
from ._physics._dynamics import tip_positions as tip_positions
from ._physics._dynamics import vector_field as vector_field
from ._physics._initial import InitialConditions as InitialConditions
from ._physics._initial import initial_state as initial_state
from ._physics._initial import quat_from_angles as quat_from_angles
from ._physics._modes import MODE_SHAPES as MODE_SHAPES
from ._physics._modes import beam_roots as beam_roots
from ._physics._modes import frequency_function as frequency_function
from ._physics._modes import mode_functions as mode_functions
from ._physics._observables import OBSERVABLES as OBSERVABLES
from ._physics._observables import observables as observables
from ._physics._orbit import EARTH_MU as EARTH_MU
from ._physics._orbit import EARTH_RADIUS as EARTH_RADIUS
from ._physics._orbit import Orbit as Orbit
from ._physics._satellite import Booms as Booms
from ._physics._satellite import Hub as Hub
from ._physics._satellite import Satellite as Satellite
from ._physics._satellite import boom_geometry as boom_geometry
from ._physics._sun import annual_sun_direction as annual_sun_direction
from ._physics._sun import illumination as illumination
from ._physics._thermal import ThermalBending as ThermalBending
from ._physics._thermal import thermal_bending as thermal_bending
from ._studies._design import DESIGN_VARIABLES as DESIGN_VARIABLES
from ._studies._design import OBJECTIVES as OBJECTIVES
from ._studies._design import DesignProblem as DesignProblem
from ._studies._design import DesignResult as DesignResult
from ._studies._design import design as design
from ._studies._design import design_problem as design_problem
from ._studies._design import evaluate as evaluate_design  # noqa: F401 (public re-export)
from ._studies._fit import FitResult as FitResult
from ._studies._fit import Observations as Observations
from ._studies._fit import fit as fit
from ._studies._fit import misfit as misfit
from ._studies._fit import observations as observations
from ._studies._fit import observations_from_dataset as observations_from_dataset
from ._studies._montecarlo import RESULT_CODES as RESULT_CODES
from ._studies._report import monte_carlo_report as monte_carlo_report
from ._studies._report import summarize_monte_carlo as summarize_monte_carlo
from ._studies._sampling import Dispersion as Dispersion
from ._studies._sampling import MonteCarloSettings as MonteCarloSettings
from ._studies._sensitivity import OUTPUTS as SENSITIVITY_OUTPUTS  # noqa: F401 (public re-export)
from ._studies._sensitivity import Sensitivity as Sensitivity
from ._studies._sensitivity import natural_frequencies as natural_frequencies
from ._studies._sensitivity import rms_pointing as rms_pointing
from ._studies._sensitivity import sensitivity as sensitivity
from ._studies._stability import StabilityMap as StabilityMap
from ._studies._stability import stability_map as stability_map
from ._version import __version__ as __version__
from .plots import plot_monte_carlo as plot_monte_carlo
from .plots import plot_stability as plot_stability
