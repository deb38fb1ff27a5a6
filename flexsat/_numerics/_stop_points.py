"""Stop points: named instants of a command's life at which a test can stop the process.

The reliability tests interrupt and kill commands at precise instants (a store's skeleton being
moved into place, an old store half removed, a chunk written but not yet marked done). They do
so by events, never by sleeps: a test starts the command with

- ``FLEXSAT_STOP_AT=NAME[,NAME...]``: the instants to stop at, and
- ``FLEXSAT_STOP_FILE=PATH``: the file to write on arrival,

waits for ``PATH`` to appear (it holds the instant's name), then sends its signal (SIGINT,
SIGTERM or SIGKILL). At the instant the process writes ``PATH`` and waits there until it is
signalled; the command's usual handlers then run, exactly as if the signal had landed at that
instant by chance. Without ``FLEXSAT_STOP_AT`` (always, outside the tests) ``reached`` is one
environment lookup and returns at once.

Every instant named in the code is listed in ``STOP_POINTS`` (a test checks that each one is
reached by some command), so a test cannot ask for an instant that no longer exists.

Standard library only.
"""

from __future__ import annotations

import os
import time

STOP_POINTS: dict[str, str] = {}  # name -> where in a command's life it is (registered below)


def register(name: str, where: str) -> str:
    """Declare a stop point (at import time of the module that uses it); returns `name`."""
    STOP_POINTS[name] = where
    return name


def reached(name: str) -> None:
    """The process is at the instant `name`: stop here if a test asked for it."""
    wanted = os.environ.get("FLEXSAT_STOP_AT")
    if not wanted or name not in wanted.split(","):
        return
    if name not in STOP_POINTS:
        raise KeyError(f"unregistered stop point {name!r}")
    path = os.environ["FLEXSAT_STOP_FILE"]
    tmp = f"{path}.{os.getpid()}.tmp"
    with open(tmp, "w", encoding="utf-8") as handle:
        handle.write(name)
    os.replace(tmp, path)  # appears whole: the test reads the name
    while True:  # until a signal's handler raises here (or SIGKILL)
        time.sleep(0.01)


__all__ = ["STOP_POINTS", "reached", "register"]
