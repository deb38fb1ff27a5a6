"""Every figure flexsat draws (public). The implementation is ``flexsat._interface._plots``."""

from __future__ import annotations

from ._interface._plots import common_time_grid as common_time_grid
from ._interface._plots import design_convergence_figure as design_convergence_figure
from ._interface._plots import fit_figure as fit_figure
from ._interface._plots import runs_figure as runs_figure
from ._interface._plots import trajectory_figure as trajectory_figure
from ._interface._plots import plot_design_convergence as plot_design_convergence
from ._interface._plots import plot_fit as plot_fit
from ._interface._plots import plot_librations as plot_librations
from ._interface._plots import plot_modes as plot_modes
from ._interface._plots import plot_monte_carlo as plot_monte_carlo
from ._interface._plots import plot_runs as plot_runs
from ._interface._plots import plot_sensitivity as plot_sensitivity
from ._interface._plots import plot_stability as plot_stability
from ._interface._plots import plot_trajectory as plot_trajectory

__all__ = [
    "common_time_grid",
    "design_convergence_figure",
    "fit_figure",
    "runs_figure",
    "trajectory_figure",
    "plot_design_convergence",
    "plot_fit",
    "plot_librations",
    "plot_modes",
    "plot_monte_carlo",
    "plot_runs",
    "plot_sensitivity",
    "plot_stability",
    "plot_trajectory",
]
