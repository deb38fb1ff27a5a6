"""Progress of long work: the one mechanism every command and study uses. Off in the library by
default.

`progress` is ``False`` (nothing), ``True`` (the command line turns it on) or a callable taking
each line. With ``True``, a tqdm bar on stderr when stderr is a terminal, with the latest state as
its postfix; otherwise one line per step, ``flexsat: fit stage 1 iteration 3: loss 1.2e-3 ...
[4.1 s]``, which suits logs. Work measured in percent (``simulate``) prints a line at most every
tenth of the run and at its end. ``note`` prints a line of information beside the bar (tqdm's
``write``, so the bar is not broken).

Work whose first step compiles (``compiling=True``: fit, design) shows the stage ``compiling``
until that step is done; the bar's rate and time left then count from the end of that step
(the bar's elapsed time too; a note says what the first step took), so no estimate rests on
the compilation. ``finish`` takes the bar to its end when the work ends early (a study that
converged), and ``stage`` names any work after the steps (standard errors), so the bar is never
left short nor silent.
"""

from __future__ import annotations

import sys
import time


def stderr_is_terminal() -> bool:
    """Whether stderr is a terminal (a bar there; lines elsewhere)."""
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):  # a replaced or closed stream
        return False


class Reporter:
    """The progress of one piece of work.

    **Arguments:**

    - `progress`: ``True`` (a bar on a terminal, else lines on stderr) or a callable taking
      each line.
    - `what`: the work's name (``"fit"``, ``"simulate"``, ``"monte carlo"``).
    - `total`: its step count or an upper bound (None: unknown); with `percent`, 100.
    - `unit`: what a step is (``"sample"``), shown by the bar.
    - `percent`: the work is measured in percent of its length (``update(37.5)``).
    - `compiling`: its first step compiles: the stage ``compiling`` until it is done, and the
      rate and time left from the steps after it.
    """

    def __init__(
        self,
        progress,
        what: str,
        total: int | None,
        unit: str = "it",
        percent=False,
        compiling=False,
    ):
        self._progress, self._what, self._percent = progress, what, percent
        self._start = time.perf_counter()
        self._bar = None
        self._done = 0.0
        self._total = 100 if percent else total
        self._compiling = compiling
        self._last_line = -1.0  # percent at the last line printed (percent mode)
        if percent:
            total = 100
        if progress is True and stderr_is_terminal():
            from tqdm.auto import tqdm

            fmt = None
            if percent:
                fmt = "{desc}: {percentage:.1f}%|{bar}| [{elapsed}<{remaining}]"
            self._bar = tqdm(
                total=total,
                desc=f"flexsat: {what}",
                unit=unit,
                file=sys.stderr,
                leave=True,
                bar_format=fmt,
            )
        if compiling:
            self.stage("compiling")

    def __call__(self, text: str, done: float | None = None) -> None:
        """One step done (or `done` steps in all), with the work's state as `text`."""
        self.update(self._done + 1 if done is None else done, text)

    def update(self, done: float, text: str = "") -> None:
        """`done` steps (or percent) of the work done in all; `text`: its state."""
        self._done = done
        if self._compiling:
            self._compiled(done)
        if self._bar is not None:
            self._bar.n = round(done, 2) if self._percent else done
            if text:
                self._bar.set_postfix_str(text, refresh=False)
            self._bar.refresh()
            return
        if self._percent:
            if done < 100.0 and done - self._last_line < 10.0:
                return
            self._last_line = done
            text = f"{done:.1f}%" + (f" {text}" if text else "")
        self._line(text)

    def _compiled(self, done: float) -> None:
        """The first step is done: the stage ends, and the bar's clock restarts from here."""
        self._compiling = False
        self.stage(None)
        if self._bar is not None:
            first = self._bar.format_dict["elapsed"]
            self._bar.reset(total=self._bar.total)  # rate and time left: from the next steps
            self._bar.initial = self._bar.n = round(done, 2) if self._percent else done
            self.note(f"first step (compilation included) took {first:.1f} s")

    def finish(self, text: str = "") -> None:
        """The work is done, perhaps before its step count (a study that converged early): the
        bar to its end, with `text` as its state."""
        if self._total is not None and self._done < self._total:
            self.update(self._total, text)
        elif text:
            self.update(self._done, text)

    def stage(self, text: str | None) -> None:
        """What the work is doing outside its steps (``"compiling"`` before them, ``"standard
        errors"`` after them); None when done."""
        if self._bar is not None:
            self._bar.set_description_str(f"flexsat: {self._what}" + (f" ({text})" if text else ""))
        elif text:
            self.note(f"{text} ...")

    def note(self, text: str) -> None:
        """A line of information about the work (beside the bar, not in it)."""
        if self._bar is not None:
            self._bar.write(f"flexsat: {self._what}: {text}", file=sys.stderr)
        else:
            self._line(text, timed=False, sep=": ")

    def _line(self, text: str, timed: bool = True, sep: str = " ") -> None:
        line = f"flexsat: {self._what}{sep}{text}"
        if timed:
            line += f" [{time.perf_counter() - self._start:.1f} s]"
        if callable(self._progress):
            self._progress(line)
        else:
            print(line, file=sys.stderr, flush=True)

    def close(self) -> None:
        """End the bar (a second call does nothing)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> Reporter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def say(progress, what: str, text: str) -> None:
    """``flexsat: WHAT: TEXT``, a line of information when `progress` is on (a callable takes it,
    else stderr): what a command does after its study's bar is closed."""
    if progress:
        line = f"flexsat: {what}: {text}"
        if callable(progress):
            progress(line)
        else:
            print(line, file=sys.stderr, flush=True)


def reporter(
    progress,
    what: str,
    total: int | None = None,
    unit: str = "it",
    percent: bool = False,
    compiling: bool = False,
) -> Reporter | None:
    """A ``Reporter`` of `what`'s progress, or None when `progress` is off."""
    return Reporter(progress, what, total, unit, percent, compiling) if progress else None


__all__ = ["Reporter", "reporter", "say", "stderr_is_terminal"]
