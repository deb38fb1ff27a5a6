"""The command line's persistent compilation cache: where it lives and how it is switched on.

XLA programs compiled by one ``flexsat`` command are kept on disk and loaded by the next, so a
repeated command skips most of its compilation. The folder is per user and per version:

- ``$FLEXSAT_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/flexsat``, else ``~/.cache/flexsat``;
- inside it one subfolder per ``flexsat``, ``jax`` and ``jaxlib`` version
  (``flexsat-0.1.0-jax-0.10.2-jaxlib-0.10.2``), so that an upgrade never loads a program
  compiled by another version;
- ``FLEXSAT_CACHE=0`` (or ``--no-cache``) turns it off.

Only programs without host callbacks can be kept (JAX refuses the others): the command line
sets ``EQX_ON_ERROR=nan`` before equinox is imported, so that equinox's runtime checks make the
values they guard NaN instead of calling back to the host (``simulate`` then reports a
non-finite state, with the time it was reached), and ``simulate`` integrates in segments
without callbacks (``flexsat._numerics._simulate``). The library never turns the cache on.

This module imports only the standard library until ``enable`` is called.
"""

from __future__ import annotations

import os
from importlib import metadata
from pathlib import Path

OFF = ("0", "false", "no", "off")
HITS_EVENT = "/jax/compilation_cache/cache_hits"
MISSES_EVENT = "/jax/compilation_cache/cache_misses"
# Counted from JAX's monitoring events once ``enable`` has run.
COUNTS = {"hits": 0, "misses": 0}


def _version(package: str) -> str:
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return "unknown"


def cache_dir(environ=None, versions: dict[str, str] | None = None) -> Path | None:
    """The folder of this version's cache, or None when it is turned off (``FLEXSAT_CACHE=0``).

    `environ`: the environment (default ``os.environ``); `versions`: package -> version
    (default: the installed ``flexsat``, ``jax`` and ``jaxlib``)."""
    env = os.environ if environ is None else environ
    if env.get("FLEXSAT_CACHE", "1").strip().lower() in OFF:
        return None
    base = env.get("FLEXSAT_CACHE_DIR")
    if not base:
        base = Path(env.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "flexsat"
    if versions is None:
        versions = {p: _version(p) for p in ("flexsat", "jax", "jaxlib")}
    key = "-".join(f"{p}-{v}" for p, v in versions.items())
    return Path(base).expanduser() / key.replace(os.sep, "_")


def enable(path: Path) -> None:
    """Keep every compiled program in `path` (created if needed) and count the cache's hits."""
    import jax

    path.mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", str(path))
    # Everything: the many small programs of eager operations add up to seconds too.
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)

    def count(event: str, **kwargs) -> None:
        if event == HITS_EVENT:
            COUNTS["hits"] += 1
        elif event == MISSES_EVENT:
            COUNTS["misses"] += 1

    jax.monitoring.register_event_listener(count)


__all__ = ["cache_dir", "enable"]
