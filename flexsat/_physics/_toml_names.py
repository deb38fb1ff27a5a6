"""Keys as TOML writes them, for one-line messages naming a user's field (standard library
only: the command line names a bad key before it imports JAX)."""

from __future__ import annotations

import re

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def toml_key(key) -> str:
    """A key as TOML writes it, for messages: bare (``length``) or a quoted basic string with
    escapes (``"a\\nb"``), so a message naming a user's key stays on one line."""
    key = str(key)
    if _BARE_KEY.fullmatch(key):
        return key
    escaped = {'"': '\\"', "\\": "\\\\", "\n": "\\n", "\t": "\\t", "\r": "\\r"}
    out = []
    for c in key:
        if c in escaped:
            out.append(escaped[c])
        elif c.isprintable():
            out.append(c)
        else:
            out.append(f"\\u{ord(c):04X}" if ord(c) < 0x10000 else f"\\U{ord(c):08X}")
    return '"' + "".join(out) + '"'


__all__ = ["toml_key"]
