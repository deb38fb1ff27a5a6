"""Execute the notebooks and store their outputs, for the documentation site.

Usage, from the repository root: ``python tools/execute_notebooks.py [NOTEBOOK.ipynb ...]``
(default: every ``notebooks/*.ipynb``; ``--clean NOTEBOOK.ipynb ...`` only cleans). Each notebook runs top to bottom in a fresh kernel in
``notebooks/`` and is written back with its outputs, without the noise that would change on every
run: no execution timings, no widget state, no interpreter version. The site (mkdocs-jupyter,
``execute: false``) renders the stored outputs; the test suite re-executes the notebooks (nbmake)
without touching the files.
"""

from __future__ import annotations

import re
import sys
import time
from pathlib import Path

import nbformat
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from flexsat._interface._files import write_text  # noqa: E402


def clean(nb) -> None:
    """Drop the metadata that changes from run to run or machine to machine, and the library
    warnings on stderr that name files of this machine's installation."""
    nb.metadata.pop("widgets", None)
    nb.metadata.pop("language_info", None)
    for cell in nb.cells:
        cell.metadata.pop("execution", None)
        if cell.cell_type != "code":
            continue
        cell.outputs = [o for o in cell.outputs if not _noise(o)]
        for output in cell.outputs:
            output.pop("transient", None)


def _noise(output) -> bool:
    """A library warning naming installed files, XLA's slow-compile alarm, or the bare repr of an object with its memory
    address (``<matplotlib.legend.Legend at 0x7f...>``, the value of a plotting call)."""
    if output.get("name") == "stderr":
        text = "".join(output.get("text", ""))
        return "site-packages" in text or "slow_operation_alarm" in text  # XLA's compile timer
    data = output.get("data", {})
    if output.get("output_type") == "execute_result" and set(data) == {"text/plain"}:
        return re.fullmatch(r"<.* at 0x[0-9a-f]+>", "".join(data["text/plain"])) is not None
    return False


def execute(path: Path) -> float:
    """Execute the notebook at `path` in place; returns its wall time (s)."""
    nb = nbformat.read(path, as_version=4)
    client = NotebookClient(
        nb,
        timeout=1800,
        kernel_name="python3",
        record_timing=False,
        resources={"metadata": {"path": str(path.parent)}},
    )
    start = time.perf_counter()
    client.execute()
    wall = time.perf_counter() - start
    clean(nb)
    write_text(path, nbformat.writes(nb) + "\n")
    return wall


def main(argv: list[str]) -> int:
    if argv[:1] == ["--clean"]:  # only clean the stored outputs
        for path in argv[1:]:
            nb = nbformat.read(path, as_version=4)
            clean(nb)
            write_text(Path(path), nbformat.writes(nb) + "\n")
        return 0
    paths = [Path(p) for p in argv] or sorted((ROOT / "notebooks").glob("*.ipynb"))
    for path in paths:
        wall = execute(path)
        print(f"{path}: executed in {wall:.0f} s, {path.stat().st_size / 1024:.0f} KiB")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
