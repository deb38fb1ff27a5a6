"""The model's commands: ``simulate``, ``modes``, ``linearize``, ``plot`` and ``config``.

Each takes the parsed arguments and returns the exit status. JAX and the numerics are imported
inside the commands, so that ``flexsat --help`` and ``flexsat config`` start without them.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

from .._files import check_outputs
from .._messages import show_warnings
from ._exit_status import EXIT_OK
from ._output import _note_loads, _wall_time_line, _wrote
from ._parser import _progress


def _simulate(args) -> int:
    import numpy as np

    from .. import _config
    from .. import _io as io
    from ..._numerics._simulate import simulate
    from ..._physics._observables import max_tip_deflection_norm

    cfg = _config.load_config(args.config)
    out = Path(args.out)
    check_outputs(
        {"--out": out, "--plot": None if args.no_plot else args.plot}, {"config": args.config}
    )
    progress = _progress(args, args.progress)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        traj = simulate(
            cfg.satellite, cfg.orbit, cfg.initial, progress=progress, **cfg.simulate_kwargs()
        )
    show_warnings(caught)
    ds = traj.to_xarray()
    io.save_results(ds, out)
    _wrote(out)
    duration = float(traj.time[-1])
    max_tip = float(max_tip_deflection_norm(traj.tip_deflection).max())  # m; printed in mm
    lines = [
        f"duration     {duration:.6g} s ({duration / float(cfg.orbit.period):.4g} orbits), "
        + f"{len(traj.time)} saves",
        f"steps        {traj.num_steps} ({cfg.solver}, rtol {cfg.rtol:g}, atol {cfg.atol:g})"
        + (f": {traj.stats}" if args.verbose and traj.stats else ""),
        f"max |pitch|  {np.degrees(np.abs(traj.pitch).max()):.4g} deg",
        f"max |tip deflection| {1e3 * max_tip:.4g} mm",
        f"results      {out}",
    ]
    if not args.no_plot:
        from .._plots import plot_trajectory

        lines.append(f"plot         {_wrote(plot_trajectory(ds, args.plot))}")
    lines.append(_wall_time_line())
    print("\n".join(lines))
    return EXIT_OK


def _modes(args) -> int:
    import numpy as np

    from .. import _config
    from ..._numerics._linear import modes

    cfg = _config.load_config(args.config)
    check_outputs({"--plot": args.plot}, {"config": args.config})
    from ..._physics._control import check_linearisable

    law = cfg.torque_law
    check_linearisable(law, "modes", "modes")
    _note_loads(cfg, "the modes are those")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = modes(cfg.satellite, cfg.orbit, cfg.orientation, torque_law=law)
    show_warnings(caught)
    if law is not None:
        print("closed loop: the [control] law is included", file=sys.stderr)
    if args.plot:
        from .._plots import plot_modes

        _wrote(plot_modes(result, args.plot))
    if args.json:
        from .._io import dumps_json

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
        "equilibrium tip deflection of boom 1 (mm, body axes): "
        + ", ".join(f"{1e3 * x:.4g}" for x in tip)
    )
    print("equilibrium: " + ("stable" if result.stable else "UNSTABLE"))
    return EXIT_OK


def _linearize(args) -> int:
    import numpy as np

    from .. import _config
    from ..._numerics._linear_model import linear_model
    from .._io import linear_model_format, save_linear_model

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
    show_warnings(caught)
    out = _wrote(save_linear_model(model, args.out))
    n_x, n_u, n_y = model.n_states, model.B.shape[1], model.C.shape[0]
    n_p = model.M.shape[0]
    controls = ", ".join(model.u_names[3:])
    print(
        f"states       {n_x} (2 x {n_x // 2}: dtheta, q, their rates), "
        f"{len(model.q_names) - 3} modal coordinates\n"
        f"inputs       {n_u} (3 body torques" + (f"; {controls}" if controls else "") + ")\n"
        f"outputs      {n_y} (pitch, yaw, roll; 6 tip deflections)\n"
        f"state space  A ({n_x} x {n_x}), B ({n_x} x {n_u}), C ({n_y} x {n_x}), "
        f"D ({n_y} x {n_u}, zero: no feedthrough)\n"
        f"second order M, D_damping, K ({n_p} x {n_p})\n"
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
    from .._io import load_results, require_plottable, run_labels
    from .._plots import plot_runs, plot_trajectory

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
    runs = {lab: load_results(r) for lab, r in zip(run_labels(args.results), args.results)}
    for path, ds in zip(args.results, runs.values()):
        require_plottable(ds, path)
    if len(args.results) == 1:
        print(_wrote(plot_trajectory(next(iter(runs.values())), out)))
        return EXIT_OK
    print(_wrote(plot_runs(runs, out, interpolate=args.interpolate)))
    return EXIT_OK


def _config_cmd(args) -> int:
    if args.default or args.config is None:
        from .._default_toml import DEFAULT_TOML  # no JAX: the text alone

        print(DEFAULT_TOML, end="")
        return EXIT_OK
    from .. import _config

    print(_config.load_config(args.config).to_toml(), end="")
    return EXIT_OK
