"""The documentation site: ``mkdocs build --strict`` succeeds (every page, link, generated
reference and API entry resolves), the generated references cover the code, and the committed
benchmark tables are those their results give."""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tools")]
import docs_hooks  # noqa: E402


@pytest.mark.verify
@pytest.mark.skipif(
    importlib.util.find_spec("mkdocs") is None,
    reason="mkdocs is not installed (the docs extra: pip install -e '.[docs]')",
)
def test_mkdocs_build_strict(tmp_path):
    """The whole site builds in strict mode (a warning, e.g. a broken link or an unresolved API
    name, fails it), with the generated pages, the notebooks and the figures in it."""
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    site = tmp_path / "site"
    cmd = [sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(ROOT / "mkdocs.yml")]
    proc = subprocess.run(
        [*cmd, "--site-dir", str(site)],
        cwd=tmp_path,  # mkdocs-jupyter keeps its cache in the working directory
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    config = (site / "reference" / "configuration" / "index.html").read_text()
    assert "bending_stiffness" in config and "capture_threshold" in config
    assert "--grid" in (site / "reference" / "cli" / "index.html").read_text()
    api = (site / "api" / "numerics" / "index.html").read_text()
    assert "flexsat.simulate" in api and "max_steps" in api  # a docstring, rendered
    assert 'id="flexsat.simulate"' in api  # anchors on public paths
    assert "Formatting signatures requires" not in proc.stderr  # ruff (the docs extra) wraps them
    signature = api[api.index('id="flexsat.simulate"') :][:20000]
    assert "sat: Satellite,\n" in re.sub(r"<[^>]+>", "", signature)  # one parameter a line
    for page in ("physics", "numerics", "studies", "interface"):
        html = (site / "api" / page / "index.html").read_text()
        assert not re.findall(r"flexsat\._\w+", html), page  # no private module paths
    for name in ("01_getting_started", "03_monte_carlo", "04_beyond_the_paper"):
        notebook = (site / "notebooks" / name / "index.html").read_text()
        assert "data:image/png;base64" in notebook, name  # its stored figures
    assert "stable: True" in (site / "notebooks" / "01_getting_started" / "index.html").read_text()
    fit = (site / "notebooks" / "02_fit_and_design" / "index.html").read_text()
    assert "standard errors" in fit and "grid optimum" in fit
    model = (site / "model" / "index.html").read_text()
    assert model.count("<math") >= 50  # the equations, rendered as MathML at build time
    assert model.count('class="equation-label">(seed ') >= 15  # each with its seed number
    for page in ("model", "verification", "verification_closed_forms"):
        html = (site / page / "index.html").read_text()
        assert "<math" in html, page
        assert 'class="arithmatex"' not in html and "\\(" not in html, page  # none left raw
    for png in (ROOT / "docs" / "figures").glob("*.png"):
        assert (site / "figures" / png.name).exists(), png.name


def test_equations_render_as_mathml():
    """The docs' LaTeX (arithmatex's marks) becomes MathML: inline in place, a display equation
    with its ``\\tag`` as a label, bold symbols as Unicode bold letters (MathML Core ignores
    mathvariant), and a command the converter does not know fails the build rather than showing
    as text."""
    inline = '<p>with <span class="arithmatex">\\(a &lt; \\mathbf{k}\\)</span></p>'
    out = docs_hooks.render_math(inline)
    assert out.startswith("<p>with <math") and 'display="inline"' in out
    assert "&#x0003C;" in out and "&#x1D424;" in out  # "<" and a bold k
    display = '<div class="arithmatex">\\[V = \\frac{\\mu}{2 r^3} \\tag{seed 2.16}\\]</div>'
    out = docs_hooks.render_math(display)
    assert '<div class="equation"><math' in out and 'display="block"' in out and "<mfrac>" in out
    assert out.endswith('<span class="equation-label">(seed 2.16)</span></div>')
    with pytest.raises(ValueError, match=r"\\undefinedmacro"):
        docs_hooks.render_math('<span class="arithmatex">\\(\\undefinedmacro x\\)</span>')


def test_model_page_writes_the_equations():
    """The model page states its equations in LaTeX (not plain text), each display equation of
    the seed's model numbered with the seed's equation, and names the code that implements
    them by public paths that exist."""
    import flexsat

    text = (ROOT / "docs" / "model.md").read_text()
    displays = re.findall(r"^\$\$\n(.*?)\n\$\$$", text, flags=re.M | re.S)
    assert len(displays) >= 20
    tagged = [d for d in displays if "\\tag{seed " in d]
    assert len(tagged) >= 15
    for tex in displays:
        docs_hooks.mathml(docs_hooks._TAG.sub("", tex), display=True)  # each one parses
    for name in set(re.findall(r"\[`flexsat\.(\w+)`\]\(api/", text)):
        assert hasattr(flexsat, name), name
    assert "V = (mu / 2 r^3)" not in text  # the plain-text form it replaced


def test_docs_extra_pins_the_theme_and_brings_its_tools():
    """The ``docs`` extra pins Material for MkDocs below 10 (it reaches end of life in 2027;
    docs/architecture.md says why flexsat pins rather than migrates) and installs what the
    build needs to wrap signatures (ruff) and render the equations (latex2mathml)."""
    extra = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    docs = {re.split(r"[<>=\[]", spec, maxsplit=1)[0]: spec for spec in extra["docs"]}
    assert "<10" in docs["mkdocs-material"]
    assert "ruff" in docs and "latex2mathml" in docs
    assert "end of life" in (ROOT / "docs" / "architecture.md").read_text()


def test_configuration_reference_covers_the_schema():
    """Every key the configuration parser accepts has a row with its type, default and a
    description (unit, range) in the generated reference."""
    from flexsat._interface import _schema
    from flexsat._studies import _sampling

    page = docs_hooks.config_reference()
    tables = dict(_schema._SCHEMA, montecarlo=dict(_sampling._MC_KEYS))
    for table, keys in tables.items():
        section = page.split(f"## `[{table}]`", 1)[1].split("\n## ", 1)[0]
        for key in keys:
            row = re.search(rf"^\| `{key}` \| (.*?) \| (.*?) \| (.*?) \|$", section, re.M)
            assert row, f"{table}.{key}: no row"
            assert all(cell.strip() for cell in row.groups()), f"{table}.{key}: empty cell"
    # Defaults as the parser applies them (an independent reading of the default TOML).
    assert "| `tip_mass` | number | `5.0` |" in page
    assert "| `saves` | integer >= 2 | `1001` |" in page


def test_annotated_examples_parse():
    """The annotated TOML examples the reference reads are valid configuration tables."""
    from flexsat._physics import _aero, _control, _thermal
    from flexsat._studies import _sampling
    from flexsat.config import parse_config

    text = "\n".join(
        [
            _aero.AERO_TOML_EXAMPLE,
            _thermal.THERMAL_TOML_EXAMPLE,
            _control.CONTROL_TOML_EXAMPLE,
            _sampling.MONTECARLO_TOML_EXAMPLE,
        ]
    )
    cfg = parse_config(tomllib.loads(text))
    assert cfg.montecarlo is not None and cfg.montecarlo.samples == 1000


def test_cli_reference_covers_the_parser():
    """Every command and option of the command line appears in the generated reference."""
    import argparse

    from flexsat._interface._cli._parser import _parser

    page = docs_hooks.cli_reference()
    sub = next(a for a in _parser()._actions if isinstance(a, argparse._SubParsersAction))
    for name, parser in sub.choices.items():
        section = page.split(f"## flexsat {name}\n", 1)[1].split("\n## ", 1)[0]
        for action in parser._actions:
            if isinstance(action, argparse._HelpAction):
                continue  # -h, --help: said once at the top of the page
            for flag in action.option_strings:
                assert flag in section, f"flexsat {name} {flag}"


def test_api_pages_list_every_public_name():
    """The API pages list every public name of ``flexsat`` but the ``io`` module itself, each
    once, under its public path (``::: flexsat.NAME``, never a private module's), the model's
    page opening with ``Satellite`` and the simulation page with ``simulate``."""
    import flexsat

    listed = [
        name
        for _, _, sections in docs_hooks.API_PAGES.values()
        for _, names in sections
        for name in names
    ]
    public = sorted(name for name, (_, attr) in flexsat._PUBLIC.items() if attr is not None)
    assert sorted(listed) == public  # each public name once, and nothing else
    text = "".join(docs_hooks.api_page(*spec) for spec in docs_hooks.API_PAGES.values())
    entries = re.findall(r"^::: (\S+)$", text, flags=re.M)
    assert entries == [f"flexsat.{name}" for name in listed]
    assert docs_hooks.API_PAGES["api/physics.md"][2][0][1][:3] == ["Satellite", "Booms", "Hub"]
    assert docs_hooks.API_PAGES["api/numerics.md"][2][0][1][0] == "simulate"


def test_public_docstrings_name_no_private_paths():
    """What the API pages render (the docstrings of the public names and of their public
    members) names no private module or function (``flexsat._numerics...``, ``_progress``)."""
    import inspect

    import flexsat

    private = re.compile(r"(?<![\w.])_[a-z]\w*|flexsat\._\w+")
    found = {}
    for name, (_, attr) in flexsat._PUBLIC.items():
        if attr is None:
            continue
        obj = getattr(flexsat, name)
        docs = {name: inspect.getdoc(obj) if callable(obj) else ""}
        if inspect.isclass(obj):
            for key, member in vars(obj).items():
                if not key.startswith("_") and (callable(member) or isinstance(member, property)):
                    docs[f"{name}.{key}"] = inspect.getdoc(member)
        for where, doc in docs.items():
            hits = sorted(set(private.findall(doc or "")))
            if hits:
                found[where] = hits
    assert not found, found


def test_benchmark_tables_are_current():
    """The tables between markers in docs/benchmarks.md are those ``python -m benchmarks
    tables`` renders from benchmarks/results."""
    from benchmarks.readme_tables import PAGE, render

    text = PAGE.read_text(encoding="utf-8")
    assert "<!-- table:solvers -->" in text
    assert render(text) == text
