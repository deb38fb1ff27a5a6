"""Console output of the command line: the files an invocation writes (named again if it is
interrupted), its wall time, its notes on stderr and the ``--verbose`` count of the compilation
cache.

One-line errors and warnings are formatted in one place, ``flexsat._interface._messages``.
"""

from __future__ import annotations

import sys
import time

# The files this invocation has finished writing (for the message of an interruption).
_WRITTEN: list[str] = []
# When this invocation began (``main``'s first line), for the summaries' wall time.
_STARTED = [time.perf_counter()]


def _start_clock() -> None:
    _STARTED[0] = time.perf_counter()


def _wall_time_line() -> str:
    """The summaries' ``wall time`` line: the whole command so far, from ``main``'s start (the
    interpreter's own start-up, about 0.1 s, before it), as a shell's ``time`` measures it."""
    seconds = time.perf_counter() - _STARTED[0]
    return f"wall time    {seconds:.2f} s (the whole command: set-up, compilation, run, files)"


def _wrote(path) -> str:
    _WRITTEN.append(str(path))
    return str(path)


def _written() -> str:
    """What this invocation wrote, as the message of an interruption says it."""
    if _WRITTEN:
        return "written before the interruption: " + ", ".join(_WRITTEN)
    return "nothing was written"


def _note_loads(cfg, what: str) -> None:
    """The one line saying that a linearisation leaves out the configured environment loads."""
    if cfg.loads:
        print(
            "flexsat: note: the environment loads ("
            + ", ".join(type(x).__name__ for x in cfg.loads)
            + f") are forcing, not part of the linearisation; {what} without them",
            file=sys.stderr,
        )


def _print_cache_counts(no_cache: bool) -> None:
    """The ``--verbose`` line on stderr: programs loaded from and saved to the compilation cache
    (``(off)`` when ``--no-cache`` or ``FLEXSAT_CACHE=0`` turned it off)."""
    from .._cache import COUNTS, cache_dir

    off = no_cache or cache_dir() is None
    print(
        f"flexsat: compilation cache: {COUNTS['hits']} programs loaded, "
        f"{COUNTS['misses']} compiled and saved" + (" (off)" if off else ""),
        file=sys.stderr,
    )
