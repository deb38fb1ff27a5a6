"""The ``flexsat`` command line: simulate, modes, linearize, plot, config, montecarlo, report.

Every subcommand takes an optional TOML configuration (``flexsat.config``; none = the built-in
default satellite). The CLI enables 64-bit JAX (``jax_enable_x64``) before it builds any array:
the library itself never changes JAX's global configuration.

Exit status: 0 success; 1 a failed integration; 2 bad input or an unusable file (one line
``flexsat: error: ...`` on stderr); 130 interrupted by Ctrl-C (SIGINT), 143 by SIGTERM.

Outputs are checked before any work (their folders exist and are writable, none is a directory,
an input of the command or another output) and written atomically (``flexsat._interface._files``). A
command runs in a worker thread while the main thread waits for it, so that Ctrl-C or SIGTERM
stops it within a fraction of a second wherever it is (compiling, integrating, in LAPACK): the
main thread removes the temporaries being written, prints one line saying what was saved, and
ends the process. A Monte Carlo run stops the same way; its store keeps every finished chunk
and the same command resumes it.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
import time
import warnings
from pathlib import Path

from ._files import abandon, check_outputs
from ._interrupts import Terminated

EXIT_OK, EXIT_INTEGRATION, EXIT_USAGE = 0, 1, 2
EXIT_SIGINT, EXIT_SIGTERM = 130, 143

EPILOG = (
    "exit status: 0 success, 1 a failed integration, 2 bad input or an unusable file, "
    "130 interrupted (Ctrl-C), 143 terminated (SIGTERM)"
)

# The files this invocation has finished writing (for the message of an interruption).
_WRITTEN: list[str] = []


def _wrote(path) -> str:
    _WRITTEN.append(str(path))
    return str(path)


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
    p.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="show a progress bar (default: when stderr is a terminal)",
    )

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


def _progress(args, flag=None) -> bool:
    """Progress on stderr: a command's own --progress/--no-progress, else when stderr is a
    terminal (or FLEXSAT_PROGRESS=1, for tests and logs), never with --quiet."""
    if flag is not None:
        return bool(flag) and not args.quiet
    forced = os.environ.get("FLEXSAT_PROGRESS", "").strip().lower()
    if forced in ("0", "1"):
        return forced == "1" and not args.quiet
    return sys.stderr.isatty() and not args.quiet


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
        help="discard an existing store first (also one damaged beyond repair; never one that another process is writing)",
    )
    p.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="show a progress bar (default: when stderr is a terminal)",
    )

    p = sub.add_parser("report", help="percentiles, capture probability and plots of a store")
    p.add_argument("store", help="store written by `flexsat montecarlo`")
    p.add_argument("--plot", default=None, help="figure file (default: STORE.png beside it)")
    p.add_argument("--no-plot", action="store_true", help="do not write the figure")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _show_one_line(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"flexsat: warning: {str(message).splitlines()[0]}", file=sys.stderr)


def _warn_lines(caught) -> None:
    for w in caught:
        print(f"flexsat: warning: {str(w.message).splitlines()[0]}", file=sys.stderr)


def _simulate(args) -> int:
    import numpy as np

    from . import _config
    from . import _io as io
    from .._numerics._simulate import simulate

    cfg = _config.load_config(args.config)
    out = Path(args.out)
    check_outputs(
        {"--out": out, "--plot": None if args.no_plot else args.plot}, {"config": args.config}
    )
    progress = _progress(args, args.progress)
    start = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        traj = simulate(
            cfg.satellite, cfg.orbit, cfg.initial, progress=progress, **cfg.simulate_kwargs()
        )
    _warn_lines(caught)
    wall = time.perf_counter() - start
    ds = traj.to_xarray()
    io.save_results(ds, out)
    _wrote(out)
    duration = float(traj.time[-1])
    lines = [
        f"duration     {duration:.6g} s ({duration / float(cfg.orbit.period):.4g} orbits), "
        + f"{len(traj.time)} saves",
        f"steps        {traj.num_steps} ({cfg.solver}, rtol {cfg.rtol:g}, atol {cfg.atol:g})"
        + (f": {traj.stats}" if args.verbose and traj.stats else ""),
        f"max |pitch|  {np.degrees(np.abs(traj.pitch).max()):.4g} deg",
        f"max |tip deflection| {np.abs(traj.tip_deflection).max():.4g} m",
        f"wall time    {wall:.2f} s (compilation included)",
        f"results      {out}",
    ]
    if not args.no_plot:
        from ._plots import plot_trajectory

        lines.append(f"plot         {_wrote(plot_trajectory(ds, args.plot))}")
    print("\n".join(lines))
    return EXIT_OK


def _modes(args) -> int:
    import numpy as np

    from . import _config
    from .._numerics._linear import modes

    cfg = _config.load_config(args.config)
    check_outputs({"--plot": args.plot}, {"config": args.config})
    from .._physics._control import check_linearisable

    law = cfg.torque_law
    check_linearisable(law, "modes", "modes")
    _note_loads(cfg, "the modes are those")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = modes(cfg.satellite, cfg.orbit, cfg.orientation, torque_law=law)
    _warn_lines(caught)
    if law is not None:
        print("closed loop: the [control] law is included", file=sys.stderr)
    if args.plot:
        from ._plots import plot_modes

        _wrote(plot_modes(result, args.plot))
    if args.json:
        from ._io import dumps_json

        print(dumps_json("modes", result.as_dict()))
        return EXIT_OK
    n_rate = float(result.orbital_rate_rad_s)
    print(f"orbital rate n = {n_rate:.6g} rad/s (period {2 * np.pi / n_rate:.6g} s)")
    print(f"{'#':>3}  {'rad/s':>12}  {'/ n':>10}  {'zeta':>10}  label")
    for i, (f, z, lab) in enumerate(
        zip(result.frequencies_rad_s, result.damping_ratios, result.labels), start=1
    ):
        if result.is_real[i - 1]:  # a real root: a rate (1/s), not a frequency
            print(f"{i:>3}  {'-':>12}  {'-':>10}  {'-':>10}  {lab}: {result.describe(i - 1)}")
        else:
            print(f"{i:>3}  {f:12.6g}  {f / n_rate:10.5g}  {z:10.3g}  {lab}")
    tip = result.as_dict()["equilibrium_tip_deflection_m"]
    print(
        "equilibrium tip deflection of boom 1 (m, body axes): " + ", ".join(f"{x:.4g}" for x in tip)
    )
    print("equilibrium: " + ("stable" if result.stable else "UNSTABLE"))
    return EXIT_OK


def _note_loads(cfg, what: str) -> None:
    """The one line saying that a linearisation leaves out the configured environment loads."""
    if cfg.loads:
        print(
            "flexsat: note: the environment loads ("
            + ", ".join(type(x).__name__ for x in cfg.loads)
            + f") are forcing, not part of the linearisation; {what} without them",
            file=sys.stderr,
        )


def _linearize(args) -> int:
    import numpy as np

    from . import _config
    from .._numerics._linear_model import linear_model
    from ._io import linear_model_format, save_linear_model

    cfg = _config.load_config(args.config)
    check_outputs({"--out": args.out}, {"config": args.config})
    try:
        linear_model_format(args.out)
    except ImportError as err:  # .mat without scipy: a one-line usage error, before any work
        raise ValueError(str(err)) from None
    if args.grid < 2:
        raise ValueError(f"--grid = {args.grid}: must be an integer >= 2")
    _note_loads(cfg, "the model is the one")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model = linear_model(
            cfg.satellite,
            cfg.orbit,
            cfg.orientation,
            torque_law=cfg.torque_law,
            grid_points=args.grid,
            config_toml=cfg.to_toml(),
        )
    _warn_lines(caught)
    out = _wrote(save_linear_model(model, args.out))
    n_x, n_u, n_y = model.n_states, model.B.shape[1], model.C.shape[0]
    controls = ", ".join(model.u_names[3:])
    print(
        f"states       {n_x} (2 x {n_x // 2}: dtheta, q, their rates), "
        f"{len(model.q_names) - 3} modal coordinates\n"
        f"inputs       {n_u} (3 body torques" + (f"; {controls}" if controls else "") + ")\n"
        f"outputs      {n_y} (pitch, yaw, roll; 6 tip deflections)\n"
        + (
            "closed loop  the [control] law is included in A (A_open without it)\n"
            if np.any(model.F_control != 0) or controls
            else ""
        )
        + f"stability    {'stable' if model.stable else 'UNSTABLE'} "
        f"(max Re(lambda) = {model.max_real_part_rad_s:.3e} rad/s, "
        f"n = {model.orbital_rate_rad_s:.6g} rad/s)\n"
        f"model        {out} ({model.schema})"
    )
    return EXIT_OK


def _plot(args) -> int:
    from ._io import load_results, run_labels
    from ._plots import plot_runs, plot_trajectory

    first = Path(args.results[0])
    default = (
        first.with_suffix(".png")
        if len(args.results) == 1
        else (first.with_name(first.stem + "_compare.png"))
    )
    out = Path(args.out) if args.out else default
    names = (
        ["results file"]
        if len(args.results) == 1
        else [f"results file {i + 1}" for i in range(len(args.results))]
    )
    check_outputs({"--out": out}, dict(zip(names, args.results)))
    if len(args.results) == 1:
        print(_wrote(plot_trajectory(load_results(first), out)))
        return EXIT_OK
    runs = {lab: load_results(r) for lab, r in zip(run_labels(args.results), args.results)}
    print(_wrote(plot_runs(runs, out, interpolate=args.interpolate)))
    return EXIT_OK


def _config_cmd(args) -> int:
    if args.default or args.config is None:
        from ._default_toml import DEFAULT_TOML  # no JAX: the text alone

        print(DEFAULT_TOML, end="")
        return EXIT_OK
    from . import _config

    print(_config.load_config(args.config).to_toml(), end="")
    return EXIT_OK


def _montecarlo(args) -> int:
    import dataclasses
    import tomllib

    from . import _config
    from ._montecarlo import monte_carlo

    cfg = _config.load_config(args.config)
    store = Path(args.out)
    if store.exists() and not store.is_dir():
        raise ValueError(f"--out {store}: is a file, not a results store (a Zarr directory)")
    # The store is a folder: check that the folder it goes in exists and takes new files.
    check_outputs({"--out": store.parent / f".{store.name}.probe"})
    if cfg.montecarlo is None:
        raise ValueError(f"{args.config}: a Monte Carlo run needs a [montecarlo] table")
    if args.workers is not None and args.scheduler is not None:
        raise ValueError("give --workers or --scheduler, not both")
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers = {args.workers}: must be an integer >= 1")
    overrides = {"samples": args.samples, "chunk_size": args.chunk_size}
    overrides = {k: v for k, v in overrides.items() if v is not None}
    if overrides:
        raw = tomllib.loads(cfg.to_toml())
        raw["montecarlo"] = dataclasses.replace(cfg.montecarlo, **overrides).to_table()
        cfg = _config.parse_config(raw)
    progress = _progress(args, args.progress)
    start = time.perf_counter()
    with warnings.catch_warnings():
        # The runner's warnings (chunks repaired, a faster solver) as one line each, at once.
        warnings.simplefilter("always")
        warnings.showwarning = _show_one_line
        ds = monte_carlo(
            cfg,
            args.out,
            scheduler=args.scheduler,
            workers=args.workers,
            progress=progress,
            overwrite=args.overwrite,
        )
    wall = time.perf_counter() - start
    result = ds["result"].values
    print(
        f"samples      {int((result >= 0).sum())} of {ds.attrs['samples']} done, "
        f"{int((result > 0).sum())} failed\n"
        f"wall time    {wall:.2f} s (this invocation, compilation included)\n"
        f"results      {args.out}  (next: flexsat report {args.out})"
    )
    return EXIT_OK


def _report(args) -> int:
    from ._montecarlo import open_monte_carlo
    from .._studies._report import monte_carlo_report, summarize_monte_carlo
    from ._plots import plot_monte_carlo

    out = None
    if not args.no_plot:
        out = Path(args.plot) if args.plot else Path(str(Path(args.store)).rstrip("/") + ".png")
        check_outputs({"--plot": out})
    ds = open_monte_carlo(args.store)
    try:
        ds = ds.load()
    except Exception as err:  # noqa: BLE001 -- a file changed or failed after the check
        raise ValueError(f"store {args.store}: cannot be read ({err})") from None
    if args.json:
        from ._io import dumps_json

        print(dumps_json("report", summarize_monte_carlo(ds)))
    else:
        print(monte_carlo_report(ds))
    if out is not None:
        path = _wrote(plot_monte_carlo(ds, out))
        if not args.json:
            print(f"plot         {path}")
    return EXIT_OK


def _fit_cmd(args) -> int:
    import numpy as np
    import xarray as xr

    from . import _config
    from .._studies._fit import fit, observations_from_dataset, predicted_observables
    from ._io import ENGINE, write_json
    from ._plots import plot_fit

    cfg = _config.load_config(args.config)
    check_outputs(
        {"--out": args.out, "--plot": None if args.no_plot else args.plot},
        {"config": args.config, "data file": args.data},
    )
    if not Path(args.data).is_file():
        raise FileNotFoundError(f"data file not found: {args.data}")
    try:
        # Not io.load_results: observations may lack any of the results' variables.
        with xr.open_dataset(args.data, engine=ENGINE) as ds:
            ds = ds.load()
    except OSError as err:
        raise ValueError(f"{args.data}: not a readable netCDF-4 file ({err})") from None
    variables = None if args.variables is None else [v.strip() for v in args.variables.split(",")]
    obs = observations_from_dataset(
        ds, variables, args.sigma, n_coordinates=cfg.satellite.n_coordinates
    )
    stages = [float(x) for x in args.stages.split(",")]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = fit(
            cfg.satellite,
            cfg.orbit,
            cfg.initial,
            obs,
            args.params,
            optimizer=args.optimizer,
            learning_rate=args.learning_rate,
            max_steps=args.max_steps,
            stages=stages,
            settings=cfg.settings.replace(max_steps=cfg.max_steps),
            progress=_progress(args),
        )
    _warn_lines(caught)
    print(res.table())
    print(
        f"{'converged' if res.converged else 'NOT converged'}: {res.message}; "
        f"{res.iterations} iterations, misfit {res.initial_loss:.4g} -> {res.final_loss:.4g}, "
        f"{res.n_data} data"
    )
    write_json(res.as_dict(), args.out, kind="fit")
    print(f"results      {_wrote(args.out)}")
    if not args.no_plot:
        times = np.linspace(0.0, float(obs.times[-1]), 600)
        curves = {
            label: predicted_observables(model, times, cfg.settings)
            for label, model in (
                ("initial guess", (cfg.satellite, cfg.orbit, cfg.initial)),
                ("fit", res.model),
            )
        }
        at_data = predicted_observables(res.model, obs.times, cfg.settings)
        print(f"plot         {_wrote(plot_fit(obs, curves, times, args.plot, at_data))}")
    return EXIT_OK


def _design_cmd(args) -> int:
    from . import _config
    from .._numerics._simulate import simulate
    from .._studies._design import design, design_problem
    from ._io import write_json
    from ._plots import plot_design_convergence, plot_librations

    cfg = _config.load_config(args.config)
    if not cfg.design:
        raise ValueError(f"{args.config}: no [design] table (see `flexsat design --help`)")
    plots = {} if args.no_plot else {"--plot": args.plot, "--libration-plot": args.libration_plot}
    check_outputs({"--out": args.out, **plots}, {"config": args.config})
    d = cfg.design
    problem = design_problem(
        cfg.satellite,
        cfg.orbit,
        cfg.initial,
        variables=d.get("variables", ["length", "tip_mass"]),
        objective=d.get("objective", "rms_pointing"),
        orbits=d.get("orbits", 1.0),
        saves=d.get("saves", 101),
        mass_budget=d.get("mass_budget"),
        min_frequency_ratio=d.get("min_frequency_ratio"),
        settings=cfg.settings.replace(rtol=d.get("rtol"), atol=d.get("atol")),
    )
    res = design(
        problem,
        bounds={k: tuple(v) for k, v in d.get("bounds", {}).items()},
        optimizer=d.get("optimizer", "lbfgs"),
        inner_steps=d.get("inner_steps", 30),
        outer_steps=d.get("outer_steps", 8),
        progress=_progress(args),
    )
    w = max(12, *(len(lab) for lab in res.labels))
    print(f"{'variable':<{w}}  {'initial':>12}  {'optimum':>12}")
    for lab, a, b in zip(res.labels, res.initial, res.optimum):
        print(f"{lab:<{w}}  {a:12.6g}  {b:12.6g}")
    print(
        f"objective ({problem.objective_name}): {res.objective_initial:.6g} -> "
        f"{res.objective_optimum:.6g}; total mass {res.total_mass:.6g} kg"
    )
    for n, g, m in zip(res.constraint_names, res.constraints, res.multipliers):
        print(f"constraint {n:<16} g = {g:+.3e}  multiplier {m:.3g}")
    print("active: " + (", ".join(res.active) if res.active else "none"))
    print(f"projected gradient {res.projected_gradient:.3g} (stationary: <= 1e-3)")
    print(("converged" if res.converged else "NOT converged") + f": {res.message}")
    write_json(res.as_dict(), args.out, kind="design")
    print(f"results      {_wrote(args.out)}")
    if not args.no_plot:
        _wrote(plot_design_convergence(res, args.plot))
        duration = float(problem.ts[-1])
        runs = {
            label: simulate(*model, duration_s=duration, saves=401, settings=cfg.settings)
            for label, model in (("initial", problem.base), ("optimum", res.model))
        }
        _wrote(plot_librations(runs, args.libration_plot, "libration before and after the design"))
        print(f"plots        {args.plot}, {args.libration_plot}")
    return EXIT_OK


def _sensitivity_cmd(args) -> int:
    from . import _config
    from .._studies._sensitivity import ratio_units, sensitivity
    from ._io import dumps_json
    from ._plots import plot_sensitivity

    cfg = _config.load_config(args.config)
    check_outputs({"--plot": None if args.no_plot else args.plot}, {"config": args.config})
    orbits = (
        cfg.orbits if cfg.orbits is not None else cfg.total_duration_s / float(cfg.orbit.period)
    )
    res = sensitivity(
        cfg.satellite,
        cfg.orbit,
        cfg.initial,
        outputs=args.outputs,
        orbits=orbits,
        saves=min(cfg.saves, 201),
        settings=cfg.settings,
        progress=_progress(args),
    )
    if args.rank is None:
        bending = [i for i, lab in enumerate(res.output_names) if "bending" in lab]
        i = bending[0] if bending else 0
    else:
        try:
            i = res.index(args.rank)
        except ValueError as err:
            raise ValueError(f"--rank {err}") from None
    rank, name, unit = res.output_labels[i], res.output_names[i], res.output_units[i]
    rows = res.ranked(i)
    if args.json:
        print(dumps_json("sensitivity", {**res.as_dict(), "ranked_by": rank}))
    else:
        print(f"{name} = {res.values[i]:.6g} {unit} ({res.mode} mode); ranked by |d ln y / d ln p|")
        print(f"{'parameter':<18}  {'d ln y/d ln p':>14}  {'dy/dp':>14}  unit of dy/dp")
        units = dict(zip(res.parameter_labels, res.parameter_units))
        for lab, nrm, raw in rows:
            print(f"{lab:<18}  {nrm:14.5g}  {raw:14.5g}  {ratio_units(unit, units[lab])}")
    if not args.no_plot:
        _wrote(plot_sensitivity(rows, name, args.plot))
        if not args.json:
            print(f"plot         {args.plot}")
    return EXIT_OK


_COMMANDS = {
    "simulate": _simulate,
    "modes": _modes,
    "linearize": _linearize,
    "plot": _plot,
    "config": _config_cmd,
    "fit": _fit_cmd,
    "design": _design_cmd,
    "sensitivity": _sensitivity_cmd,
}
_COMMANDS.update({"montecarlo": _montecarlo, "report": _report})


def _stability_cmd(args) -> int:
    import numpy as np

    from . import _config
    from .._studies._stability import parse_grid, stability_map
    from ._io import save_stability_map
    from ._plots import plot_stability

    cfg = _config.load_config(args.config)
    check_outputs(
        {"--out": args.out, "--plot": None if args.no_plot else args.plot}, {"config": args.config}
    )
    if len(args.grid) != 2:
        raise ValueError(f"--grid: give exactly two grids, got {len(args.grid)}")
    grid = dict(parse_grid(g) for g in args.grid)
    if len(grid) != 2:
        raise ValueError("--grid: the two grids must name different parameters")
    if not args.tol > 0:
        raise ValueError(f"--tol = {args.tol}: must be > 0")
    res = stability_map(
        cfg.satellite,
        cfg.orbit,
        grid,
        cfg.orientation,
        cfg.torque_law,
        tol=args.tol,
        progress=_progress(args),
    )
    _wrote(save_stability_map(res, args.out))
    counts = res.counts()
    n_ok, n_stable = counts.pop("ok"), int(res.stable.sum())
    masked = sum(counts.values())
    why = ", ".join(f"{name}: {n}" for name, n in counts.items() if n)
    zeta = res.min_damping[res.valid]
    print(
        f"grid         {res.names[0]} x {res.names[1]}: {res.stable.size} points: "
        f"{n_stable} stable, {n_ok - n_stable} unstable, {masked} masked"
        + (f" ({why})" if masked else "")
        + f" (stable: max Re(lambda) <= {res.tol:g} n)\n"
        + (
            f"least-damped zeta  {np.min(zeta):.4g} .. {np.max(zeta):.4g} (valid points)\n"
            if zeta.size
            else "least-damped zeta  none: every point is masked\n"
        )
        + f"results      {args.out}"
    )
    if not args.no_plot:
        print(f"plot         {_wrote(plot_stability(res, args.plot))}")
    return EXIT_OK


_COMMANDS["stability"] = _stability_cmd


def _one_line(err: BaseException) -> str:
    text = " ".join(str(err).split()) or type(err).__name__
    return f"flexsat: error: {text}"


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 ok, 1 integration failed, 2 bad input)."""
    parser = _parser()
    args = parser.parse_args(argv)
    if args.version:
        from .._version import __version__

        print(f"flexsat {__version__}")
        return EXIT_OK
    if args.command is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE

    previous = {
        signal.SIGINT: signal.signal(signal.SIGINT, _on_signal),
        signal.SIGTERM: signal.signal(signal.SIGTERM, _on_signal),
    }
    try:
        if args.command == "montecarlo" and (args.workers or args.scheduler):
            # In this thread, which only waits for the cluster: interrupted, the runner closes
            # its pool on the way out. (In process, the store is safe against any stop: each
            # chunk is written before it is marked done.)
            return _run_command(args)
        return _in_worker_thread(_run_command, args)
    except KeyboardInterrupt as err:
        return _interrupted(args, err)
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


# The signal that interrupted this process (a KeyboardInterrupt raised where Python swallows
# it, in a garbage-collection callback say, must still stop the command: see the join loop).
_SIGNALLED: list[int] = []


def _on_signal(signum, frame):
    _SIGNALLED.append(signum)
    raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def _needs_jax(args) -> bool:
    return not (args.command == "config" and (args.default or args.config is None))


def _setup_jax(args) -> None:
    """64-bit JAX and, unless turned off, the persistent compilation cache (``_cache``)."""
    from . import _cache

    path = None if args.no_cache else _cache.cache_dir()
    if path is not None:
        # Before equinox is imported: its checks become NaN, not host callbacks, which JAX
        # would not keep in the cache (docs/performance.md).
        os.environ.setdefault("EQX_ON_ERROR", "nan")
    import jax

    jax.config.update("jax_enable_x64", True)
    if path is not None:
        try:
            _cache.enable(path)
        except OSError as err:  # an unwritable cache folder slows the command, nothing more
            print(f"flexsat: note: no compilation cache ({err})", file=sys.stderr)


def _run_command(args) -> int:
    if not _needs_jax(args):
        return _COMMANDS[args.command](args)
    _setup_jax(args)
    from .._numerics._simulate import IntegrationError

    try:
        status = _COMMANDS[args.command](args)
        if args.verbose:
            from ._cache import COUNTS

            print(
                f"flexsat: compilation cache: {COUNTS['hits']} programs loaded, "
                f"{COUNTS['misses']} compiled and saved" + ("" if not args.no_cache else " (off)"),
                file=sys.stderr,
            )
        return status
    except IntegrationError as err:
        print(_one_line(err), file=sys.stderr)
        return EXIT_INTEGRATION
    except (ValueError, OSError) as err:
        # OSError covers FileNotFoundError and unwritable output paths.
        print(_one_line(err), file=sys.stderr)
        return EXIT_USAGE


def _in_worker_thread(command, args) -> int:
    """Run `command(args)` in a daemon thread; the main thread waits in short, interruptible
    joins (a Ctrl-C raises ``KeyboardInterrupt`` here within 0.1 s, however long the worker
    stays inside XLA or LAPACK)."""
    box: dict = {}

    def target():
        try:
            box["status"] = command(args)
        except BaseException as err:  # handed to the main thread
            box["error"] = err

    worker = threading.Thread(target=target, name=f"flexsat {args.command}", daemon=True)
    worker.start()
    while worker.is_alive():
        worker.join(0.1)
        if _SIGNALLED:
            raise Terminated() if _SIGNALLED[0] == signal.SIGTERM else KeyboardInterrupt()
    if "error" in box:
        raise box["error"]
    return box["status"]


def _interrupted(args, err: KeyboardInterrupt) -> int:
    """One line for an interrupted command; then end the process at once (a worker thread may
    be deep inside XLA), leaving no partial output: temporaries are removed, and everything
    finished was written atomically."""
    abandon()
    terminated = isinstance(err, Terminated) or signal.SIGTERM in _SIGNALLED[:1]
    how = "terminated (SIGTERM)" if terminated else "interrupted (Ctrl-C)"
    if args.command == "montecarlo":
        saved = _montecarlo_saved(args.out)
    elif _WRITTEN:
        saved = "written before the interruption: " + ", ".join(_WRITTEN)
    else:
        saved = "nothing was written"
    print(f"\nflexsat: {how}: {args.command} stopped; {saved}", file=sys.stderr)
    code = EXIT_SIGTERM if terminated else EXIT_SIGINT
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def _montecarlo_saved(store) -> str:
    from . import _store

    path = Path(store)
    if not _store.is_store(path):
        return "no store was created; run the same command to start again"
    try:
        done = len(_store.done_chunks(path))
        total = int(_store.read_attrs(path).get("n_chunks", 0))
    except Exception:  # noqa: BLE001 -- a message on the way out; never a traceback
        return f"the store {path} keeps its finished chunks; run the same command to resume"
    return f"{done} of {total} chunks are saved in {path}; run the same command to resume"


__all__ = ["main"]
