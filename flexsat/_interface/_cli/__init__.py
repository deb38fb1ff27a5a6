"""The ``flexsat`` command line and its eleven subcommands.

- the model: ``simulate``, ``modes``, ``linearize``, ``plot``, ``config`` (``_model_commands``);
- the studies: ``fit``, ``design``, ``sensitivity``, ``stability`` (``_study_commands``);
- Monte Carlo: ``montecarlo``, ``report`` (``_montecarlo_commands``).

The arguments are declared in ``_parser``, console output is ``_output``'s (one-line errors and
warnings are ``flexsat._interface._messages``'s), and ``_process`` runs a command: ``main``, the
table of commands, the set-up of JAX, the exit status; ``_signals`` handles Ctrl-C and SIGTERM.

A command that reads a configuration takes a TOML file (``flexsat.config``); where the file is
optional, none means the built-in default satellite. The CLI enables 64-bit JAX
(``jax_enable_x64``) before it builds any array: the library itself never changes JAX's global
configuration.

Exit status: 0 success; 1 a failed integration; 2 bad input or an unusable file (one line
``flexsat: error: ...`` on stderr); 130 interrupted by Ctrl-C (SIGINT), 143 by SIGTERM.

Outputs are checked before any work (their folders exist and are writable, none is a directory,
an input of the command or another output) and written atomically (``flexsat._interface._files``). A
command runs in a worker thread while the main thread waits for it, so that Ctrl-C or SIGTERM
stops it within a fraction of a second wherever it is (compiling, integrating, in LAPACK): the
main thread removes the temporaries being written, prints one line saying what was saved, and
ends the process. A Monte Carlo run stops the same way; its store keeps every finished chunk
and the same command resumes it.
"""

from __future__ import annotations

from ._process import main as main

__all__ = ["main"]
