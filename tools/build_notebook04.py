"""Assemble ``notebooks/04_beyond_the_paper.ipynb`` from percent-format parts.

Usage: ``python tools/build_notebook04.py PART.py ...`` (in order). Cells are separated by lines
``# %%``; ``# %% [markdown]`` cells hold their text as ``# `` comment lines. The notebook is
written unexecuted: ``python tools/execute_notebooks.py`` then stores its outputs for the
documentation site (the test suite re-executes it with nbmake).
"""

from __future__ import annotations

import sys
from pathlib import Path

import nbformat

INTRO = """\
# 4. Beyond the paper: attachment, sunlight, air drag, active loops and stability maps

The seed paper (Kharitonova 1966) closes by naming the problems its equations open up: the
non-ideal attachment of the stabilizers, the bending of the booms by solar heating, the accuracy of
passive orientation under external torques, and the stability of active damping and guidance
systems when the booms deform. flexsat has each of them as a model option, off by default and
switched on by a TOML table (or a keyword of `flexsat.simulate`), differentiable like the rest.
This notebook shows each effect on the default satellite; the documentation site has a page per effect and
the tests check each against a closed form or an independent formulation.
"""


def cells_of(path: Path):
    cells, kind, lines = [], None, []

    def flush():
        if kind is None:
            return
        text = "\n".join(lines).strip("\n")
        if kind == "markdown":
            text = "\n".join(
                line[2:] if line.startswith("# ") else line.lstrip("#")
                for line in text.splitlines()
            )
            cells.append(nbformat.v4.new_markdown_cell(text))
        elif text.strip():
            cells.append(nbformat.v4.new_code_cell(text))

    for line in path.read_text().splitlines():
        if line.startswith("# %%"):
            flush()
            kind, lines = ("markdown" if "[markdown]" in line else "code"), []
        else:
            lines.append(line)
    flush()
    return cells


def main(parts: list[str]) -> None:
    nb = nbformat.v4.new_notebook()
    nb.cells.append(nbformat.v4.new_markdown_cell(INTRO))
    for part in parts:
        nb.cells.extend(cells_of(Path(part)))
    nb.metadata["kernelspec"] = {
        "name": "python3",
        "display_name": "Python 3",
        "language": "python",
    }
    out = Path(__file__).parent.parent / "notebooks" / "04_beyond_the_paper.ipynb"
    nbformat.write(nb, out)
    print(f"wrote {out} ({len(nb.cells)} cells)")


if __name__ == "__main__":
    main(sys.argv[1:])
