"""The package's layers (folders) import one way, down, and its modules form no import cycle.

Layers, lowest first: ``flexsat._version``; ``flexsat._physics`` (the model); ``flexsat._numerics``
(integration, linearisation, parameters); ``flexsat._studies`` (fit, design, sensitivity,
stability, sampling, the Monte Carlo kernel, reports); ``flexsat._interface`` (configuration,
files, figures, the Monte Carlo runner and store, the command line); and the public face:
``flexsat/__init__.py`` and the thin modules ``flexsat.cli``, ``config``, ``io`` and ``plots``,
which only re-export. Every import is counted, also those inside
functions (a lazy import that runs back up is still a back-up import).
"""

from __future__ import annotations

import ast
import json
from pathlib import Path

import flexsat

PACKAGE = Path(flexsat.__file__).parent
LAYERS = {"_version": 0, "_physics": 1, "_numerics": 2, "_studies": 3, "_interface": 4}
INTERFACE, FACE = 4, 5


def _module_name(path: Path) -> str:
    parts = ["flexsat", *path.relative_to(PACKAGE).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _layer(module: str) -> int:
    parts = module.split(".")
    if parts == ["flexsat"] or parts[1] == "__main__" or not parts[1].startswith("_"):
        return FACE  # __init__, __main__ and the thin public modules (cli, config, io, plots)
    return LAYERS[parts[1]]


def _imports() -> dict[str, set[str]]:
    """module -> the flexsat modules it imports (names imported from a package that are its
    submodules count as those submodules)."""
    modules = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
        targets = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                targets |= {a.name for a in node.names if a.name.split(".")[0] == "flexsat"}
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")
                    base = base[: len(base) - node.level + 1]
                    source = ".".join(base + ([node.module] if node.module else []))
                else:
                    source = node.module or ""
                if source.split(".")[0] != "flexsat":
                    continue
                for alias in node.names:  # a submodule, or a name defined in `source`
                    sub = f"{source}.{alias.name}"
                    targets.add(sub if sub in modules else source)
        graph[name] = {t for t in targets if t != name}
    return graph


def _back_up(graph: dict[str, set[str]]) -> list[str]:
    return [
        f"{mod} (layer {_layer(mod)}) imports {target} (layer {_layer(target)})"
        for mod, targets in graph.items()
        for target in sorted(targets)
        if _layer(target) > _layer(mod)
    ]


def _cycles(graph: dict[str, set[str]]) -> list[str]:
    cycles, state = [], {}

    def visit(node, path):
        state[node] = "open"
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == "open":
                cycles.append(" -> ".join(path[path.index(nxt) :] + [nxt]))
            elif nxt not in state:
                visit(nxt, path + [nxt])
        state[node] = "done"

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    return cycles


def test_no_import_runs_back_up_a_layer():
    assert _back_up(_imports()) == []


def test_no_import_cycle():
    assert _cycles(_imports()) == []


def test_layering_check_can_fail():
    """The checks see what they must: a back-up import and a cycle in a made-up graph, and the
    real graph's known edges."""
    made_up = {
        "flexsat._physics._a": {"flexsat._numerics._b"},  # physics importing numerics
        "flexsat._numerics._b": {"flexsat._numerics._c"},
        "flexsat._numerics._c": {"flexsat._numerics._b"},  # a cycle b -> c -> b
    }
    assert _back_up(made_up) == [
        "flexsat._physics._a (layer 1) imports flexsat._numerics._b (layer 2)"
    ]
    assert _cycles(made_up) == [
        "flexsat._numerics._b -> flexsat._numerics._c -> flexsat._numerics._b"
    ]
    assert _layer("flexsat._interface._config") == INTERFACE and _layer("flexsat") == FACE
    assert _layer("flexsat.config") == FACE  # the thin public modules re-export the interface
    graph = _imports()
    assert "flexsat._physics._coefficients" in graph["flexsat._physics._dynamics"]
    # A lazy import is seen (the simulate command imports simulate inside its function).
    assert "flexsat._numerics._simulate" in graph["flexsat._interface._cli._model_commands"]


def test_physics_imports_only_the_numerical_stack():
    allowed = {"jax", "equinox", "numpy", "flexsat", "__future__"}
    stdlib = {"abc", "contextvars", "dataclasses", "functools", "inspect", "math", "warnings"}
    stdlib |= {"typing", "re"}
    found = set()
    for path in (PACKAGE / "_physics").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                found |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and not node.level:
                found.add((node.module or "").split(".")[0])
    assert found - allowed - stdlib == set()


def test_public_names_are_a_superset_of_the_released_ones():
    released = json.loads((Path(__file__).parent / "data" / "public_names.json").read_text())
    assert sorted(set(released) - set(dir(flexsat))) == []
    assert flexsat.__version__ == flexsat._version.__version__


def test_thin_public_modules_re_export_their_implementation():
    """``flexsat.config``, ``io`` and ``plots`` are the public faces of ``flexsat._interface``'s
    modules: each gives exactly its implementation's ``__all__``, the same objects."""
    import importlib

    for public in ("config", "io", "plots"):
        face = importlib.import_module(f"flexsat.{public}")
        impl = importlib.import_module(f"flexsat._interface._{public}")
        assert sorted(face.__all__) == sorted(impl.__all__), public
        for name in impl.__all__:
            assert getattr(face, name) is getattr(impl, name), f"flexsat.{public}.{name}"
    from flexsat import cli
    from flexsat._interface import _cli

    assert cli.main is _cli.main


def test_every_result_layout_is_the_interface_s():
    """The xarray layouts and file writers of the result types are ``flexsat._interface._io``'s,
    found through one registry (``_numerics/_exports.py``), not built in the lower layers."""
    import pytest

    from flexsat._interface import _io
    from flexsat._numerics import _exports

    assert _exports.exported("trajectory.to_xarray") is _io.trajectory_to_dataset
    assert _exports.exported("stability_map.to_xarray") is _io.stability_map_to_dataset
    assert _exports.exported("linear_model.save") is _io.save_linear_model
    with pytest.raises(RuntimeError, match="import flexsat.io"):
        _exports.exported("no such layout")
    lower = [p for p in PACKAGE.rglob("*.py") if p.parts[-2] in ("_physics", "_numerics", "_studies")]
    assert not [p.name for p in lower if "import xarray" in p.read_text(encoding="utf-8")]


def test_type_checkers_see_every_public_name():
    """``flexsat/__init__.py``'s ``if TYPE_CHECKING:`` block imports exactly the lazy names of
    ``_PUBLIC`` from the same places, so type checkers and IDEs see what ``__getattr__`` gives."""
    tree = ast.parse((PACKAGE / "__init__.py").read_text(encoding="utf-8"))
    (block,) = [
        n for n in tree.body if isinstance(n, ast.If) and getattr(n.test, "id", "") == "TYPE_CHECKING"
    ]
    seen = {}
    for node in block.body:
        assert isinstance(node, ast.ImportFrom) and node.level == 1, ast.dump(node)
        for alias in node.names:
            if node.module is None:  # from . import io as io: a module
                seen[alias.asname] = (f".{alias.name}", None)
            else:
                seen[alias.asname] = (f".{node.module}", alias.name)
    assert seen == flexsat._PUBLIC
    assert sorted(flexsat.__all__) == sorted(["__version__", *flexsat._PUBLIC])


def test_no_source_file_is_over_600_lines():
    """One idea per module: no file of the package over 600 lines."""
    long = {
        str(p.relative_to(PACKAGE)): n
        for p in PACKAGE.rglob("*.py")
        if (n := len(p.read_text(encoding="utf-8").splitlines())) > 600
    }
    assert long == {}


def test_the_architecture_page_lists_every_module():
    """docs/architecture.md has a line for every module of the package (by its file name, under
    its layer's heading or in the layer table)."""
    page = (Path(__file__).parents[1] / "docs" / "architecture.md").read_text(encoding="utf-8")
    missing = [
        str(p.relative_to(PACKAGE))
        for p in sorted(PACKAGE.rglob("*.py"))
        if p.name != "__init__.py" and f"`{p.name}`" not in page and f"{p.name}" not in page
    ]
    assert missing == []
    for folder in ("_physics/", "_numerics/", "_studies/", "_interface/", "_montecarlo/", "_cli/"):
        assert f"{folder}`" in page or f"`{folder}" in page, folder
