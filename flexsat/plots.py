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
from ._interface._plots import __all__ as __all__
