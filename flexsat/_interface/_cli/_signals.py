"""Ctrl-C (SIGINT) and SIGTERM: they stop a command within a fraction of a second, wherever it is.

The command runs in a worker thread while the main thread waits for it in short joins; the
handler raises ``KeyboardInterrupt`` (SIGINT) or ``Terminated`` (SIGTERM) in the main thread.
Standard library only, so that the handler can name ``Terminated`` before (and without)
importing JAX.
"""

from __future__ import annotations

import signal
import threading


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where Ctrl-C raises ``KeyboardInterrupt`` (the command line installs a
    handler raising it; without one, SIGTERM ends the process as usual)."""


# The signal that interrupted this process (a KeyboardInterrupt raised where Python swallows
# it, in a garbage-collection callback say, must still stop the command: see the join loop).
_SIGNALLED: list[int] = []


def _on_signal(signum, frame):
    _SIGNALLED.append(signum)
    raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def _in_worker_thread(command, args) -> int:
    """Run `command(args)` in a daemon thread; the main thread waits in short, interruptible
    joins (a Ctrl-C raises ``KeyboardInterrupt`` here within 0.1 s, however long the worker
    stays inside XLA or LAPACK)."""
    box: dict = {}

    def target():
        try:
            box["status"] = command(args)
        except BaseException as err:  # handed to the main thread
            box["error"] = err

    worker = threading.Thread(target=target, name=f"flexsat {args.command}", daemon=True)
    worker.start()
    while worker.is_alive():
        worker.join(0.1)
        if _SIGNALLED:
            raise Terminated() if _SIGNALLED[0] == signal.SIGTERM else KeyboardInterrupt()
    if "error" in box:
        raise box["error"]
    return box["status"]


__all__ = ["Terminated"]
