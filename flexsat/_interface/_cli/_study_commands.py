"""The studies' commands: ``fit``, ``design``, ``sensitivity`` and ``stability``.

Each takes the parsed arguments and returns the exit status. JAX and the numerics are imported
inside the commands, so that ``flexsat --help`` and ``flexsat config`` start without them.
"""

from __future__ import annotations

import warnings
from pathlib import Path

from ..._numerics._progress import say  # no JAX: sys and time only
from .._files import check_outputs
from .._messages import show_warnings
from ._exit_status import EXIT_OK
from ._output import _wrote
from ._parser import _progress


def _fit_cmd(args) -> int:
    import numpy as np
    import xarray as xr

    from .. import _config
    from ..._studies._fit import fit, observations_from_dataset, predicted_observables
    from .._io import ENGINE, write_json
    from .._plots import plot_fit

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
    progress = _progress(args)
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
            settings=cfg.settings,
            progress=progress,
        )
    show_warnings(caught)
    print(res.table())
    print(
        f"{'converged' if res.converged else 'NOT converged'}: {res.message}; "
        f"{res.iterations} iterations, misfit {res.initial_loss:.4g} -> {res.final_loss:.4g}, "
        f"{res.n_data} data"
    )
    write_json(res.as_dict(), args.out, kind="fit")
    print(f"results      {_wrote(args.out)}")
    if not args.no_plot:
        say(progress, "fit", "plot: the initial guess and the fit over the record ...")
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
    from .. import _config
    from ..._numerics._simulate import simulate
    from ..._studies._design import design, design_problem
    from .._io import write_json
    from .._plots import plot_design_convergence, plot_librations

    cfg = _config.load_config(args.config)
    if not cfg.design:
        raise ValueError(f"{args.config}: no [design] table (see `flexsat design --help`)")
    plots = {} if args.no_plot else {"--plot": args.plot, "--libration-plot": args.libration_plot}
    check_outputs({"--out": args.out, **plots}, {"config": args.config})
    d = cfg.design
    # The keys the table leaves out take design_problem's and design's own defaults.
    problem = design_problem(
        cfg.satellite,
        cfg.orbit,
        cfg.initial,
        **_given(
            d, "variables", "objective", "orbits", "saves", "mass_budget", "min_frequency_ratio"
        ),
        settings=cfg.settings,
        rtol=d.get("rtol"),
        atol=d.get("atol"),
    )
    progress = _progress(args)
    res = design(
        problem,
        bounds={k: tuple(v) for k, v in d.get("bounds", {}).items()},
        **_given(d, "optimizer", "inner_steps", "outer_steps"),
        progress=progress,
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
        say(progress, "design", "libration plot: simulating the initial and optimum designs ...")
        duration = float(problem.ts[-1])
        runs = {
            label: simulate(*model, duration_s=duration, saves=401, settings=cfg.settings)
            for label, model in (("initial", problem.base), ("optimum", res.model))
        }
        _wrote(plot_librations(runs, args.libration_plot, "libration before and after the design"))
        print(f"plots        {args.plot}, {args.libration_plot}")
    return EXIT_OK


def _given(table: dict, *keys: str) -> dict:
    """The entries of `table` among `keys` (as keyword arguments: those absent keep their
    function's default)."""
    return {k: table[k] for k in keys if k in table}


def _sensitivity_cmd(args) -> int:
    from .. import _config
    from ..._studies._sensitivity import ratio_units, sensitivity
    from .._io import dumps_json
    from .._plots import plot_sensitivity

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


def _stability_cmd(args) -> int:
    import numpy as np

    from .. import _config
    from ..._studies._stability import parse_grid, stability_map
    from .._io import save_stability_map
    from .._plots import plot_stability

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
