"""Progress lines of the long studies (``fit``, ``design``): off in the library by default.

`progress` is ``False`` (nothing), ``True`` (one line per iteration on stderr, ``flexsat: fit
stage 1 iteration 3: loss 1.2e-3 ...``; the command line turns it on), or a callable taking
that line.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable


def reporter(progress, what: str) -> Callable[[str], None] | None:
    """A function writing `what`'s progress lines, or None when `progress` is off."""
    if not progress:
        return None
    start = time.perf_counter()

    def report(text: str) -> None:
        line = f"flexsat: {what} {text} [{time.perf_counter() - start:.1f} s]"
        if callable(progress):
            progress(line)
        else:
            print(line, file=sys.stderr, flush=True)

    return report


__all__ = ["reporter"]
