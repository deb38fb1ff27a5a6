"""One-line messages: the one place that formats the command line's errors and warnings.

Every error the command line reports is one line, ``flexsat: error: TEXT``; every warning one line,
``flexsat: warning: TEXT`` (its first line only: a warning's detail belongs in the docs). A
failure recorded in a file (a Monte Carlo sample's ``failure``) is ``TYPE: TEXT``.
"""

from __future__ import annotations

import sys


def flat(text) -> str:
    """`text` on one line: its runs of whitespace (newlines included) made single spaces."""
    return " ".join(str(text).split())


def error_line(err: BaseException) -> str:
    """``flexsat: error: TEXT``: the exception's text on one line (its type name if it has none)."""
    return f"flexsat: error: {flat(str(err)) or type(err).__name__}"


def warning_line(message) -> str:
    """``flexsat: warning: TEXT``: the first line of a warning's message."""
    lines = str(message).splitlines()
    return f"flexsat: warning: {lines[0] if lines else ''}"


def failure_text(err: BaseException) -> str:
    """``TYPE: TEXT`` on one line: a failure as recorded beside a result."""
    return f"{type(err).__name__}: {flat(str(err))}"


def show_warning(message, category=None, filename=None, lineno=None, file=None, line=None) -> None:
    """A ``warnings.showwarning`` replacement that prints :func:`warning_line` to stderr."""
    print(warning_line(message), file=sys.stderr)


def show_warnings(caught) -> None:
    """Print each caught ``warnings.WarningMessage`` as one line to stderr."""
    for w in caught:
        show_warning(w.message)


__all__ = [
    "error_line",
    "flat",
    "failure_text",
    "show_warning",
    "show_warnings",
    "warning_line",
]
