"""flexsat: differentiable simulation of gravity-gradient satellites with flexible booms.

The model is T.V. Kharitonova's (PMM 30(3), 1966): a rigid hub with two elastic booms and tip
masses, attitude fully coupled with boom bending, (4n+3) degrees of freedom. See the README and
the module docstrings for frames, units and equations.

The public names are imported on first use (PEP 562): ``import flexsat`` and the command line's
``--help`` do not import JAX. The first name used also imports ``flexsat.io``, which registers
the result types' file and xarray layouts (``Trajectory.to_xarray``, ``LinearModel.save``). The
``TYPE_CHECKING`` block names the same objects for type checkers and IDEs (a test keeps it equal
to ``_PUBLIC``).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from ._version import __version__ as __version__

if TYPE_CHECKING:  # what the lazy names below are, for type checkers and IDEs
    from ._interface._montecarlo import draw_samples as draw_samples
    from ._interface._montecarlo import monte_carlo as monte_carlo
    from ._interface._montecarlo import open_monte_carlo as open_monte_carlo
    from ._interface._plots import plot_monte_carlo as plot_monte_carlo
    from ._interface._plots import plot_stability as plot_stability
    from ._numerics._linear import Equilibrium as Equilibrium
    from ._numerics._linear import Modes as Modes
    from ._numerics._linear import equilibrium as equilibrium
    from ._numerics._linear import linearize as linearize
    from ._numerics._linear import modes as modes
    from ._numerics._linear import state_matrix as state_matrix
    from ._numerics._linear_model import LinearModel as LinearModel
    from ._numerics._linear_model import linear_model as linear_model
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
    from ._physics._dynamics import AbstractLoad as AbstractLoad
    from ._physics._dynamics import AbstractTorqueLaw as AbstractTorqueLaw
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
    from ._studies._design import DesignProblem as DesignProblem
    from ._studies._design import DesignResult as DesignResult
    from ._studies._design import OBJECTIVES as OBJECTIVES
    from ._studies._design import design as design
    from ._studies._design import design_problem as design_problem
    from ._studies._design import evaluate as evaluate_design
    from ._studies._fit import FitResult as FitResult
    from ._studies._fit import Observations as Observations
    from ._studies._fit import fit as fit
    from ._studies._fit import misfit as misfit
    from ._studies._fit import observations as observations
    from ._studies._fit import observations_from_dataset as observations_from_dataset
    from ._studies._montecarlo_kernel import RESULT_CODES as RESULT_CODES
    from ._studies._report import monte_carlo_report as monte_carlo_report
    from ._studies._report import summarize_monte_carlo as summarize_monte_carlo
    from ._studies._sampling import Dispersion as Dispersion
    from ._studies._sampling import MonteCarloSettings as MonteCarloSettings
    from ._studies._sensitivity import OUTPUTS as SENSITIVITY_OUTPUTS
    from ._studies._sensitivity import Sensitivity as Sensitivity
    from ._studies._sensitivity import natural_frequencies as natural_frequencies
    from ._studies._sensitivity import rms_pointing as rms_pointing
    from ._studies._sensitivity import sensitivity as sensitivity
    from ._studies._stability import StabilityMap as StabilityMap
    from ._studies._stability import stability_map as stability_map
    from . import io as io

# public name -> (module, name in it; None: the module itself)
_PUBLIC: dict[str, tuple[str, str | None]] = {
    "io": (".io", None),
    "draw_samples": ("._interface._montecarlo", "draw_samples"),
    "monte_carlo": ("._interface._montecarlo", "monte_carlo"),
    "open_monte_carlo": ("._interface._montecarlo", "open_monte_carlo"),
    "Equilibrium": ("._numerics._linear", "Equilibrium"),
    "Modes": ("._numerics._linear", "Modes"),
    "equilibrium": ("._numerics._linear", "equilibrium"),
    "linearize": ("._numerics._linear", "linearize"),
    "modes": ("._numerics._linear", "modes"),
    "state_matrix": ("._numerics._linear", "state_matrix"),
    "LinearModel": ("._numerics._linear_model", "LinearModel"),
    "linear_model": ("._numerics._linear_model", "linear_model"),
    "PARAMETER_NAMES": ("._numerics._parameters", "PARAMETER_NAMES"),
    "PHYSICAL_PARAMETERS": ("._numerics._parameters", "PHYSICAL_PARAMETERS"),
    "SOLVERS": ("._numerics._settings", "SOLVERS"),
    "SolverSettings": ("._numerics._settings", "SolverSettings"),
    "IntegrationError": ("._numerics._simulate", "IntegrationError"),
    "Trajectory": ("._numerics._simulate", "Trajectory"),
    "simulate": ("._numerics._simulate", "simulate"),
    "solve": ("._numerics._simulate", "solve"),
    "AeroLoad": ("._physics._aero", "AeroLoad"),
    "ExponentialAtmosphere": ("._physics._aero", "ExponentialAtmosphere"),
    "TabulatedAtmosphere": ("._physics._aero", "TabulatedAtmosphere"),
    "aero_forces": ("._physics._aero", "aero_forces"),
    "aero_load": ("._physics._aero", "aero_load"),
    "ORIENTATIONS": ("._physics._attitude", "ORIENTATIONS"),
    "angles_from_dcm": ("._physics._attitude", "angles_from_dcm"),
    "dcm_from_angles": ("._physics._attitude", "dcm_from_angles"),
    "dcm_from_quat": ("._physics._attitude", "dcm_from_quat"),
    "PrecisionError": ("._physics._checks", "PrecisionError"),
    "Coefficients": ("._physics._coefficients", "Coefficients"),
    "ModalIntegrals": ("._physics._coefficients", "ModalIntegrals"),
    "cantilever_frequencies": ("._physics._coefficients", "cantilever_frequencies"),
    "coefficients": ("._physics._coefficients", "coefficients"),
    "damping_ratio": ("._physics._coefficients", "damping_ratio"),
    "modal_integrals": ("._physics._coefficients", "modal_integrals"),
    "BiasWheel": ("._physics._control", "BiasWheel"),
    "MagneticDamper": ("._physics._control", "MagneticDamper"),
    "RateDamping": ("._physics._control", "RateDamping"),
    "TiltedDipole": ("._physics._control", "TiltedDipole"),
    "rate_damping": ("._physics._control", "rate_damping"),
    "AbstractLoad": ("._physics._dynamics", "AbstractLoad"),
    "AbstractTorqueLaw": ("._physics._dynamics", "AbstractTorqueLaw"),
    "Load": ("._physics._dynamics", "Load"),
    "NoTorque": ("._physics._dynamics", "NoTorque"),
    "Params": ("._physics._dynamics", "Params"),
    "State": ("._physics._dynamics", "State"),
    "energies": ("._physics._dynamics", "energies"),
    "forces": ("._physics._dynamics", "forces"),
    "inertia_tensor": ("._physics._dynamics", "inertia_tensor"),
    "jacobi_integral": ("._physics._dynamics", "jacobi_integral"),
    "mass_matrix": ("._physics._dynamics", "mass_matrix"),
    "solve_accelerations": ("._physics._dynamics", "solve_accelerations"),
    "split_state": ("._physics._dynamics", "split_state"),
    "tip_positions": ("._physics._dynamics", "tip_positions"),
    "vector_field": ("._physics._dynamics", "vector_field"),
    "InitialConditions": ("._physics._initial", "InitialConditions"),
    "initial_state": ("._physics._initial", "initial_state"),
    "quat_from_angles": ("._physics._initial", "quat_from_angles"),
    "MODE_SHAPES": ("._physics._modes", "MODE_SHAPES"),
    "beam_roots": ("._physics._modes", "beam_roots"),
    "frequency_function": ("._physics._modes", "frequency_function"),
    "mode_functions": ("._physics._modes", "mode_functions"),
    "OBSERVABLES": ("._physics._observables", "OBSERVABLES"),
    "observables": ("._physics._observables", "observables"),
    "EARTH_MU": ("._physics._orbit", "EARTH_MU"),
    "EARTH_RADIUS": ("._physics._orbit", "EARTH_RADIUS"),
    "Orbit": ("._physics._orbit", "Orbit"),
    "Booms": ("._physics._satellite", "Booms"),
    "Hub": ("._physics._satellite", "Hub"),
    "Satellite": ("._physics._satellite", "Satellite"),
    "boom_geometry": ("._physics._satellite", "boom_geometry"),
    "annual_sun_direction": ("._physics._sun", "annual_sun_direction"),
    "illumination": ("._physics._sun", "illumination"),
    "ThermalBending": ("._physics._thermal", "ThermalBending"),
    "thermal_bending": ("._physics._thermal", "thermal_bending"),
    "DESIGN_VARIABLES": ("._studies._design", "DESIGN_VARIABLES"),
    "OBJECTIVES": ("._studies._design", "OBJECTIVES"),
    "DesignProblem": ("._studies._design", "DesignProblem"),
    "DesignResult": ("._studies._design", "DesignResult"),
    "design": ("._studies._design", "design"),
    "design_problem": ("._studies._design", "design_problem"),
    "evaluate_design": ("._studies._design", "evaluate"),
    "FitResult": ("._studies._fit", "FitResult"),
    "Observations": ("._studies._fit", "Observations"),
    "fit": ("._studies._fit", "fit"),
    "misfit": ("._studies._fit", "misfit"),
    "observations": ("._studies._fit", "observations"),
    "observations_from_dataset": ("._studies._fit", "observations_from_dataset"),
    "RESULT_CODES": ("._studies._montecarlo_kernel", "RESULT_CODES"),
    "monte_carlo_report": ("._studies._report", "monte_carlo_report"),
    "summarize_monte_carlo": ("._studies._report", "summarize_monte_carlo"),
    "Dispersion": ("._studies._sampling", "Dispersion"),
    "MonteCarloSettings": ("._studies._sampling", "MonteCarloSettings"),
    "SENSITIVITY_OUTPUTS": ("._studies._sensitivity", "OUTPUTS"),
    "Sensitivity": ("._studies._sensitivity", "Sensitivity"),
    "natural_frequencies": ("._studies._sensitivity", "natural_frequencies"),
    "rms_pointing": ("._studies._sensitivity", "rms_pointing"),
    "sensitivity": ("._studies._sensitivity", "sensitivity"),
    "StabilityMap": ("._studies._stability", "StabilityMap"),
    "stability_map": ("._studies._stability", "stability_map"),
    "plot_monte_carlo": ("._interface._plots", "plot_monte_carlo"),
    "plot_stability": ("._interface._plots", "plot_stability"),
}


def __getattr__(name: str):
    try:
        module, attr = _PUBLIC[name]
    except KeyError:
        raise AttributeError(f"module 'flexsat' has no attribute {name!r}") from None
    importlib.import_module("._interface._io", __name__)  # registers Trajectory.to_xarray's layout
    value = importlib.import_module(module, __name__)
    if attr is not None:
        value = getattr(value, attr)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_PUBLIC])


__all__ = sorted(["__version__", *_PUBLIC])
