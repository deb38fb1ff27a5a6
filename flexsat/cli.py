"""The ``flexsat`` command line (public entry point ``flexsat.cli:main``).

The implementation is ``flexsat._interface._cli``; importing this module does not import JAX, so
``flexsat --help`` stays quick.
"""

from __future__ import annotations

from ._interface._cli import main as main

__all__ = ["main"]
