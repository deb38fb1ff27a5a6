"""Console output of the command line: the files an invocation writes (named again if it is
interrupted), its notes on stderr and the ``--verbose`` count of the compilation cache.

One-line errors and warnings are formatted in one place, ``flexsat._interface._messages``.
"""

from __future__ import annotations

import sys

# The files this invocation has finished writing (for the message of an interruption).
_WRITTEN: list[str] = []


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
    """The ``--verbose`` line on stderr: programs loaded from and saved to the compilation cache."""
    from .._cache import COUNTS

    print(
        f"flexsat: compilation cache: {COUNTS['hits']} programs loaded, "
        f"{COUNTS['misses']} compiled and saved" + ("" if not no_cache else " (off)"),
        file=sys.stderr,
    )
