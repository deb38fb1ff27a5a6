"""``python -m flexsat``: the command line (see ``flexsat.cli``)."""

from .cli import main

if __name__ == "__main__":  # spawned worker processes import this module too
    raise SystemExit(main())
