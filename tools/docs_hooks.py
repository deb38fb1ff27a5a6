"""mkdocs hooks: the documentation pages generated from the code at build time.

``mkdocs.yml`` names this file under ``hooks:``. On every build it adds these pages (they are
not files in ``docs/``):

- ``reference/configuration.md``: every key of every TOML table, from the schema
  (``flexsat._interface._schema._SCHEMA`` and the ``[montecarlo]`` keys of ``flexsat._studies._sampling``)
  with its type, default, and the unit and range stated in the annotated configuration texts
  (``flexsat config --default`` and the tables' examples) or beside the models' defaults;
- ``reference/cli.md``: every command and option of the ``flexsat`` command line, from its
  argparse parser;
- ``api/*.md``: one page per layer listing every public name of ``flexsat`` (``flexsat._PUBLIC``)
  for mkdocstrings, which renders the docstrings.

Run ``python tools/docs_hooks.py DIR`` to write the generated pages into DIR to read them.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # mkdocs loads this file by path; flexsat is the checkout's
    sys.path.insert(0, str(ROOT))

CONFIG_PAGE = "reference/configuration.md"
CLI_PAGE = "reference/cli.md"

# API pages: page -> (title, introduction, sections); each section a title and the public names
# of ``flexsat`` (``flexsat._PUBLIC``) it documents, in the order a user reaches for them. Every
# public name but the ``io`` module is on exactly one page (tests/test_docs.py).
API_PAGES = {
    "api/physics.md": (
        "The model",
        "The satellite, its orbit and start, the loads and control laws beside gravity, and the "
        "pure JAX functions of the model (equinox Modules in, arrays out).",
        [
            ("Satellite, orbit and start", [
                "Satellite", "Booms", "Hub", "Orbit", "InitialConditions", "ORIENTATIONS",
                "MODE_SHAPES", "EARTH_MU", "EARTH_RADIUS",
            ]),
            ("Loads and control laws", [
                "ThermalBending", "AeroLoad", "ExponentialAtmosphere", "TabulatedAtmosphere",
                "RateDamping", "BiasWheel", "MagneticDamper", "TiltedDipole", "AbstractLoad",
                "AbstractTorqueLaw", "Load", "NoTorque",
            ]),
            ("Observables and attitude", [
                "observables", "OBSERVABLES", "tip_positions", "angles_from_dcm",
                "dcm_from_angles", "dcm_from_quat", "quat_from_angles",
            ]),
            ("Coefficients and equations of motion", [
                "coefficients", "Coefficients", "modal_integrals", "ModalIntegrals",
                "cantilever_frequencies", "damping_ratio", "mass_matrix", "forces",
                "solve_accelerations", "vector_field", "energies", "jacobi_integral",
                "inertia_tensor", "Params", "State", "split_state", "initial_state",
                "boom_geometry",
            ]),
            ("Mode shapes", ["mode_functions", "beam_roots", "frequency_function"]),
            ("Load functions", [
                "thermal_bending", "illumination", "annual_sun_direction", "aero_load",
                "aero_forces", "rate_damping",
            ]),
            ("Errors", ["PrecisionError"]),
        ],
    ),
    "api/numerics.md": (
        "Simulation and linear models",
        "Integration (`simulate`, the checked entry point; `solve`, the pure core under `jit`, "
        "`grad` and `vmap`), solver settings, natural modes, equilibria and linear models, the "
        "parameter registry.",
        [
            ("Simulation", [
                "simulate", "Trajectory", "SolverSettings", "SOLVERS", "IntegrationError",
                "solve",
            ]),
            ("Modes and linear models", [
                "modes", "Modes", "linearize", "linear_model", "LinearModel", "equilibrium",
                "Equilibrium", "state_matrix",
            ]),
            ("Parameters", ["PHYSICAL_PARAMETERS", "PARAMETER_NAMES"]),
        ],
    ),
    "api/studies.md": (
        "Studies",
        "Identification, design, sensitivities, Monte Carlo dispersion studies and stability maps.",
        [
            ("Identification (fit)", [
                "fit", "FitResult", "observations", "observations_from_dataset", "Observations",
                "misfit",
            ]),
            ("Design", [
                "design", "DesignResult", "design_problem", "DesignProblem", "evaluate_design",
                "DESIGN_VARIABLES", "OBJECTIVES",
            ]),
            ("Sensitivities", [
                "sensitivity", "Sensitivity", "SENSITIVITY_OUTPUTS", "natural_frequencies",
                "rms_pointing",
            ]),
            ("Monte Carlo", [
                "monte_carlo", "MonteCarloSettings", "Dispersion", "open_monte_carlo",
                "summarize_monte_carlo", "monte_carlo_report", "draw_samples", "RESULT_CODES",
            ]),
            ("Stability maps", ["stability_map", "StabilityMap"]),
        ],
    ),
    "api/interface.md": (
        "Figures",
        "The figures of the studies (the command line writes them; `flexsat.io` reads and "
        "writes the results files, see [Output files](../outputs.md)).",
        [("Figures", ["plot_monte_carlo", "plot_stability"])],
    ),
}

GENERATED = (CONFIG_PAGE, CLI_PAGE, *API_PAGES)

# Folders of the repository served in the site at the same path (the notebooks, rendered with
# their stored outputs by mkdocs-jupyter; the tests, as source files the verification page links).
MOUNTED = {"notebooks": "*.ipynb", "tests": "**/test_*.py"}


def mounted_files() -> list[str]:
    """The repository files served in the site, as paths relative to the repository root."""
    out = []
    for folder, pattern in MOUNTED.items():
        out += sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / folder).glob(pattern))
    return out


def resolves(link: str) -> bool:
    """Whether a path relative to docs/ names a page or file of the built site."""
    import posixpath

    path = posixpath.normpath(link)
    return (ROOT / "docs" / path).exists() or path in GENERATED or path in mounted_files()


_KIND_TEXT = {
    "number": "number",
    "vector": "list of numbers",
    "number_or_vector": "number or list of numbers",
    "int": "integer",
    "str": "string",
    "str_list": "list of strings",
    "bounds": "table {name = [lower, upper]}",
    "bool": "boolean",
    "matrix": "list of rows of numbers",
}

_TABLE_TEXT = {
    "hub": "The rigid hub.",
    "booms": "The two booms (identical) and their tip masses.",
    "orbit": "The Keplerian orbit; the orientation angles only serve the environment models.",
    "attitude": "The nominal attitude and the initial conditions.",
    "simulation": "Run length, output times and the integrator.",
    "design": "Optional: `flexsat design` (gradient-based boom sizing). See "
    "[Design](../studies/design.md).",
    "aero": "Optional: aerodynamic torque and boom drag. See "
    "[Aerodynamic torque](../beyond/aero.md).",
    "thermal": "Optional: solar thermal bending of the booms. See "
    "[Thermal bending](../beyond/thermal.md).",
    "control": "Optional: rate damping, a bias wheel, a magnetic damper. See "
    "[Active damping](../beyond/control.md).",
    "montecarlo": "Optional: a Monte Carlo dispersion study (`flexsat montecarlo`). See "
    "[Monte Carlo](../studies/montecarlo.md).",
}

_KEY_LINE = re.compile(r"^#?\s*([A-Za-z_][A-Za-z0-9_]*)\s*=\s*(.*?)\s*(?:#\s*(.*))?$")


def toml_comments(text: str) -> dict[str, dict[str, str]]:
    """table -> key -> the comment beside the key in an annotated TOML text (commented-out keys
    included; a comment-only line indented under a key continues that key's comment)."""
    out: dict[str, dict[str, str]] = {}
    table, last = None, None
    for line in text.splitlines():
        head = re.match(r"^\[([A-Za-z_.]+)\]", line)
        if head:
            table, last = head.group(1), None
            out.setdefault(table, {})
            continue
        if table is None:
            continue
        cont = re.match(r"^#\s{8,}#\s*(.*)$", line)
        if cont and last is not None:
            out[table][last] += " " + cont.group(1).strip()
            continue
        m = _KEY_LINE.match(line)
        if m and (not line.startswith("#") or m.group(3)):
            key, comment = m.group(1), (m.group(3) or "").strip()
            out[table][key] = comment
            last = key
        else:
            last = None
    return out


def _value(v) -> str:
    if v is None:
        return "none (optional)"
    if isinstance(v, bool):
        return "`true`" if v else "`false`"
    if isinstance(v, str):
        return f'`"{v}"`'
    if isinstance(v, float) and math.isfinite(v) and v != 0 and not 1e-3 <= abs(v) < 1e6:
        return f"`{v:.10g}`"
    if isinstance(v, dict):
        return "`{" + ", ".join(f"{k} = {list(b)}" for k, b in v.items()) + "}`"
    return f"`{v}`"


def _cell(text: str) -> str:
    return text.replace("|", "\\|").strip()


def config_reference() -> str:
    """The configuration reference page (Markdown)."""
    from flexsat._interface import _schema
    from flexsat._physics import _aero, _control, _thermal
    from flexsat._studies import _sampling

    comments = toml_comments(_schema.DEFAULT_TOML)
    for example in (
        _schema.DESIGN_TOML_EXAMPLE,
        _control.CONTROL_TOML_EXAMPLE,
        _aero.AERO_TOML_EXAMPLE,
        _thermal.THERMAL_TOML_EXAMPLE,
        _sampling.MONTECARLO_TOML_EXAMPLE,
    ):
        comments.update(toml_comments(example))
    defaults = {table: dict(body) for table, body in _schema._DEFAULTS.items()}
    defaults["design"] = toml_comments_values(_schema.DESIGN_TOML_EXAMPLE).get("design", {})
    defaults["control"] = toml_comments_values(_control.CONTROL_TOML_EXAMPLE).get("control", {})
    defaults["aero"] = dict(_aero.DEFAULTS)
    defaults["thermal"] = dict(_thermal.DEFAULTS)
    schema = {table: dict(kinds) for table, kinds in _schema._SCHEMA.items()}
    schema["montecarlo"] = {k: kind for k, (kind, _) in _sampling._MC_KEYS.items()}
    defaults["montecarlo"] = {k: d for k, (_, d) in _sampling._MC_KEYS.items()}
    int_min = dict(_schema._INT_MIN)
    int_min.update({f"montecarlo.{k}": v for k, v in _sampling._INT_MIN.items()})
    int_max = {f"montecarlo.{k}": v for k, v in _sampling._INT_MAX.items()}

    out = [
        "# Configuration reference",
        "",
        "<!-- Generated at build time by tools/docs_hooks.py from flexsat/_interface/_schema.py; "
        "do not edit. -->",
        "",
        "A configuration is a TOML file of the tables below, in SI units (kg, m, s, N m^2) and "
        "radians. Every key is optional: a key not given takes its default, and the optional "
        "tables are off unless given. `flexsat config --default` prints the default with "
        "comments; `flexsat config FILE` checks a file and prints it in full. A wrong key, type "
        "or value is refused with one line naming the field and its allowed range.",
        "",
        "This page is generated from the configuration's schema: the key names and types are "
        "the ones the parser checks, the defaults the ones it applies. The `[design]` "
        "table's values are those of an example (`flexsat.config.DESIGN_TOML_EXAMPLE`).",
        "",
    ]
    for table, kinds in schema.items():
        out += [f"## `[{table}]`", "", _TABLE_TEXT.get(table, ""), ""]
        out += ["| key | type | default | unit, range and meaning |", "| --- | --- | --- | --- |"]
        for key, kind in kinds.items():
            kind_text = _KIND_TEXT.get(kind, kind)
            name = f"{table}.{key}"
            if name in int_min:
                kind_text = f"integer >= {int_min[name]}"
            if name in int_max:
                kind_text += f", <= {int_max[name]:,}"
            if key in defaults.get(table, {}):
                value = defaults[table][key]
                default = _value(value)
                if table == "design":
                    default += " *example*"
            elif table == "simulation" and key == "duration":
                default = "none (give `orbits` or `duration`)"
            else:
                default = "none (optional)"
            note = comments.get(table, {}).get(key, "")
            out.append(f"| `{key}` | {kind_text} | {_cell(default)} | {_cell(note)} |")
        out.append("")
        if table == "montecarlo":
            out += _montecarlo_dispersions(_sampling)
    return "\n".join(out) + "\n"


def toml_comments_values(text: str) -> dict:
    """The values of an annotated TOML example (commented-out keys excluded)."""
    import tomllib

    return tomllib.loads(text)


def _montecarlo_dispersions(sampling) -> list[str]:
    out = [
        "### `[montecarlo.dispersions]`",
        "",
        "One entry per dispersed quantity: its TOML path as the key (quoted, e.g. "
        '`"booms.tip_mass"`), and a table `{distribution = ..., ...}` with the distribution\'s '
        "parameters (absolute values). A vector path disperses each component.",
        "",
        "| distribution | parameters | optional |",
        "| --- | --- | --- |",
    ]
    for name, (required, optional) in sampling._DIST_PARAMS.items():
        req = ", ".join(f"`{p}`" for p in required)
        opt = ", ".join(f"`{p}`" for p in optional) or "-"
        out.append(f"| `{name}` | {req} | {opt} |")
    out += ["", "The paths that can be dispersed:", ""]
    out.append(", ".join(f"`{p}`" for p in sampling.DISPERSIBLE))
    out.append("")
    return out


def _fixed_width(prog):
    return argparse.HelpFormatter(prog, width=90)


def cli_reference() -> str:
    """The command-line reference page (Markdown), from ``flexsat.cli``'s parser."""
    from flexsat._interface._cli._exit_status import EPILOG
    from flexsat._interface._cli._parser import _parser

    parser = _parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    helps = {a.dest: a.help for a in sub._choices_actions}
    out = [
        "# Command-line reference",
        "",
        "<!-- Generated at build time by tools/docs_hooks.py from "
        "flexsat/_interface/_cli/_parser.py; do not edit. -->",
        "",
        f"`flexsat COMMAND ...`: {parser.description} `flexsat --version` prints the version; "
        "`flexsat COMMAND --help` prints a command's options.",
        "",
        f"Exit status: {EPILOG.removeprefix('exit status: ')}.",
        "",
        "| command | what it does |",
        "| --- | --- |",
    ]
    for name in sub.choices:
        out.append(f"| [`{name}`](#flexsat-{name}) | {_cell(helps.get(name) or '')} |")
    out.append("")
    for name, p in sub.choices.items():
        p.formatter_class = _fixed_width
        usage = "\n".join(
            line.removeprefix("       ") for line in p.format_usage().splitlines()
        ).removeprefix("usage: ")
        out += [f"## flexsat {name}", "", (helps.get(name) or "").capitalize() + ".", ""]
        out += ["```text", usage, "```", ""]
        out += ["| argument | default | meaning |", "| --- | --- | --- |"]
        for action in p._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            if action.option_strings:
                flags = ", ".join(action.option_strings)
                if action.nargs != 0 and not isinstance(action, argparse.BooleanOptionalAction):
                    flags += " " + (action.metavar or action.dest.upper())
            else:
                flags = action.dest.upper() + (" (optional)" if action.nargs == "?" else "")
            meaning = action.help or ""
            if action.choices:
                meaning += (" " if meaning else "") + "one of " + ", ".join(action.choices)
            if action.required and action.option_strings:
                meaning += " (required)"
            if action.default is None or action.default is False or action.nargs == 0:
                default = "-"
            else:
                default = f"`{action.default}`"
            out.append(f"| `{_cell(flags)}` | {_cell(default)} | {_cell(meaning)} |")
        out.append("")
    return "\n".join(out) + "\n"


def api_page(title: str, intro: str, sections) -> str:
    """An API page: a section per group of public names, an mkdocstrings entry per name, each
    under its public path ``flexsat.NAME`` (the anchor and heading users see)."""
    out = [f"# {title}", "", intro, ""]
    for section, names in sections:
        out += [f"## {section}", ""]
        for name in names:
            out += [f"::: flexsat.{name}", "    options:", "      heading_level: 3", ""]
    return "\n".join(out) + "\n"


def pages() -> dict[str, str]:
    """Every generated page: path under docs/ -> Markdown."""
    out = {CONFIG_PAGE: config_reference(), CLI_PAGE: cli_reference()}
    for page, spec in API_PAGES.items():
        out[page] = api_page(*spec)
    return out


def tests_list() -> str:
    """A Markdown list of the test files, each linked, with its docstring's first line."""
    import ast

    out = []
    for path in mounted_files():
        if not path.startswith("tests/"):
            continue
        doc = ast.get_docstring(ast.parse((ROOT / path).read_text(encoding="utf-8"))) or ""
        first = " ".join(doc.split("\n\n")[0].split())
        out.append(f"- [`{path}`]({path}): {first}")
    return "\n".join(out)


def on_files(files, config):
    """mkdocs hook: add the generated pages and the mounted repository files to the build (before
    mkdocs-jupyter looks for notebooks among the files: hence the priority)."""
    from mkdocs.structure.files import File

    for path, text in pages().items():
        files.append(File.generated(config, path, content=text))
    for path in mounted_files():
        files.append(File(path, str(ROOT), config["site_dir"], config["use_directory_urls"]))
    return files


on_files.mkdocs_priority = 100  # what mkdocs.plugins.event_priority(100) sets


# The equations: pymdownx.arithmatex (generic mode) marks ``$...$`` and ``$$...$$`` in the
# Markdown; this hook turns its marks into MathML with latex2mathml at build time, so that the
# site shows rendered mathematics offline (no JavaScript, no fonts, no network; every current
# browser renders MathML). A display equation may end with ``\\tag{...}``: its label, set
# right of the equation as a paper would (the seed's equation number, say).
_INLINE_MATH = re.compile(r'<span class="arithmatex">\\\((.*?)\\\)</span>', re.S)
_DISPLAY_MATH = re.compile(r'<div class="arithmatex">\\\[(.*?)\\\]</div>', re.S)
_TAG = re.compile(r"\\tag\{([^{}]*)\}")


def mathml(tex: str, display: bool) -> str:
    """MathML markup of one LaTeX formula (a ``ValueError`` naming the formula if it does not
    parse, which fails the strict build)."""
    import html

    from latex2mathml.converter import convert

    tex = html.unescape(tex).strip()
    try:
        out = convert(tex, display="block" if display else "inline")
    except Exception as error:  # latex2mathml raises its own exception types
        raise ValueError(f"cannot render the formula {tex!r}: {error}") from error
    unknown = re.findall(r">(\\[A-Za-z]+)<", out)  # a command latex2mathml passed through as text
    if unknown:
        raise ValueError(f"cannot render {', '.join(unknown)} in the formula {tex!r}")
    return _VARIANT.sub(_bold_letters, out)


# Browsers render MathML Core, which ignores mathvariant="bold" on a letter: the bold letters
# (\\mathbf, \\boldsymbol) are written as Unicode's mathematical bold alphanumerics instead.
_BOLD_BASES = {  # mathvariant -> (A, a, Greek capital Alpha, Greek small alpha) code points
    "bold": (0x1D400, 0x1D41A, 0x1D6A8, 0x1D6C2),
    "bold-italic": (0x1D468, 0x1D482, 0x1D71C, 0x1D736),
}
_VARIANT = re.compile(r'<mi mathvariant="(bold|bold-italic)">([^<]*)</mi>')


def _bold_letters(match) -> str:
    import html

    big, small, greek_big, greek_small = _BOLD_BASES[match.group(1)]
    out = []
    for char in html.unescape(match.group(2)):
        c = ord(char)
        if "A" <= char <= "Z":
            c = big + c - ord("A")
        elif "a" <= char <= "z":
            c = small + c - ord("a")
        elif 0x391 <= c <= 0x3A9:
            c = greek_big + c - 0x391
        elif 0x3B1 <= c <= 0x3C9:
            c = greek_small + c - 0x3B1
        out.append(f"&#x{c:05X};")
    return f"<mi>{''.join(out)}</mi>"


def render_math(page_html: str) -> str:
    """The page with arithmatex's marks replaced by MathML: inline formulas in place, display
    formulas as ``<div class="equation">`` with their ``\\tag`` label beside them."""
    import html

    def display(match):
        tex = match.group(1)
        tags = _TAG.findall(tex)
        body = mathml(_TAG.sub("", tex), display=True)
        label = f'<span class="equation-label">({html.escape(tags[0])})</span>' if tags else ""
        return f'<div class="equation">{body}{label}</div>'

    page_html = _DISPLAY_MATH.sub(display, page_html)
    return _INLINE_MATH.sub(lambda m: mathml(m.group(1), display=False), page_html)


def on_page_content(html, page, config, files):
    """mkdocs hook: render the page's equations (``render_math``)."""
    return render_math(html)


def on_page_markdown(markdown, page, config, files):
    """mkdocs hook: fill the ``<!-- list:tests -->`` marker with the list of test files."""
    return markdown.replace("<!-- list:tests -->", tests_list())


if __name__ == "__main__":
    target = Path(sys.argv[1] if len(sys.argv) > 1 else "generated-docs")
    for path, text in pages().items():
        (target / path).parent.mkdir(parents=True, exist_ok=True)
        (target / path).write_text(text, encoding="utf-8")
        print(target / path)
