"""The Monte Carlo commands: ``montecarlo`` (run or resume a study into a store) and
``report``.

Each takes the parsed arguments and returns the exit status. JAX and the numerics are imported
inside the commands, so that ``flexsat --help`` and ``flexsat config`` start without them.
"""

from __future__ import annotations

import warnings
from pathlib import Path

from .._files import check_inputs_outside, check_outputs
from .._messages import show_warning
from ._exit_status import EXIT_OK
from ._output import _wall_time_line, _wrote
from ._parser import _progress


def _montecarlo(args) -> int:
    import dataclasses
    import tomllib

    from .. import _config
    from .._montecarlo import monte_carlo

    cfg = _config.load_config(args.config)
    store = Path(args.out)
    if store.exists() and not store.is_dir():
        raise ValueError(f"--out {store}: is a file, not a results store (a Zarr directory)")
    # The store is a folder: check that the folder it goes in exists and takes new files.
    check_outputs({"--out": store.parent / f".{store.name}.probe"})
    if args.overwrite:
        check_inputs_outside(store, {"config": args.config})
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
    with warnings.catch_warnings():
        # The runner's warnings (chunks repaired, a faster solver) as one line each, at once.
        warnings.simplefilter("always")
        warnings.showwarning = show_warning
        ds = monte_carlo(
            cfg,
            args.out,
            scheduler=args.scheduler,
            workers=args.workers,
            progress=progress,
            overwrite=args.overwrite,
        )
    result = ds["result"].values
    print(
        f"samples      {int((result >= 0).sum())} of {ds.attrs['samples']} done, "
        f"{int((result > 0).sum())} failed\n"
        f"{_wall_time_line()}\n"
        f"results      {args.out}  (next: flexsat report {args.out})"
    )
    return EXIT_OK


def _report(args) -> int:
    from .._montecarlo import open_monte_carlo
    from ..._studies._report import monte_carlo_report, summarize_monte_carlo
    from .._plots import plot_monte_carlo

    out = None
    if not args.no_plot:
        out = Path(args.plot) if args.plot else Path(str(Path(args.store)).rstrip("/") + ".png")
        check_outputs({"--plot": out}, {"store": args.store})
    ds = open_monte_carlo(args.store)
    try:
        ds = ds.load()
    except Exception as err:  # noqa: BLE001 -- a file changed or failed after the check
        raise ValueError(f"store {args.store}: cannot be read ({err})") from None
    if args.json:
        from .._io import dumps_json

        print(dumps_json("report", summarize_monte_carlo(ds)))
    else:
        print(monte_carlo_report(ds))
    if out is not None:
        path = _wrote(plot_monte_carlo(ds, out))
        if not args.json:
            print(f"plot         {path}")
    return EXIT_OK
