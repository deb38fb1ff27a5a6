"""The command line's exit statuses, and the line of its help that lists them."""

from __future__ import annotations

EXIT_OK, EXIT_INTEGRATION, EXIT_USAGE = 0, 1, 2
EXIT_SIGINT, EXIT_SIGTERM = 130, 143

EPILOG = (
    "exit status: 0 success, 1 a failed integration, 2 bad input or an unusable file, "
    "130 interrupted (Ctrl-C), 143 terminated (SIGTERM)"
)


__all__ = ["EPILOG", "EXIT_INTEGRATION", "EXIT_OK", "EXIT_SIGINT", "EXIT_SIGTERM", "EXIT_USAGE"]
