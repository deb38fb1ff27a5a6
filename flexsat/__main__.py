"""``python -m flexsat``: the command line (see ``flexsat.cli``)."""

from .cli import main

raise SystemExit(main())
