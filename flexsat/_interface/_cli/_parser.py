"""The command line's arguments: the parser of ``flexsat`` and of its subcommands, the global
flags, their help screens, and the progress policy (whether a command shows progress on stderr).

Each subcommand's help says what it does and what it writes, shows every option's default (the
parser's own value, or in words where that is None) and unit, and ends with example command
lines. The help of ``fit`` lists the parameters it can estimate and that of ``design`` the
``[design]`` keys with their defaults: both are read, when the help is shown, from their single
homes (the parameter registry, ``design_problem``'s and ``design``'s signatures, the annotated
``DESIGN_TOML_EXAMPLE``), as source text, so that ``flexsat COMMAND --help`` imports no JAX.
"""

from __future__ import annotations

import argparse
import ast
import os
import textwrap
from pathlib import Path

from ..._numerics._progress import stderr_is_terminal  # no JAX: sys and time only
from .._default_toml import DESIGN_TOML_EXAMPLE  # no JAX: the text alone
from ._exit_status import EPILOG

_WIDTH = 78  # of the descriptions and epilogs, which the help prints as written here
_PACKAGE = Path(__file__).resolve().parents[2]  # flexsat/
_TOML_DEFAULT = "the built-in one: `flexsat config --default`"


class _HelpFormatter(argparse.RawDescriptionHelpFormatter, argparse.ArgumentDefaultsHelpFormatter):
    """Descriptions and epilogs as written (their example lines kept), and each option's default
    after its help, except for flags and None defaults, whose meaning only the help can say (it
    says it: ``(default: ...)``)."""

    def _get_help_string(self, action):
        help_text = action.help or ""
        default = action.default
        if default is None or default is False or default is argparse.SUPPRESS:
            return help_text
        if action.nargs == 0 or "(default" in help_text:
            return help_text
        return super()._get_help_string(action)


class _Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose epilog may start with text built only when its help is shown
    (`epilog_head`, a function returning it): reading the sources it comes from costs a
    command's start-up otherwise."""

    def __init__(self, *args, epilog_head=None, **kwargs):
        kwargs.setdefault("formatter_class", _HelpFormatter)
        super().__init__(*args, **kwargs)
        self._epilog_head = epilog_head

    def format_help(self) -> str:
        if self._epilog_head is not None:
            head, self._epilog_head = self._epilog_head(), None
            self.epilog = head + ("\n\n" + self.epilog if self.epilog else "")
        return super().format_help()


def _paragraphs(*texts: str) -> str:
    return "\n\n".join(textwrap.fill(" ".join(t.split()), _WIDTH) for t in texts)


def _command(sub, name: str, summary: str, description, examples, epilog_head=None):
    """A subcommand's parser: `summary` for ``flexsat --help``'s list, `description` (one
    paragraph or a tuple of them) and `examples` (command lines) for ``flexsat NAME --help``."""
    texts = (description,) if isinstance(description, str) else description
    return sub.add_parser(
        name,
        help=summary,
        description=_paragraphs(*texts),
        epilog="examples:\n" + "\n".join("  " + line for line in examples),
        epilog_head=epilog_head,
    )


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="flexsat",
        description="Gravity-gradient satellite with two flexible booms (Kharitonova 1966).",
        epilog=_paragraphs(
            "flexsat COMMAND --help: what a command does and writes, its options with their "
            "defaults and units, and examples.",
            EPILOG,
        ),
    )
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    _add_global_flags(parser)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    _add_model_parsers(sub)
    _add_study_parsers(sub)
    _add_montecarlo_parsers(sub)
    _add_stability_parser(sub)
    return parser


def _add_model_parsers(sub) -> None:
    p = _command(
        sub,
        "simulate",
        "integrate the motion and write results (.nc) and a plot",
        "Integrate the coupled attitude and boom-bending motion of the configured satellite over "
        "the run of its [simulation] table (orbits or duration, saves, solver, tolerances). "
        "Writes the results (netCDF-4: attitude angles and rates, modal coordinates, tip "
        "deflections, inertial position, velocity and quaternion; see docs/outputs.md) and a "
        "figure of the libration, the tip deflections and the drift of the Jacobi integral; "
        "prints a summary.",
        [
            "flexsat simulate                  # the built-in default satellite",
            "flexsat simulate sat.toml --out run.nc --plot run.png",
        ],
    )
    p.add_argument("config", nargs="?", help=f"TOML configuration (default: {_TOML_DEFAULT})")
    p.add_argument("--out", default="flexsat_results.nc", help="results file (netCDF-4)")
    p.add_argument("--plot", default="flexsat_results.png", help="figure file (PNG)")
    p.add_argument("--no-plot", action="store_true", help="do not write the figure")
    _add_progress_flag(p)

    p = _command(
        sub,
        "modes",
        "equilibrium, natural frequencies, damping and stability",
        "Find the relative equilibrium of the configured satellite and the natural modes of the "
        "motion linearised about it: frequencies (rad/s and per orbital rate n), damping "
        "ratios, mode labels, the equilibrium tip deflection and whether the equilibrium is "
        "stable (closed loop with a [control] table; the environment loads are left out). "
        "Prints a table, or JSON; writes a bar chart only with --plot.",
        ["flexsat modes sat.toml", "flexsat modes sat.toml --json --plot modes.png"],
    )
    p.add_argument("config", nargs="?", help=f"TOML configuration (default: {_TOML_DEFAULT})")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--plot", default=None, help="also write a bar chart of the modes (PNG) (default: none)"
    )

    p = _command(
        sub,
        "linearize",
        "export the linear model (A, B, C, D; M, D_damping, K; modes) for control design",
        "Linearise the motion about the relative equilibrium and write the model for control "
        "design: the state-space A, B, C, D (states: the small attitude angles, the modal "
        "coordinates and their rates; inputs: three body torques and the [control] law's inputs; "
        "outputs: pitch, yaw, roll and six tip deflections; D the zero feedthrough); the mass, "
        "damping and stiffness matrices M, D_damping, K; the natural modes and the mode shapes "
        "along the boom. The format follows --out's suffix: .npz, .mat (needs scipy) or .json. "
        "Prints the model's sizes and stability.",
        [
            "flexsat linearize sat.toml --out sat_linear.mat",
            "flexsat linearize sat.toml --out sat_linear.json --grid 51",
        ],
    )
    p.add_argument("config", nargs="?", help=f"TOML configuration (default: {_TOML_DEFAULT})")
    p.add_argument(
        "--out", default="flexsat_linear.npz", help="model file: .npz, .mat (scipy) or .json"
    )
    p.add_argument(
        "--grid",
        type=int,
        default=21,
        help="number of points of s/L (0 at the root, 1 at the tip) at which the mode shapes "
        "are written (>= 2)",
    )

    p = _command(
        sub,
        "plot",
        "plot a results file, or compare several",
        "Draw the figure of a results file written by `flexsat simulate` (libration, tip "
        "deflections, Jacobi drift), or overlay several runs with their differences from the "
        "first. Writes one PNG.",
        ["flexsat plot run.nc", "flexsat plot run.nc stiff.nc --out compare.png --interpolate"],
    )
    p.add_argument(
        "results",
        nargs="+",
        help="results files written by `flexsat simulate` (two or more: "
        "overlaid, with their differences from the first)",
    )
    p.add_argument(
        "--out",
        default=None,
        help="figure file (default: the first results name, .png; for several, NAME_compare.png)",
    )
    p.add_argument(
        "--interpolate",
        action="store_true",
        help="compare runs saved at different times on the first run's times (linear)",
    )

    p = _command(
        sub,
        "config",
        "print a configuration",
        "Check a configuration file and print it in full, every key the file leaves out filled "
        "in with its default; or print the built-in default configuration, with a comment on "
        "each key (unit, range, meaning). Writes nothing.",
        ["flexsat config --default > sat.toml", "flexsat config sat.toml"],
    )
    p.add_argument(
        "config",
        nargs="?",
        help="TOML configuration to check and print in full (default: none: print the "
        "built-in default, as --default)",
    )
    p.add_argument("--default", action="store_true", help="print the built-in default (commented)")


def _add_study_parsers(sub) -> None:
    p = _command(
        sub,
        "fit",
        "estimate parameters from a results-format data file",
        (
            "Estimate model parameters from observed time series by weighted least squares, "
            "differentiating through the whole solve (L-BFGS or Adam), optionally over a "
            "growing time window (--stages). The configuration is the model and the initial "
            "guess. Prints the estimates with their standard errors (Gauss-Newton) beside the "
            "guesses; writes the results (JSON) and a before/after figure.",
        ),
        [
            "flexsat fit guess.toml run.nc --params tip_mass",
            "flexsat fit guess.toml run.nc --params bending_stiffness,log_decrement "
            "--stages 0.1,1",
        ],
        epilog_head=_fit_parameters_text,
    )
    p.add_argument("config", help="TOML configuration: the model and the initial guess")
    p.add_argument("data", help="observations in the results format of `flexsat simulate` (.nc)")
    p.add_argument(
        "--params",
        required=True,
        help="comma-separated parameters to estimate, e.g. log_decrement,tip_mass (listed below)",
    )
    p.add_argument(
        "--variables",
        default=None,
        help="comma-separated observed variables to fit: pitch, yaw, roll, omega, "
        "tip_deflection, modal_q, modal_qdot (default: every one of them in the data file)",
    )
    p.add_argument(
        "--optimizer",
        default="lbfgs",
        choices=["lbfgs", "adam"],
        help="lbfgs: L-BFGS with a line search; adam: Adam, with --learning-rate",
    )
    p.add_argument(
        "--learning-rate",
        type=float,
        default=0.05,
        help="Adam's step, dimensionless: in the optimizer's transformed space, about the "
        "relative step of a positive parameter (with --optimizer adam)",
    )
    p.add_argument("--max-steps", type=int, default=100, help="optimizer iterations per stage")
    p.add_argument(
        "--stages",
        default="1",
        help="staged time window: increasing fractions of the record, ending at 1, each fit "
        "starting the next, e.g. 0.1,0.3,1 (1: the whole record at once)",
    )
    p.add_argument(
        "--sigma",
        type=float,
        default=None,
        help="noise standard deviation of every observed variable, in that variable's unit: "
        "rad (pitch, yaw, roll), rad/s (omega), m (tip_deflection, modal_q), m/s (modal_qdot) "
        "(default: for each group of variables, the RMS of its data, so that each group "
        "weighs about equally)",
    )
    p.add_argument("--out", default="flexsat_fit.json", help="results (JSON)")
    p.add_argument("--plot", default="flexsat_fit.png", help="before/after figure (PNG)")
    p.add_argument("--no-plot", action="store_true", help="do not write the figure")

    p = _command(
        sub,
        "design",
        "gradient-based boom sizing ([design] table of the config)",
        "Size the booms by gradient-based optimization: minimize the [design] table's objective "
        "over a run, under its mass budget and bending-frequency constraint and within its "
        "bounds (an augmented Lagrangian; L-BFGS or Adam). Prints the initial and optimal "
        "design, the constraints with their multipliers and what is active; writes the results "
        "(JSON), a convergence figure and a before/after libration figure.",
        [
            "flexsat design sat.toml",
            "flexsat design sat.toml --out design.json --plot convergence.png "
            "--libration-plot libration.png",
        ],
        epilog_head=_design_keys_text,
    )
    p.add_argument("config", help="TOML configuration with a [design] table (keys below)")
    p.add_argument("--out", default="flexsat_design.json", help="results (JSON)")
    p.add_argument("--plot", default="flexsat_design.png", help="convergence figure (PNG)")
    p.add_argument(
        "--libration-plot",
        default="flexsat_design_libration.png",
        help="before/after libration figure (PNG)",
    )
    p.add_argument("--no-plot", action="store_true", help="do not write the figures")

    p = _command(
        sub,
        "sensitivity",
        "ranked sensitivities of outputs to all parameters",
        "Differentiate outputs of the model (its natural frequencies, the equilibrium tip "
        "deflection, the RMS pointing error over the [simulation] run, at most 201 saves) with "
        "respect to every physical parameter of the satellite and orbit; print them raw (dy/dp, "
        "SI) and normalized (d ln y / d ln p), ranked by one output, or as JSON; writes a bar "
        "chart.",
        [
            "flexsat sensitivity sat.toml",
            "flexsat sensitivity sat.toml --outputs frequencies --rank 'frequency[4]' --json",
        ],
    )
    p.add_argument("config", nargs="?", help=f"TOML configuration (default: {_TOML_DEFAULT})")
    p.add_argument(
        "--outputs",
        default="frequencies,tip_deflection,rms_pointing",
        help="comma-separated outputs: frequencies (rad/s), tip_deflection (m), "
        "rms_pointing (rad)",
    )
    p.add_argument(
        "--rank",
        default=None,
        help="output to rank by: frequency[k] (k from 1, as the modes table), "
        "tip_deflection[x1], rms_pointing (default: the first bending frequency)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", default="flexsat_sensitivity.png", help="bar chart (PNG)")
    p.add_argument("--no-plot", action="store_true", help="do not write the figure")


def _add_global_flags(parser) -> None:
    parser.add_argument(
        "--quiet",
        action="store_true",
        help="no progress on stderr (errors and warnings still print)",
    )
    parser.add_argument(
        "--verbose",
        action="store_true",
        help="also print the solver's statistics (steps, accepted, rejected, result) and the "
        "compilation cache's hits",
    )
    parser.add_argument(
        "--no-cache",
        action="store_true",
        help="do not use the persistent compilation cache (also FLEXSAT_CACHE=0; its folder: "
        "FLEXSAT_CACHE_DIR, default ~/.cache/flexsat)",
    )


def _add_progress_flag(p) -> None:
    p.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="show a progress bar (default: when stderr is a terminal)",
    )


def _add_stability_parser(sub) -> None:
    p = _command(
        sub,
        "stability",
        "stability map over a grid of two parameters",
        "Linearise the motion about the relative equilibrium at every point of a grid of two "
        "parameters (vmapped) and map where it is stable, with the damping ratio of the "
        "least-damped mode; points that no satellite of this kind can have are masked and "
        "counted. Writes the grid (.nc or .json) and a map figure.",
        [
            "flexsat stability sat.toml --grid k1=-1:1:41 --grid k3=-1:1:41",
            "flexsat stability sat.toml --grid length=5:25:21 --grid tip_mass=0.5:10:20:log "
            "--out map.json",
        ],
    )
    p.add_argument("config", nargs="?", help=f"TOML configuration (default: {_TOML_DEFAULT})")
    p.add_argument(
        "--grid",
        action="append",
        required=True,
        help="NAME=lo:hi:n (or NAME=lo:hi:n:log), twice; lo and hi in NAME's SI unit; NAME: "
        "k1 = (I2 - I3)/I1, k3 = (I2 - I1)/I3 (dimensionless), a scalar model parameter or "
        "one entry of a vector one (bending_stiffness, hub_inertia[0], ...: the parameters of "
        "`flexsat fit --help` but the initial_ ones) or control.rate_gain, "
        "control.wheel_momentum",
    )
    p.add_argument("--out", default="flexsat_stability.nc", help="grid file (.nc, or .json)")
    p.add_argument("--plot", default="flexsat_stability.png", help="map figure (PNG)")
    p.add_argument("--no-plot", action="store_true", help="do not write the figure")
    p.add_argument(
        "--tol",
        type=float,
        default=1e-6,
        help="stable where max Re(lambda) <= tol * n; dimensionless (a fraction of the "
        "orbital rate n)",
    )


def _add_montecarlo_parsers(sub) -> None:
    p = _command(
        sub,
        "montecarlo",
        "run (or resume) a Monte Carlo dispersion study into a Zarr store",
        "Draw the samples of the [montecarlo] table's dispersions and simulate them in vmapped "
        "chunks into a Zarr store: in this process, on a local pool of processes (--workers) or "
        "on a Dask cluster (--scheduler). Every finished chunk is kept: the same command "
        "resumes an interrupted study and repairs a damaged chunk. Prints the samples done and "
        "failed; `flexsat report` summarizes the store.",
        [
            "flexsat montecarlo study.toml --out study.zarr",
            "flexsat montecarlo study.toml --out study.zarr --workers 4 --samples 2000",
        ],
    )
    p.add_argument("config", help="TOML configuration with a [montecarlo] table")
    p.add_argument("--out", required=True, help="results store (a Zarr directory)")
    p.add_argument(
        "--scheduler",
        default=None,
        help="Dask scheduler address (tcp://HOST:8786) (default: none: in this process, or on "
        "--workers)",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="run on a local pool of this many worker processes (default: in this process)",
    )
    p.add_argument(
        "--samples",
        type=int,
        default=None,
        help="override montecarlo.samples (default: the table's)",
    )
    p.add_argument(
        "--chunk-size",
        type=int,
        default=None,
        help="override montecarlo.chunk_size (default: the table's)",
    )
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="discard an existing store first (also one damaged beyond repair; never one that "
        "another process is writing)",
    )
    _add_progress_flag(p)

    p = _command(
        sub,
        "report",
        "percentiles, capture probability and plots of a store",
        "Summarize a store written by `flexsat montecarlo`: percentiles of each sample's "
        "pointing error, libration amplitude, tip deflection and steps, the probability of "
        "capture with its 95 % interval, and the failed samples and why. Prints a table or "
        "JSON; writes a figure (pointing-error envelopes, histograms, capture probability).",
        ["flexsat report study.zarr", "flexsat report study.zarr --json --plot study.png"],
    )
    p.add_argument("store", help="store written by `flexsat montecarlo`")
    p.add_argument("--plot", default=None, help="figure file (default: STORE.png beside it)")
    p.add_argument("--no-plot", action="store_true", help="do not write the figure")
    p.add_argument("--json", action="store_true", help="print one JSON object")


# -- Help texts read from their single homes, as source text (those modules import JAX) ----------


def _source(relative: str) -> ast.Module:
    """The syntax tree of a module of the package (`relative` to ``flexsat/``), not run."""
    return ast.parse((_PACKAGE / relative).read_text(encoding="utf-8"))


def _keyword_defaults(tree: ast.Module, function: str) -> dict:
    """The literal defaults of a module-level function's keyword arguments, by name."""
    node = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == function)
    a = node.args
    positional = a.posonlyargs + a.args
    pairs = list(zip(positional[len(positional) - len(a.defaults) :], a.defaults))
    pairs += [(arg, d) for arg, d in zip(a.kwonlyargs, a.kw_defaults) if d is not None]
    out = {}
    for arg, default in pairs:
        try:
            out[arg.arg] = ast.literal_eval(default)
        except ValueError:  # not a literal (an object built by a call): not a TOML value
            continue
    return out


def _registry_units() -> dict[str, str]:
    """The parameter registry, ``flexsat._numerics._parameters.REGISTRY``: name -> SI unit,
    read from its ``PhysicalParameter(name, model, field, toml, positive, units)`` entries."""
    tree = _source("_numerics/_parameters.py")
    fields, unit_default = [], None
    for node in tree.body:
        if isinstance(node, ast.ClassDef) and node.name == "PhysicalParameter":
            for item in node.body:
                if isinstance(item, ast.AnnAssign) and isinstance(item.target, ast.Name):
                    fields.append(item.target.id)
                    if item.target.id == "units" and item.value is not None:
                        unit_default = ast.literal_eval(item.value)
    calls = [
        n
        for n in ast.walk(tree)
        if isinstance(n, ast.Call)
        and isinstance(n.func, ast.Name)
        and n.func.id == "PhysicalParameter"
    ]
    out = {}
    for call in sorted(calls, key=lambda c: (c.lineno, c.col_offset)):
        values = dict(zip(fields, (ast.literal_eval(v) for v in call.args)))
        values.update({k.arg: ast.literal_eval(k.value) for k in call.keywords})
        out[values["name"]] = values.get("units", unit_default)
    return out


def _fit_parameters_text() -> str:
    """``fit --help``'s list of the parameters ``--params`` takes, with their units."""
    units = _registry_units()
    # No-break spaces inside an entry, so that a line ends only between entries.
    entries = ", ".join(
        f"{name} ({'dimensionless' if unit == '1' else unit})".replace(" ", "\xa0")
        for name, unit in units.items()
    )
    listing = textwrap.fill(entries, _WIDTH, initial_indent="  ", subsequent_indent="  ")
    return (
        "parameters (--params), in SI units; a vector one indexed takes one entry\n"
        "(hub_inertia[1]: J2), log_decrement[k] the decrement of mode k (from 0):\n"
        + listing.replace("\xa0", " ")
    )


def _annotated_keys(text: str) -> dict[str, str]:
    """key -> the comment beside it in a one-table annotated TOML text (keys commented out
    included; a comment-only line ``#      # ...`` continues the key above)."""
    out: dict[str, str] = {}
    last = None
    for line in text.splitlines():
        body = line.lstrip("#").strip() if line.startswith("#") else line
        if line.startswith("#") and body.startswith("#") and last is not None:
            out[last] += " " + body.lstrip("#").strip()
            continue
        key, eq, rest = body.partition("=")
        if not eq or not key.strip().isidentifier() or "#" not in rest:
            last = None
            continue
        last = key.strip()
        out[last] = rest.split("#", 1)[1].strip()
    return out


def _toml_value(value) -> str:
    """A default as the TOML key would spell it (None: the key left out)."""
    if value is None:
        return "none"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return repr(value)


def _design_keys_text() -> str:
    """``design --help``'s list of the ``[design]`` keys: each key's comment in the annotated
    example (unit, range, meaning) and the default the command takes when the key is left out
    (``design_problem``'s or ``design``'s, unless the comment names it)."""
    tree = _source("_studies/_design.py")
    defaults = {**_keyword_defaults(tree, "design_problem"), **_keyword_defaults(tree, "design")}
    lines = [
        "[design] keys (in CONFIG; a key left out takes its default; the table needs\n"
        "at least one key):"
    ]
    for key, comment in _annotated_keys(DESIGN_TOML_EXAMPLE).items():
        if "default" not in comment:
            comment += f" (default: {_toml_value(defaults.get(key))})"
        lines.append(
            textwrap.fill(
                comment,
                _WIDTH,
                initial_indent=f"  {key:<20} ",
                subsequent_indent=" " * 23,
            )
        )
    return "\n".join(lines)


def _progress(args, flag=None) -> bool:
    """Progress on stderr: a command's own --progress/--no-progress, else when stderr is a
    terminal (or FLEXSAT_PROGRESS=1, for tests and logs), never with --quiet."""
    if flag is not None:
        return bool(flag) and not args.quiet
    forced = os.environ.get("FLEXSAT_PROGRESS", "").strip().lower()
    if forced in ("0", "1"):
        return forced == "1" and not args.quiet
    return stderr_is_terminal() and not args.quiet
