"""The integrator's settings: one object, built once (from ``[simulation]`` or by hand) and
passed to every entry point that integrates (``simulate``, ``solve``, ``fit``, ``design``,
``sensitivity``, Monte Carlo chunks).

A ``SolverSettings`` is frozen and hashable, so it is a static argument of the compiled
programs: two runs with equal settings share one compilation.
"""

from __future__ import annotations

import dataclasses

import diffrax
import numpy as np

from .._physics._checks import check_range
from ._exponential import ExpRK4

SOLVERS = {
    "dopri8": diffrax.Dopri8,
    "dopri5": diffrax.Dopri5,
    "tsit5": diffrax.Tsit5,
    "kvaerno5": diffrax.Kvaerno5,
    "exprk4": ExpRK4,
}
IMPLICIT_SOLVERS = ("kvaerno5",)
# Solvers built from the model: the exponential integrator needs the linear part of the
# vector field (``_exponential``), computed per solve.
EXPONENTIAL_SOLVERS = ("exprk4",)


# What an integer setting may be: a Python or numpy integer (never a bool). TOML values are
# Python integers only (``TOML_INTEGERS``): the configuration's tables check against those.
INTEGERS = (int, np.integer)
TOML_INTEGERS = (int,)


def check_int(name: str, value, minimum: int, types: tuple = INTEGERS) -> None:
    """Raise ``ValueError('name = v: must be an integer >= minimum')`` unless `value` is an
    integer (of `types`, never a bool) of at least `minimum`: the one integer-minimum check
    of the solver settings, the configuration's tables and ``[montecarlo]``."""
    if isinstance(value, bool) or not isinstance(value, types) or value < minimum:
        raise ValueError(f"{name} = {value!r}: must be an integer >= {minimum}")


@dataclasses.dataclass(frozen=True)
class SolverSettings:
    """How the equations are integrated (the ``[simulation]`` keys of the same names).

    **Arguments:**

    - `rtol`, `atol`: tolerances of the PID step-size controller; `rtol` in (0, 1), `atol` > 0.
    - `solver`: one of ``SOLVERS``. The default ``"exprk4"`` is an exponential integrator that
      propagates the bending oscillators of the linearisation exactly
      (the docs' Integrators page), so that its step is set by the accuracy of the
      motion rather than by the top bending frequency; ``"dopri8"`` (explicit, the reference
      of the accuracy tests) and ``"kvaerno5"`` (implicit) remain selectable.
    - `max_steps`: the step budget (integer >= 1).
    - `fixed_steps`: 0 (default) for steps chosen by the PID controller; N >= 1 for N equal
      steps over the run (``"exprk4"`` only: its error estimate is still measured against
      `rtol`, `atol` and reported, see ``ExpRK4``). Monte Carlo studies choose N themselves
      (``montecarlo.step``).

    **Raises:** ``ValueError`` naming the ``simulation.*`` field and its range.
    """

    rtol: float = 1e-8
    atol: float = 1e-9
    solver: str = "exprk4"
    max_steps: int = 500_000
    fixed_steps: int = 0

    def __post_init__(self):
        check_range("simulation.rtol", self.rtol, gt=0, lt=1)
        check_range("simulation.atol", self.atol, gt=0)
        if self.solver not in SOLVERS:
            raise ValueError(
                f"simulation.solver = {self.solver!r}: must be one of {', '.join(SOLVERS)}"
            )
        check_int("simulation.max_steps", self.max_steps, 1)
        check_int("simulation.fixed_steps", self.fixed_steps, 0)
        if self.fixed_steps and self.solver not in EXPONENTIAL_SOLVERS:
            raise ValueError(
                f"simulation.fixed_steps = {self.fixed_steps}: fixed steps need solver = "
                f"'exprk4' (got {self.solver!r}); use 0 for adaptive steps"
            )
        # Canonical Python scalars, so that equal settings hash equal (one compilation).
        object.__setattr__(self, "rtol", float(self.rtol))
        object.__setattr__(self, "atol", float(self.atol))
        object.__setattr__(self, "max_steps", int(self.max_steps))
        object.__setattr__(self, "fixed_steps", int(self.fixed_steps))

    def replace(self, **changes) -> SolverSettings:
        """A copy with some settings changed (``None`` values are ignored)."""
        changes = {k: v for k, v in changes.items() if v is not None}
        return dataclasses.replace(self, **changes) if changes else self

    def diffrax_solver(self, linear=None):
        """The diffrax solver instance these settings name (`linear`: the ``LinearPart`` an
        exponential solver propagates exactly)."""
        if self.solver in EXPONENTIAL_SOLVERS:
            if linear is None:
                raise ValueError(f"solver {self.solver!r} needs the vector field's linear part")
            return SOLVERS[self.solver](linear, rtol=self.rtol, atol=self.atol)
        if self.solver in IMPLICIT_SOLVERS:
            root = diffrax.VeryChord(rtol=self.rtol * 1e-2, atol=self.atol * 1e-2)
            return SOLVERS[self.solver](root_finder=root)
        return SOLVERS[self.solver]()

    def stepsize_controller(self):
        """diffrax's step-size controller: PID on `rtol`, `atol`, or constant steps."""
        if self.fixed_steps:
            return diffrax.ConstantStepSize()
        return diffrax.PIDController(rtol=self.rtol, atol=self.atol)

    def as_dict(self) -> dict:
        """The settings as ``[simulation]`` keys."""
        return dataclasses.asdict(self)


_FIELDS = tuple(f.name for f in dataclasses.fields(SolverSettings))


def resolve_settings(
    settings: SolverSettings | None, *, default: SolverSettings | None = None, **overrides
) -> SolverSettings:
    """The solver settings of an entry point: ``settings=`` is the way to pass them; the single
    keywords (``rtol=``, ``atol=``, ``solver=``, ``max_steps=``, ``fixed_steps=``) are
    shorthand that overrides its fields. Every entry point that integrates (``solve``,
    ``simulate``, ``fit``, ``misfit``, ``design_problem``, ``sensitivity``) resolves its
    settings here and nowhere else.

    **Arguments:**

    - `settings`: a ``SolverSettings``, or ``None`` for `default`.
    - `default`: the entry point's default (``None``: ``SolverSettings()``; ``fit`` passes
      ``FIT_SETTINGS``).
    - `overrides`: fields of ``SolverSettings``; those that are ``None`` are ignored.

    **Returns:** a ``SolverSettings`` (`settings` itself when nothing is overridden).

    **Raises:** ``ValueError`` (one line, naming the ``simulation.*`` field and its range) for a
    value out of range, an object that is not a ``SolverSettings`` or an unknown keyword.
    """
    if settings is None:
        settings = SolverSettings() if default is None else default
    if not isinstance(settings, SolverSettings):
        raise ValueError(  # noqa: TRY004 - bad input, like any other
            f"settings = {settings!r}: must be a flexsat.SolverSettings"
        )
    for name in overrides:
        if name not in _FIELDS:
            raise ValueError(
                f"settings: unknown solver setting {name!r}; settings: {', '.join(_FIELDS)}"
            )
    return settings.replace(**overrides)


def run_length_s(orbit, *, duration_s=None, orbits=None, saves=1001) -> float:
    """Check the run-length settings of ``[simulation]``; return the run length in seconds
    (default one orbit).

    **Raises:** ``ValueError`` naming the offending ``simulation.*`` field and its range.
    """
    if duration_s is not None and orbits is not None:
        raise ValueError("simulation: give either duration (s) or orbits, not both")
    if duration_s is None:
        orbits = 1.0 if orbits is None else orbits
        check_range("simulation.orbits", orbits, gt=0)
        duration_s = float(orbits) * float(orbit.period)
    check_range("simulation.duration", duration_s, gt=0)
    check_int("simulation.saves", saves, 2)
    return float(duration_s)
