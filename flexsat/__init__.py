"""flexsat: differentiable simulation of gravity-gradient satellites with flexible booms.

The model is T.V. Kharitonova's (PMM 30(3), 1966): a rigid hub with two elastic booms and tip
masses, attitude fully coupled with boom bending, (4n+3) degrees of freedom. See the README and
the module docstrings for frames, units and equations.

The public names are imported on first use (PEP 562): ``import flexsat`` and the command line's
``--help`` do not import JAX. The first name used also imports ``flexsat.io``, which registers
the results layout of ``Trajectory.to_xarray``.
"""

from __future__ import annotations

import importlib

from ._version import __version__ as __version__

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
