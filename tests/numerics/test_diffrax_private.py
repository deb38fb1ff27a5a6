"""The diffrax flexsat relies on beyond its public API (``flexsat/_numerics/_diffrax_private.py``):
the installed release lies in the tested range that pyproject.toml states, and the private names
and the controller protocol the segmented runs use are still there."""

import inspect
import re
import tomllib
from importlib import metadata
from pathlib import Path

import diffrax
from packaging.specifiers import SpecifierSet
from packaging.version import Version

from flexsat._numerics import _diffrax_private

PYPROJECT = Path(__file__).resolve().parents[2] / "pyproject.toml"


def _diffrax_requirement() -> SpecifierSet:
    deps = tomllib.loads(PYPROJECT.read_text(encoding="utf-8"))["project"]["dependencies"]
    (spec,) = [d for d in deps if re.match(r"diffrax\b", d)]
    return SpecifierSet(spec.removeprefix("diffrax"))


def test_pyproject_bounds_diffrax_to_the_tested_releases():
    lower, upper = _diffrax_private.TESTED_DIFFRAX
    assert _diffrax_requirement() == SpecifierSet(f">={lower},<{upper}"), (
        "pyproject.toml's diffrax requirement must be the range of TESTED_DIFFRAX in "
        "flexsat/_numerics/_diffrax_private.py: change both together, after checking that module "
        "against the new release"
    )


def test_installed_diffrax_is_a_tested_release():
    installed = Version(metadata.version("diffrax"))
    lower, upper = _diffrax_private.TESTED_DIFFRAX
    assert installed in _diffrax_requirement(), (
        f"diffrax {installed} is outside the releases flexsat is tested with (>= {lower}, "
        f"< {upper}): flexsat/_numerics/_diffrax_private.py uses diffrax internals (WrapTerm, the "
        "step-size controller protocol); check them against this release, then move "
        "TESTED_DIFFRAX and the bound in pyproject.toml"
    )


def test_private_names_are_still_there():
    from diffrax import _term

    assert hasattr(_term, "WrapTerm"), (
        "diffrax._term.WrapTerm is gone: flexsat/_numerics/_diffrax_private.py needs updating "
        "(the first segment of a run wraps its term as diffeqsolve does)"
    )
    for name in ("AbstractStepSizeController", "AbstractAdaptiveStepSizeController"):
        assert hasattr(diffrax, name), f"diffrax.{name} is gone"
    init = list(inspect.signature(diffrax.AbstractStepSizeController.init).parameters)
    adapt = list(inspect.signature(diffrax.AbstractStepSizeController.adapt_step_size).parameters)
    want_init = ["self", "terms", "t0", "t1", "y0", "dt0", "args", "func", "error_order"]
    want_adapt = [
        *("self", "t0", "t1", "y0", "y1_candidate", "args", "y_error", "error_order"),
        "controller_state",
    ]
    assert init == want_init, f"diffrax's controller init changed: {init}"
    assert adapt == want_adapt, f"diffrax's controller adapt_step_size changed: {adapt}"


def test_resumable_controller_keeps_the_proposed_step():
    """The wrapped controller is of the inner one's kind and gives its first step."""
    import jax.numpy as jnp

    inner = diffrax.PIDController(rtol=1e-8, atol=1e-10)
    wrapped = _diffrax_private.resumable(inner)
    assert isinstance(wrapped, diffrax.AbstractAdaptiveStepSizeController)
    assert wrapped.rtol == inner.rtol and wrapped.atol == inner.atol
    term = _diffrax_private.WrapTerm(diffrax.ODETerm(lambda t, y, args: -y), jnp.asarray(1))
    solver = diffrax.Tsit5()
    y0 = jnp.ones(2)
    args = (term, 0.0, 1.0, y0, None, None, solver.func, solver.error_order(term))
    t_inner, _ = inner.init(*args)
    t_wrapped, (_, remembered) = wrapped.init(*args)
    assert float(t_wrapped) == float(t_inner) == float(remembered)
