"""The README's commands work as printed, and every relative link of the README and the docs
points to a file that exists.

The tour's shell block is run line by line in a temporary directory: each heredoc writes its
file, each ``flexsat ...`` line runs the command line (in this process: the commands share one
JAX compilation cache, which keeps the tour within a minute), the line activating the set-up's
virtual environment is taken as done (this process runs in it), and any other line fails the
test, so the README holds only what this test can run. The set-up commands (venv creation) are
not re-run; the test command is checked to be the one ``.ci/run`` runs, and the tour to start
by activating the environment they create (a new shell has no ``flexsat`` on its path).
"""

from __future__ import annotations

import json
import re
import shlex
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
sys.path[:0] = [str(ROOT), str(ROOT / "tools")]
import docs_hooks  # noqa: E402

_FENCE = re.compile(r"^```(\w*)\n(.*?)^```\n", re.S | re.M)
_HEREDOC = re.compile(r"^cat > (\S+) <<'EOF'$")
# The lines that activate the set-up's virtual environment (``python3 -m venv .venv``).
_ACTIVATE = (["source", ".venv/bin/activate"], [".", ".venv/bin/activate"])


def blocks(text: str, *languages: str) -> list[str]:
    """The fenced code blocks of a Markdown text in the given languages."""
    return [body for lang, body in _FENCE.findall(text) if lang in languages]


def _setup_blocks() -> list[str]:
    return [b for b in blocks(README.read_text(), "bash", "sh") if "python3 -m venv" in b]


def _tour_blocks() -> list[str]:
    return [b for b in blocks(README.read_text(), "bash", "sh") if "python3 -m venv" not in b]


def _commands(block: str) -> list[str]:
    """A shell block's lines that are neither blank nor comments (heredoc bodies included)."""
    lines = block.splitlines()
    return [line for line in lines if line.strip() and not line.lstrip().startswith("#")]


def run_shell_block(block: str, cwd: Path) -> list[list[str]]:
    """Run a README shell block in `cwd`: heredocs write their files, ``flexsat`` lines run
    ``flexsat.cli.main`` (each must exit 0), activating the set-up's environment is a no-op
    (this process runs in it). Returns the commands run."""
    from flexsat.cli import main

    lines = iter(block.splitlines())
    ran = []
    for line in lines:
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        heredoc = _HEREDOC.match(line)
        if heredoc:
            body = []
            for inner in lines:
                if inner == "EOF":
                    break
                body.append(inner)
            else:
                raise AssertionError(f"README: unterminated heredoc for {heredoc.group(1)}")
            (cwd / heredoc.group(1)).write_text("\n".join(body) + "\n")
            continue
        argv = shlex.split(line, comments=True)
        if argv in _ACTIVATE:
            continue
        assert argv[0] in ("flexsat", ".venv/bin/flexsat"), f"README: cannot run {line!r}"
        assert main(argv[1:]) == 0, line
        ran.append(argv[1:])
    return ran


def test_setup_commands_and_ci():
    """Two set-up commands: the first installs and simulates the default satellite, the second
    installs the test and docs extras and runs the suite, exactly as ``.ci/run`` does."""
    setup = [b.strip() for b in _setup_blocks()]
    assert setup[0] == (
        "python3 -m venv .venv && .venv/bin/pip install -q -e . && .venv/bin/flexsat simulate"
    )
    ci = (ROOT / ".ci" / "run").read_text().strip().splitlines()[-1]
    assert setup[1] == ci
    assert "'.[test,docs]'" in ci


def test_the_quick_tier_is_the_full_command_with_its_filter():
    """The README's quick command is the suite's (the set-up's last command) with only the
    filter that leaves the full tier's ``verify`` tests out, and that marker is registered."""
    full = _setup_blocks()[1].strip().split(" && ")[-1]
    (quick,) = re.findall(r"`(\.venv/bin/python -m pytest[^`]*)`", README.read_text())
    assert quick == full + ' -m "not verify"', quick
    import tomllib

    pytest_ini = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]
    markers = pytest_ini["ini_options"]["markers"]
    assert [m for m in markers if m.startswith("verify:")], markers


def test_the_tour_starts_in_the_setup_environment():
    """Pasted into a new shell after the set-up command, the tour finds ``flexsat``: its first
    line activates the virtual environment that command creates, and no other line does."""
    (venv,) = re.findall(r"python3 -m venv (\S+) ", _setup_blocks()[0])
    tour = _tour_blocks()
    first = shlex.split(_commands(tour[0])[0], comments=True)
    assert first in _ACTIVATE and first[1] == f"{venv}/bin/activate", first
    later = [line for block in tour for line in _commands(block)][1:]
    assert not [line for line in later if "bin/activate" in line]


@pytest.mark.verify
def test_readme_tour_runs_as_printed(tmp_path, monkeypatch, capsys):
    """The tour, as printed (about a minute on two cores): every command exits 0 and writes what
    it says; the fit recovers the 5 kg tip mass the run was made with from the 6 kg guess (this is
    also the command line's fit success path: exit 0, the JSON's estimate, the misfit fallen)."""
    monkeypatch.chdir(tmp_path)
    ran = []
    for block in _tour_blocks():
        ran += run_shell_block(block, tmp_path)
    commands = [argv[0] for argv in ran]
    assert {"simulate", "modes", "montecarlo", "report", "fit"} <= set(commands)
    for name in ("run.nc", "run.png", "study.zarr", "study.zarr.png", "flexsat_fit.json"):
        assert (tmp_path / name).exists(), name
    out = capsys.readouterr().out
    assert "equilibrium: stable" in out
    fit = json.loads((tmp_path / "flexsat_fit.json").read_text())
    estimate = fit["parameters"]["tip_mass"]["estimate"]
    # Noise-free data from the 5 kg satellite: the estimate must come back to 5 kg (the
    # optimizer's tolerance, not the data, limits it).
    np.testing.assert_allclose(estimate, 5.0, rtol=1e-3)
    assert fit["parameters"]["tip_mass"]["initial"] == 6.0
    assert fit["final_loss"] < 1e-6 * fit["initial_loss"]


@pytest.mark.verify
def test_readme_python_runs(capsys):
    """The README's Python block runs; its gradient is finite and matches a central difference
    of the same function. At exprk4's default tolerance the loss, through its adaptive steps,
    is smooth only to ~1e-3 of its derivative over the steps a difference takes: |grad - fd| /
    |fd| measured 8.5e-5 at h = 1e-3, 1.0e-3 at h = 2e-3, 1.7e-3 at h = 5e-4 and 1.9e-3 to
    2.3e-3 with a five-point stencil at h = 5e-3 and 1e-2; the tolerance is a few times the
    largest."""
    (code,) = blocks(README.read_text(), "python")
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)
    *printed, last = capsys.readouterr().out.strip().splitlines()
    frequencies = np.array(" ".join(printed).replace("[", " ").replace("]", " ").split(), float)
    assert frequencies.size == 7 and np.all(np.diff(frequencies) >= 0)  # 4n + 3 modes, n = 1
    grad = float(last)
    f = namespace["mean_square_pitch"]
    h = 1e-3
    fd = (float(f(5.0 + h)) - float(f(5.0 - h))) / (2 * h)
    np.testing.assert_allclose(grad, fd, rtol=5e-3)


_LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def relative_links(text: str) -> list[str]:
    """The relative link targets of a Markdown text (code blocks and spans excluded)."""
    text = _FENCE.sub("", text)
    text = re.sub(r"`[^`\n]*`", "", text)
    out = []
    for target in _LINK.findall(text):
        if re.match(r"^[a-z]+:", target) or target.startswith("#"):
            continue
        out.append(target.split("#", 1)[0])
    return out


def test_relative_links_exist():
    """Every relative link of the README and the docs pages names an existing file (docs links
    may also name the pages and repository folders the site's build adds)."""
    broken = []
    for target in relative_links(README.read_text()):
        if not (ROOT / target).exists():
            broken.append(f"README.md: {target}")
    docs = ROOT / "docs"
    for page in sorted(docs.rglob("*.md")):
        for target in relative_links(page.read_text()):
            rel = (page.parent / target).resolve()
            try:
                inside = rel.relative_to(docs.resolve()).as_posix()
            except ValueError:
                broken.append(f"{page.relative_to(ROOT)}: {target} (outside docs/)")
                continue
            if not docs_hooks.resolves(inside):
                broken.append(f"{page.relative_to(ROOT)}: {target}")
    assert not broken, "broken links:\n" + "\n".join(broken)


def test_link_check_can_fail():
    """The link extraction sees links, images and anchors as a reader would."""
    text = "[a](docs/x.md#s) ![b](fig.png) [c](https://x.org) [d](#top) `[e](no.md)`"
    assert relative_links(text) == ["docs/x.md", "fig.png"]
