"""Where each cached reference file came from: the sha256 of the sources that make its numbers.

Each part's JSON (``tests/data/reference/PART.json``) records, under ``"provenance"``, the sha256
of every source file that determines its numbers (``SOURCES``) and one digest of them all;
``tests/verification/test_reference_chain.py`` recomputes them and names the command that
regenerates a file made by other code. ``tables.py`` (it renders, computes nothing) and this
module are not among them. The library versions (jax, diffrax) are recorded in the file's
``"machine"`` line, not hashed: an upgrade is not a change of the model.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# What determines each part's numbers: the chain and its equations, the cases and the
# convergence bookkeeping, the driver (K, saves, solver tolerances, what is stored).
_COMMON = ("reference/chain.py", "reference/cases.py", "reference/__main__.py")
SOURCES = {
    "modes": (*_COMMON, "reference/analysis.py"),
    "static": (*_COMMON, "reference/analysis.py"),
    "trajectory": (*_COMMON, "reference/reduced.py"),
}

# The command that rewrites each part's cache.
COMMANDS = {part: f"python -m reference {part}" for part in SOURCES}


def file_sha256(path: Path) -> str:
    """The sha256 (hex) of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def sources_digest(files: dict[str, str]) -> str:
    """One sha256 (hex) of {repository path: file sha256}, in the order given."""
    text = "".join(f"{path} {digest}\n" for path, digest in files.items())
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def provenance(paths, root: Path = ROOT) -> dict:
    """{"sources": {path: sha256}, "sources_sha256": the digest of them all} of the repository
    files `paths` (relative to `root`)."""
    files = {p: file_sha256(root / p) for p in paths}
    return {"sources": files, "sources_sha256": sources_digest(files)}


def stale_sources(recorded: dict | None, paths, root: Path = ROOT) -> list[str]:
    """The sources among `paths` that differ from the `recorded` provenance (all of them when
    it records none); empty when the file was made by these very sources."""
    now = provenance(paths, root)
    if recorded and recorded.get("sources_sha256") == now["sources_sha256"]:
        return []
    old = (recorded or {}).get("sources", {})
    changed = [p for p in paths if old.get(p) != now["sources"][p]]
    return changed + [p for p in old if p not in now["sources"]] or list(paths)
