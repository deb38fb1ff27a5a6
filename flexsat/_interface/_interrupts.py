"""The exception SIGTERM raises, beside Ctrl-C's ``KeyboardInterrupt``.

Standard library only, so that the command line's signal handler can name it before (and
without) importing JAX.
"""


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where Ctrl-C raises ``KeyboardInterrupt`` (the command line installs a
    handler raising it; without one, SIGTERM ends the process as usual)."""


__all__ = ["Terminated"]
