"""Progress of the long studies (``fit``, ``design``, ``sensitivity``, ``stability_map``): off in
the library by default.

`progress` is ``False`` (nothing), ``True`` (the command line turns it on: a tqdm bar on stderr
when it is a terminal, with the latest state as its postfix; otherwise one line per step,
``flexsat: fit stage 1 iteration 3: loss 1.2e-3 ... [4.1 s]``, which suits logs), or a callable
taking those lines.
"""

from __future__ import annotations

import sys
import time


class Reporter:
    """Called with the text of each step (and, where the study knows it, the count of steps
    done); ``close()`` ends the bar. `total` is the study's step count or its upper bound."""

    def __init__(self, progress, what: str, total: int | None):
        self._progress, self._what = progress, what
        self._start = time.perf_counter()
        self._bar = None
        if progress is True and sys.stderr.isatty():
            from tqdm.auto import tqdm

            self._bar = tqdm(total=total, desc=f"flexsat: {what}", file=sys.stderr, leave=True)

    def __call__(self, text: str, done: int | None = None) -> None:
        if self._bar is not None:
            if done is None:
                self._bar.update(1)
            else:
                self._bar.update(done - self._bar.n)
            self._bar.set_postfix_str(text, refresh=True)
            return
        line = f"flexsat: {self._what} {text} [{time.perf_counter() - self._start:.1f} s]"
        if callable(self._progress):
            self._progress(line)
        else:
            print(line, file=sys.stderr, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


def reporter(progress, what: str, total: int | None = None) -> Reporter | None:
    """A ``Reporter`` of `what`'s progress, or None when `progress` is off."""
    return Reporter(progress, what, total) if progress else None


__all__ = ["Reporter", "reporter"]
