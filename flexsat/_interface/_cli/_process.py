"""The command line's process: ``main``, the one table of commands, the set-up of JAX and of
the compilation cache, the exit status of each outcome, and the end of an interrupted run."""

from __future__ import annotations

import os
import signal
import sys
from pathlib import Path

from .._files import abandon
from .._messages import error_line
from ._exit_status import EXIT_INTEGRATION, EXIT_OK, EXIT_SIGINT, EXIT_SIGTERM, EXIT_USAGE
from ._model_commands import _config_cmd, _linearize, _modes, _plot, _simulate
from ._montecarlo_commands import _montecarlo, _report
from ._output import _WRITTEN, _print_cache_counts, _start_clock, _written
from ._parser import _parser
from ._signals import _SIGNALLED, Terminated, _in_worker_thread, _on_signal
from ._study_commands import _design_cmd, _fit_cmd, _sensitivity_cmd, _stability_cmd

# Which function runs each subcommand (the parser, ``_parser``, declares their arguments).
_COMMANDS = {
    "simulate": _simulate,
    "modes": _modes,
    "linearize": _linearize,
    "plot": _plot,
    "config": _config_cmd,
    "fit": _fit_cmd,
    "design": _design_cmd,
    "sensitivity": _sensitivity_cmd,
    "stability": _stability_cmd,
    "montecarlo": _montecarlo,
    "report": _report,
}


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 ok, 1 integration failed, 2 bad input)."""
    _start_clock()
    parser = _parser()
    args = parser.parse_args(argv)
    if args.version:
        from ..._version import __version__

        print(f"flexsat {__version__}")
        return EXIT_OK
    if args.command is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE

    _WRITTEN.clear()  # the files of this invocation (main may run several times in a process)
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


def _needs_jax(args) -> bool:
    return not (args.command == "config" and (args.default or args.config is None))


def _setup_jax(args) -> None:
    """64-bit JAX and, unless turned off, the persistent compilation cache (``_cache``)."""
    from .. import _cache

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
    config = getattr(args, "config", None)
    if config is not None:
        # A missing file, invalid TOML or a mistyped key, reported before JAX is imported.
        from .._config_file import precheck

        try:
            precheck(config)
        except (ValueError, OSError) as err:
            print(error_line(err), file=sys.stderr)
            return EXIT_USAGE
    _setup_jax(args)
    from ..._numerics._simulate import IntegrationError

    try:
        status = _COMMANDS[args.command](args)
        if args.verbose:
            _print_cache_counts(args.no_cache)
        return status
    except IntegrationError as err:
        print(error_line(err), file=sys.stderr)
        return EXIT_INTEGRATION
    except (ValueError, OSError) as err:
        # OSError covers FileNotFoundError, unwritable output paths and a file that could not
        # be written (WriteError: a full disk, say), after which the line names those written.
        # After a signal, an error of the worker is one the main thread's cleanup caused: the
        # signal's line is the one.
        if not _SIGNALLED:
            print(error_line(err) + _written_too(err), file=sys.stderr)
        return EXIT_USAGE


def _written_too(err: BaseException) -> str:
    """``; r.nc was written`` after a file that could not be written, if others were."""
    from .._files import WriteError

    if not isinstance(err, WriteError) or not _WRITTEN:
        return ""
    return f"; {', '.join(_WRITTEN)} {'was' if len(_WRITTEN) == 1 else 'were'} written"


def _interrupted(args, err: KeyboardInterrupt) -> int:
    """One line for an interrupted command; then end the process at once (a worker thread may
    be deep inside XLA), leaving no partial output: temporaries are removed, and everything
    finished was written atomically."""
    abandon()
    terminated = isinstance(err, Terminated) or signal.SIGTERM in _SIGNALLED[:1]
    how = "terminated (SIGTERM)" if terminated else "interrupted (Ctrl-C)"
    if args.command == "montecarlo":
        saved = _montecarlo_saved(args.out, args.overwrite)
    else:
        saved = _written()
    print(f"\nflexsat: {how}: {args.command} stopped; {saved}", file=sys.stderr)
    code = EXIT_SIGTERM if terminated else EXIT_SIGINT
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def _montecarlo_saved(store, overwrite: bool) -> str:
    """What an interrupted ``montecarlo`` leaves at `store`, judged from the disk and from
    what this process did to it (``_store.stage``), after ``abandon``: no store, the old store
    untouched (``--overwrite`` had not set it aside), or a store to resume."""
    from .. import _store

    path = Path(store)
    stage = _store.stage(path)
    if not _store.is_store(path):
        if stage == "replacing":
            return (
                f"the old store {path} was removed (--overwrite) and no new store was created; "
                "run the same command to start again"
            )
        return "no store was created; run the same command to start again"
    if overwrite and stage != "created":
        return f"the old store {path} is untouched; run the same command to replace it"
    try:
        done = len(_store.done_chunks(path))
        total = int(_store.read_attrs(path).get("n_chunks", 0))
    except Exception:  # noqa: BLE001 -- a message on the way out; never a traceback
        return f"the store {path} keeps its finished chunks; run the same command to resume"
    return f"{done} of {total} chunks are saved in {path}; run the same command to resume"


__all__ = ["main"]
