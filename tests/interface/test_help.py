"""The help screens answer: every subcommand says what it does and gives an example, every
option shows its default (in words where it is None) and physical ones their unit, ``design``
lists the ``[design]`` keys with their defaults and ``fit`` the parameters it can estimate; and
none of ``flexsat --help``, ``flexsat COMMAND --help`` imports JAX.

The facts the help is checked against come from their homes, imported here: the configuration
schema, ``design_problem``'s and ``design``'s signatures, the parameter registry.
"""

from __future__ import annotations

import argparse
import inspect
import os
import re
from pathlib import Path

from helpers import run_without_jax

from flexsat._interface._cli._parser import _parser

ROOT = Path(__file__).resolve().parents[2]


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = _parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


COMMANDS = sorted(_subparsers())


def _flat(text: str) -> str:
    """The text with its line breaks and indents as single spaces (help wraps anywhere)."""
    return " ".join(text.split())


def _option_help(parser: argparse.ArgumentParser, action: argparse.Action) -> str:
    """An argument's help as the screen prints it (the formatter's default added), unwrapped."""
    return _flat(parser._get_formatter()._expand_help(action)) if action.help else ""


def _actions():
    """(command, parser, action) for every argument of the main parser and the subcommands."""
    main = _parser()
    for action in main._actions:
        yield "flexsat", main, action
    for name, p in _subparsers().items():
        for action in p._actions:
            yield name, p, action


def test_every_command_has_a_description_and_an_example():
    for name, p in _subparsers().items():
        text = p.format_help()
        assert p.description and len(p.description.split()) >= 8, name
        assert _flat(p.description) in _flat(text), name
        examples = text.split("\nexamples:\n", 1)
        assert len(examples) == 2, f"flexsat {name} --help: no examples"
        lines = [line.strip() for line in examples[1].splitlines() if line.strip()]
        assert lines and all(line.startswith(f"flexsat {name}") for line in lines), (name, lines)


def test_the_main_help_keeps_the_exit_statuses_and_lists_the_commands():
    text = _flat(_parser().format_help())
    assert "exit status: 0 success, 1 a failed integration, 2 bad input" in text
    assert "143 terminated (SIGTERM)" in text
    for name in COMMANDS:
        assert f" {name} " in text, name


def test_every_default_is_shown():
    """Each option with a value default shows it; each whose default is None says, in words,
    what happens without it (flags and required options have no default to show)."""
    missing = []
    for command, p, action in _actions():
        if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        if action.nargs == 0 or action.required or action.default is argparse.SUPPRESS:
            continue
        if not action.option_strings and action.nargs not in ("?", "*"):
            continue  # a required positional
        text = _option_help(p, action)
        if action.default is None:
            if "(default" not in text:
                missing.append(f"{command} {action.dest}: None not explained: {text!r}")
        elif f"(default: {action.default})" not in text:
            missing.append(f"{command} {action.dest}: default {action.default!r} not shown")
    assert not missing, "\n".join(missing)


def test_every_default_check_can_fail():
    """The check above sees a default that a help string leaves out."""
    p = argparse.ArgumentParser(prog="x")
    action = p.add_argument("--out", default="a.nc", help="results")
    assert "(default: a.nc)" not in _option_help(p, action)
    (name, parser), *_ = _subparsers().items()
    action = parser.add_argument("--extra", default="b.nc", help="results")
    assert "(default: b.nc)" in _option_help(parser, action)


def _design_entries() -> dict[str, str]:
    """key -> its entry in ``flexsat design --help``'s list of [design] keys."""
    text = _subparsers()["design"].format_help()
    listing = text.split("\n[design] keys", 1)[1].split("\nexamples:", 1)[0]
    entries: dict[str, str] = {}
    key = None
    for line in listing.splitlines()[1:]:
        m = re.match(r"^  (\w+) +(.*)$", line)
        if m:
            key = m.group(1)
            entries[key] = m.group(2)
        elif key is not None and line.strip():
            entries[key] += " " + line.strip()
    return entries


def _toml(value) -> str:
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return repr(value)


def test_design_help_lists_every_design_key_with_its_default():
    from flexsat._interface._schema import _SCHEMA
    from flexsat._studies._design import design, design_problem

    entries = _design_entries()
    assert set(entries) == set(_SCHEMA["design"])
    defaults = {}
    for function in (design_problem, design):
        for name, param in inspect.signature(function).parameters.items():
            if param.default is not inspect.Parameter.empty:
                defaults[name] = param.default
    for key, entry in entries.items():
        default = defaults[key]
        if default is None:
            assert "(default: none)" in entry or "default [simulation]'s" in entry, (key, entry)
        else:
            assert f"(default: {_toml(default)})" in entry, (key, entry)
    assert "(kg)" in entries["mass_budget"] and "(orbits)" in entries["orbits"]


def test_fit_help_names_every_parameter_with_its_unit():
    import flexsat
    from flexsat._numerics._parameters import REGISTRY

    text = _flat(_subparsers()["fit"].format_help())
    for name in flexsat.PARAMETER_NAMES:
        unit = REGISTRY[name].units
        assert f"{name} ({'dimensionless' if unit == '1' else unit})" in text, name


def test_physical_options_name_their_units_and_the_optimizer_its_choices():
    fit = _subparsers()["fit"]
    actions = {a.dest: a for a in fit._actions}
    sigma = _option_help(fit, actions["sigma"])
    for unit in ("rad", "rad/s", "m", "m/s"):
        assert re.search(rf"(^|[\s(]){re.escape(unit)}[\s),]", sigma), unit
    optimizer = _option_help(fit, actions["optimizer"])
    assert "lbfgs" in optimizer and "adam" in optimizer and "L-BFGS" in optimizer
    assert "dimensionless" in _option_help(fit, actions["learning_rate"])
    stability = _subparsers()["stability"]
    tol = next(a for a in stability._actions if a.dest == "tol")
    assert "orbital rate" in _option_help(stability, tol)


def test_the_help_is_the_same_shown_twice():
    """The text read from other layers' sources is added once, when the help is first shown."""
    p = _subparsers()["design"]
    assert p.format_help() == p.format_help()


def test_no_help_screen_imports_jax():
    env = {k: v for k, v in os.environ.items() if not k.startswith(("FLEXSAT_", "EQX_"))}
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    proc = run_without_jax([["--help"]] + [[name, "--help"] for name in COMMANDS], env)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.strip().endswith("no jax")
    assert proc.stdout.count("\nexamples:\n") == len(COMMANDS)
    assert "[design] keys" in proc.stdout and "semi_major_axis (m)" in proc.stdout
