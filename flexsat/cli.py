"""The ``flexsat`` command line: simulate, modes, plot, config, montecarlo, report.

Every subcommand takes an optional TOML configuration (``flexsat.config``; none = the built-in
default satellite). Bad input (``ValueError``, a missing file) prints one line
``flexsat: error: ...`` on stderr and exits with status 2; a failed integration exits with 1.
The CLI enables 64-bit JAX (``jax_enable_x64``) before it builds any array: the library itself
never changes JAX's global configuration.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np

EXIT_OK, EXIT_INTEGRATION, EXIT_USAGE = 0, 1, 2


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="flexsat",
        description="Gravity-gradient satellite with two flexible booms (Kharitonova 1966).",
    )
    parser.add_argument("--version", action="store_true", help="print the version and exit")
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

    p = sub.add_parser("plot", help="plot a results file")
    p.add_argument("results", help="results file written by `flexsat simulate`")
    p.add_argument("--out", default=None, help="figure file (default: the results name, .png)")

    p = sub.add_parser("config", help="print a configuration")
    p.add_argument("config", nargs="?", help="TOML configuration to check and print in full")
    p.add_argument("--default", action="store_true", help="print the built-in default (commented)")
    _add_montecarlo_parsers(sub)
    return parser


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
    p.add_argument("--overwrite", action="store_true", help="discard an existing store first")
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


def _warn_lines(caught) -> None:
    for w in caught:
        print(f"flexsat: warning: {str(w.message).splitlines()[0]}", file=sys.stderr)


def _simulate(args) -> int:
    from . import config as _config
    from . import io, simulate

    cfg = _config.load_config(args.config)
    out = Path(args.out)
    # Check the outputs' folders before a long run rather than fail after it.
    for path in [out] + ([] if args.no_plot else [Path(args.plot)]):
        if not path.parent.is_dir():
            raise FileNotFoundError(f"output folder not found: {path.parent} (for {path})")
    progress = sys.stderr.isatty() if args.progress is None else args.progress
    start = time.perf_counter()
    traj = simulate(
        cfg.satellite, cfg.orbit, cfg.initial, progress=progress, **cfg.simulate_kwargs()
    )
    wall = time.perf_counter() - start
    ds = traj.to_xarray()
    io.save_results(ds, out)
    duration = float(traj.time[-1])
    lines = [
        f"duration     {duration:.6g} s ({duration / float(cfg.orbit.period):.4g} orbits), "
        + f"{len(traj.time)} saves",
        f"steps        {traj.num_steps} ({cfg.solver}, rtol {cfg.rtol:g}, atol {cfg.atol:g})",
        f"max |pitch|  {np.degrees(np.abs(traj.pitch).max()):.4g} deg",
        f"max |tip deflection| {np.abs(traj.tip_deflection).max():.4g} m",
        f"wall time    {wall:.2f} s (compilation included)",
        f"results      {out}",
    ]
    if not args.no_plot:
        from .plots import plot_trajectory

        lines.append(f"plot         {plot_trajectory(ds, args.plot)}")
    print("\n".join(lines))
    return EXIT_OK


def _modes(args) -> int:
    from . import config as _config
    from . import modes

    cfg = _config.load_config(args.config)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = modes(cfg.satellite, cfg.orbit, cfg.orientation)
    _warn_lines(caught)
    if args.plot:
        from .plots import plot_modes

        plot_modes(result, args.plot)
    if args.json:
        print(json.dumps(result.as_dict()))
        return EXIT_OK
    n_rate = float(result.orbital_rate_rad_s)
    print(f"orbital rate n = {n_rate:.6g} rad/s (period {2 * np.pi / n_rate:.6g} s)")
    print(f"{'#':>3}  {'rad/s':>12}  {'/ n':>10}  {'zeta':>10}  label")
    for i, (f, z, lab) in enumerate(
        zip(result.frequencies_rad_s, result.damping_ratios, result.labels), start=1
    ):
        print(f"{i:>3}  {f:12.6g}  {f / n_rate:10.5g}  {z:10.3g}  {lab}")
    tip = result.as_dict()["equilibrium_tip_deflection_m"]
    print(
        "equilibrium tip deflection of boom 1 (m, body axes): " + ", ".join(f"{x:.4g}" for x in tip)
    )
    print("equilibrium: " + ("stable" if result.stable else "UNSTABLE"))
    return EXIT_OK


def _plot(args) -> int:
    from .io import load_results
    from .plots import plot_trajectory

    ds = load_results(args.results)
    out = Path(args.out) if args.out else Path(args.results).with_suffix(".png")
    print(plot_trajectory(ds, out))
    return EXIT_OK


def _config_cmd(args) -> int:
    from . import config as _config

    if args.default or args.config is None:
        print(_config.DEFAULT_TOML, end="")
    else:
        print(_config.load_config(args.config).to_toml(), end="")
    return EXIT_OK


def _montecarlo(args) -> int:
    import dataclasses
    import tomllib

    from . import config as _config
    from ._montecarlo import monte_carlo

    cfg = _config.load_config(args.config)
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
    progress = sys.stderr.isatty() if args.progress is None else args.progress
    start = time.perf_counter()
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
    from ._report import plot_report, report_text, summarize

    ds = open_monte_carlo(args.store).load()
    if args.json:
        print(json.dumps(summarize(ds)))
    else:
        print(report_text(ds))
    if not args.no_plot:
        out = Path(args.plot) if args.plot else Path(str(Path(args.store)).rstrip("/") + ".png")
        path = plot_report(ds, out)
        if not args.json:
            print(f"plot         {path}")
    return EXIT_OK


_COMMANDS = {"simulate": _simulate, "modes": _modes, "plot": _plot, "config": _config_cmd}
_COMMANDS.update({"montecarlo": _montecarlo, "report": _report})


def _one_line(err: BaseException) -> str:
    text = " ".join(str(err).split()) or type(err).__name__
    return f"flexsat: error: {text}"


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 ok, 1 integration failed, 2 bad input)."""
    parser = _parser()
    args = parser.parse_args(argv)
    if args.version:
        from . import __version__

        print(f"flexsat {__version__}")
        return EXIT_OK
    if args.command is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE

    import jax

    jax.config.update("jax_enable_x64", True)
    from . import IntegrationError

    try:
        return _COMMANDS[args.command](args)
    except IntegrationError as err:
        print(_one_line(err), file=sys.stderr)
        return EXIT_INTEGRATION
    except (ValueError, OSError) as err:
        # OSError covers FileNotFoundError and unwritable output paths.
        print(_one_line(err), file=sys.stderr)
        return EXIT_USAGE


__all__ = ["main"]
