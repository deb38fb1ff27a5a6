"""The command line's arguments: the parser of ``flexsat`` and of its subcommands, the global
flags, and the progress policy (whether a command shows progress on stderr)."""

from __future__ import annotations

import argparse
import os

from ..._numerics._progress import stderr_is_terminal  # no JAX: sys and time only
from ._exit_status import EPILOG


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="flexsat",
        description="Gravity-gradient satellite with two flexible booms (Kharitonova 1966).",
        epilog=EPILOG,
    )
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    _add_global_flags(parser)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("simulate", help="integrate the motion and write results (.nc) and a plot")
    p.add_argument("config", nargs="?", help="TOML configuration (default: the built-in one)")
    p.add_argument("--out", default="flexsat_results.nc", help="results file (netCDF-4)")
    p.add_argument("--plot", default="flexsat_results.png", help="figure file (PNG)")
    p.add_argument("--no-plot", action="store_true", help="do not write the figure")
    _add_progress_flag(p)

    p = sub.add_parser("modes", help="equilibrium, natural frequencies, damping and stability")
    p.add_argument("config", nargs="?", help="TOML configuration (default: the built-in one)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", default=None, help="also write a bar chart of the modes (PNG)")

    p = sub.add_parser(
        "linearize", help="export the linear model (M, D, K, A, B, C, modes) for control design"
    )
    p.add_argument("config", nargs="?", help="TOML configuration (default: the built-in one)")
    p.add_argument(
        "--out", default="flexsat_linear.npz", help="model file: .npz, .mat (scipy) or .json"
    )
    p.add_argument("--grid", type=int, default=21, help="points of s/L for the mode shapes (>= 2)")

    p = sub.add_parser("plot", help="plot a results file, or compare several")
    p.add_argument(
        "results",
        nargs="+",
        help="results files written by `flexsat simulate` (two or more: "
        "overlaid, with their differences from the first)",
    )
    p.add_argument(
        "--out",
        default=None,
        help="figure file (default: the first results name, .png; for several, NAME_compare.png)",
    )
    p.add_argument(
        "--interpolate",
        action="store_true",
        help="compare runs saved at different times on the first run's times (linear)",
    )

    p = sub.add_parser("fit", help="estimate parameters from a results-format data file")
    p.add_argument("config", help="TOML configuration: the model and the initial guess")
    p.add_argument("data", help="observations in the results format of `flexsat simulate` (.nc)")
    p.add_argument(
        "--params", required=True, help="comma-separated parameters, e.g. log_decrement,tip_mass"
    )
    p.add_argument("--variables", default=None, help="observed variables to use (default: all)")
    p.add_argument("--optimizer", default="lbfgs", choices=["lbfgs", "adam"])
    p.add_argument("--learning-rate", type=float, default=0.05, help="Adam step (log space)")
    p.add_argument("--max-steps", type=int, default=100, help="iterations per stage")
    p.add_argument(
        "--stages", default="1", help="staged time window: increasing fractions, e.g. 0.1,0.3,1"
    )
    p.add_argument("--sigma", type=float, default=None, help="noise level of all variables")
    p.add_argument("--out", default="flexsat_fit.json", help="results (JSON)")
    p.add_argument("--plot", default="flexsat_fit.png", help="before/after figure (PNG)")
    p.add_argument("--no-plot", action="store_true", help="do not write the figure")

    p = sub.add_parser("design", help="gradient-based boom sizing ([design] table of the config)")
    p.add_argument("config", help="TOML configuration with a [design] table")
    p.add_argument("--out", default="flexsat_design.json", help="results (JSON)")
    p.add_argument("--plot", default="flexsat_design.png", help="convergence figure (PNG)")
    p.add_argument(
        "--libration-plot",
        default="flexsat_design_libration.png",
        help="before/after libration figure (PNG)",
    )
    p.add_argument("--no-plot", action="store_true", help="do not write the figures")

    p = sub.add_parser("sensitivity", help="ranked sensitivities of outputs to all parameters")
    p.add_argument("config", nargs="?", help="TOML configuration (default: the built-in one)")
    p.add_argument(
        "--outputs",
        default="frequencies,tip_deflection,rms_pointing",
        help="comma-separated outputs: frequencies, tip_deflection, rms_pointing",
    )
    p.add_argument(
        "--rank",
        default=None,
        help="output to rank by: frequency[k] (k from 1, as the modes table), "
        "tip_deflection[x1], rms_pointing (default: the first bending frequency)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", default="flexsat_sensitivity.png", help="bar chart (PNG)")
    p.add_argument("--no-plot", action="store_true", help="do not write the figure")

    p = sub.add_parser("config", help="print a configuration")
    p.add_argument("config", nargs="?", help="TOML configuration to check and print in full")
    p.add_argument("--default", action="store_true", help="print the built-in default (commented)")
    _add_montecarlo_parsers(sub)
    _add_stability_parser(sub)
    return parser


def _add_global_flags(parser) -> None:
    parser.add_argument(
        "--quiet",
        action="store_true",
        help="no progress on stderr (errors and warnings still print)",
    )
    parser.add_argument(
        "--verbose",
        action="store_true",
        help="also print the solver's statistics (steps, accepted, rejected, result) and the "
        "compilation cache's hits",
    )
    parser.add_argument(
        "--no-cache",
        action="store_true",
        help="do not use the persistent compilation cache (also FLEXSAT_CACHE=0; its folder: "
        "FLEXSAT_CACHE_DIR, default ~/.cache/flexsat)",
    )


def _add_progress_flag(p) -> None:
    p.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="show a progress bar (default: when stderr is a terminal)",
    )


def _add_stability_parser(sub) -> None:
    p = sub.add_parser("stability", help="stability map over a grid of two parameters")
    p.add_argument("config", nargs="?", help="TOML configuration (default: the built-in one)")
    p.add_argument(
        "--grid",
        action="append",
        required=True,
        help="NAME=lo:hi:n (or NAME=lo:hi:n:log), twice; NAME: k1, k3, a model parameter "
        "(bending_stiffness, hub_inertia[0], ...) or control.rate_gain, control.wheel_momentum",
    )
    p.add_argument("--out", default="flexsat_stability.nc", help="grid file (.nc, or .json)")
    p.add_argument("--plot", default="flexsat_stability.png", help="map figure (PNG)")
    p.add_argument("--no-plot", action="store_true", help="do not write the figure")
    p.add_argument("--tol", type=float, default=1e-6, help="stable: max Re(lambda) <= tol * n")


def _add_montecarlo_parsers(sub) -> None:
    p = sub.add_parser(
        "montecarlo", help="run (or resume) a Monte Carlo dispersion study into a Zarr store"
    )
    p.add_argument("config", help="TOML configuration with a [montecarlo] table")
    p.add_argument("--out", required=True, help="results store (a Zarr directory)")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address (tcp://HOST:8786)")
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="run on a local pool of this many worker processes (default: in this process)",
    )
    p.add_argument("--samples", type=int, default=None, help="override montecarlo.samples")
    p.add_argument("--chunk-size", type=int, default=None, help="override montecarlo.chunk_size")
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="discard an existing store first (also one damaged beyond repair; never one that "
        "another process is writing)",
    )
    _add_progress_flag(p)

    p = sub.add_parser("report", help="percentiles, capture probability and plots of a store")
    p.add_argument("store", help="store written by `flexsat montecarlo`")
    p.add_argument("--plot", default=None, help="figure file (default: STORE.png beside it)")
    p.add_argument("--no-plot", action="store_true", help="do not write the figure")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _progress(args, flag=None) -> bool:
    """Progress on stderr: a command's own --progress/--no-progress, else when stderr is a
    terminal (or FLEXSAT_PROGRESS=1, for tests and logs), never with --quiet."""
    if flag is not None:
        return bool(flag) and not args.quiet
    forced = os.environ.get("FLEXSAT_PROGRESS", "").strip().lower()
    if forced in ("0", "1"):
        return forced == "1" and not args.quiet
    return stderr_is_terminal() and not args.quiet
