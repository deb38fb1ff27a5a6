"""Named physical parameters of a model (satellite, orbit, initial conditions) as one flat vector.

The numerics built on the simulator (``fit``, ``design``, ``sensitivity``) all need to read and
write a chosen subset of the model's arrays as a flat float vector, and to map that vector to an
unconstrained space for the optimizers. This module holds the registry of parameter names and
those maps, and nothing else.

Names (SI units): ``log_decrement`` (per mode when indexed, ``log_decrement[0]``),
``bending_stiffness`` (N m^2), ``tip_mass`` (kg), ``boom_mass`` (kg, one boom), ``length`` (m),
``mount_angle`` (rad), ``root_offset`` ([R2, R1], m), ``hub_mass`` (kg), ``hub_inertia``
([J1, J2, J3], kg m^2), ``semi_major_axis`` (m), ``eccentricity``, ``initial_angles``
([pitch, yaw, roll], rad), ``initial_rates`` (rad/s), ``initial_q`` (m), ``initial_qdot`` (m/s).
A vector parameter may be indexed (``hub_inertia[1]``) to take one entry.

Positive parameters are mapped to log space; a bounded parameter is mapped through a logistic
function between its (transformed) bounds, so every optimizer step stays inside them.
"""

from __future__ import annotations

import dataclasses
import re

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._physics._initial import InitialConditions, modal_start
from .._physics._satellite import Satellite


@dataclasses.dataclass(frozen=True)
class PhysicalParameter:
    """One entry of the registry of physical parameters.

    `name`: the name fit, design, sensitivity and stability maps use (``boom_mass``); `model`:
    which of (satellite, orbit, initial conditions) holds it; `field`: its attribute path there
    (``booms.mass``); `toml`: its key in the configuration (``booms.mass``, the name Monte Carlo
    dispersions use); `positive`: optimized in log space; `units`: its SI unit (``"1"``:
    dimensionless), as the files that name it write it; `needs_root_springs`: the parameter
    exists only on booms with rotational root springs (``Booms.root_springs``), not on
    clamped ones.
    """

    name: str
    model: str
    field: str
    toml: str
    positive: bool
    units: str = "1"
    needs_root_springs: bool = False

    def get(self, model):
        """The model's leaf as held (``None`` where absent: modal_q, root_stiffness)."""
        obj = model[_MODEL_INDEX[self.model]]
        for part in self.field.split("."):
            obj = getattr(obj, part)
        return obj

    def value(self, model):
        """The parameter's value in ``model``: its leaf, with an absent initial modal
        displacement or rate read as zeros (``modal_start``)."""
        if self.model == "initial" and self.field in ("q", "qdot"):
            q, qdot = modal_start(model[2], model[0].n_coordinates)
            return q if self.field == "q" else qdot
        return self.get(model)


_MODEL_INDEX = {"satellite": 0, "orbit": 1, "initial": 2}

# The one registry of physical parameters: names, places in the models and configuration keys.
REGISTRY: dict[str, PhysicalParameter] = {
    p.name: p
    for p in (
        PhysicalParameter(
            "log_decrement", "satellite", "booms.log_decrement", "booms.log_decrement", True, "1"
        ),
        PhysicalParameter(
            "bending_stiffness",
            "satellite",
            "booms.bending_stiffness",
            "booms.bending_stiffness",
            True,
            "N m^2",
        ),
        PhysicalParameter("tip_mass", "satellite", "booms.tip_mass", "booms.tip_mass", True, "kg"),
        PhysicalParameter("boom_mass", "satellite", "booms.mass", "booms.mass", True, "kg"),
        PhysicalParameter("length", "satellite", "booms.length", "booms.length", True, "m"),
        PhysicalParameter(
            "mount_angle", "satellite", "booms.mount_angle", "booms.mount_angle", False, "rad"
        ),
        PhysicalParameter(
            "root_offset", "satellite", "booms.root_offset", "booms.root_offset", False, "m"
        ),
        PhysicalParameter(
            "root_stiffness",
            "satellite",
            "booms.root_stiffness",
            "booms.root_stiffness",
            True,
            "N m/rad",
            needs_root_springs=True,
        ),
        PhysicalParameter(
            "root_damping",
            "satellite",
            "booms.root_damping",
            "booms.root_damping",
            True,
            "N m s/rad",
            needs_root_springs=True,
        ),
        PhysicalParameter("hub_mass", "satellite", "hub.mass", "hub.mass", True, "kg"),
        PhysicalParameter("hub_inertia", "satellite", "hub.inertia", "hub.inertia", True, "kg m^2"),
        PhysicalParameter("mu", "orbit", "mu", "orbit.mu", True, "m^3/s^2"),
        PhysicalParameter(
            "semi_major_axis", "orbit", "semi_major_axis", "orbit.semi_major_axis", True, "m"
        ),
        PhysicalParameter(
            "eccentricity", "orbit", "eccentricity", "orbit.eccentricity", False, "1"
        ),
        PhysicalParameter(
            "true_anomaly", "orbit", "true_anomaly", "orbit.true_anomaly", False, "rad"
        ),
        PhysicalParameter("initial_angles", "initial", "angles", "attitude.angles", False, "rad"),
        PhysicalParameter("initial_rates", "initial", "rates", "attitude.rates", False, "rad/s"),
        PhysicalParameter("initial_q", "initial", "q", "attitude.modal_q", False, "m"),
        PhysicalParameter("initial_qdot", "initial", "qdot", "attitude.modal_qdot", False, "m/s"),
    )
}
BY_TOML_KEY: dict[str, PhysicalParameter] = {p.toml: p for p in REGISTRY.values()}

PARAMETER_NAMES = tuple(REGISTRY)

# The physical parameters of the satellite and orbit (what ``sensitivity`` differentiates by).
PHYSICAL_PARAMETERS = (
    "hub_mass",
    "hub_inertia",
    "length",
    "boom_mass",
    "tip_mass",
    "bending_stiffness",
    "mount_angle",
    "root_offset",
    "log_decrement",
    "semi_major_axis",
    "eccentricity",
)

_NAME_RE = re.compile(r"^\s*([a-z_]+)\s*(?:\[\s*(\d+)\s*\])?\s*$")


@dataclasses.dataclass(frozen=True)
class Parameter:
    """One named parameter: `name` (registry key), `index` (None: the whole array), `size`
    (entries in the flat vector), `positive` (log-transformed), `label` (for tables)."""

    name: str
    index: int | None
    size: int
    positive: bool

    @property
    def labels(self) -> list[str]:
        if self.index is not None:
            return [f"{self.name}[{self.index}]"]
        if self.size == 1:
            return [self.name]
        return [f"{self.name}[{i}]" for i in range(self.size)]


def _model_array(model, name: str):
    sat, _, ic = model
    value = REGISTRY[name].value(model)
    if value is None and REGISTRY[name].needs_root_springs:
        raise ValueError(
            f"params: {name} needs rotational root springs (booms.root_stiffness); these "
            "booms are clamped"
        )
    if name == "log_decrement":
        value = jnp.broadcast_to(jnp.asarray(value), (sat.n_modes,)) if jnp.ndim(value) else value
    del ic
    return jnp.asarray(value, float)


def parse_parameters(names, model) -> list[Parameter]:
    """Check parameter names against the registry and the model; return their ``Parameter``s.

    **Arguments:** `names`: a comma-separated string or a sequence of names (``"tip_mass"``,
    ``"hub_inertia[1]"``); `model`: ``(sat, orbit, ic)``.

    **Raises:** ``ValueError`` (one line) for an empty list, an unknown name, a repeated name or
    an index the model does not have.
    """
    if isinstance(names, str):
        names = [s for s in names.split(",") if s.strip()]
    names = list(names)
    if not names:
        raise ValueError("params: give at least one parameter name")
    sat = model[0]
    out, seen = [], set()
    for raw in names:
        m = _NAME_RE.match(str(raw))
        if m is None or m.group(1) not in REGISTRY:
            raise ValueError(
                f"params: unknown parameter {raw!r}; known parameters: {', '.join(REGISTRY)}"
            )
        name, index = m.group(1), None if m.group(2) is None else int(m.group(2))
        value = _model_array(model, name)
        if name == "log_decrement" and index is not None:
            size_avail = sat.n_modes
        else:
            size_avail = int(np.size(value))
        if index is not None:
            if jnp.ndim(value) == 0 and name != "log_decrement":
                raise ValueError(f"params: {name} is a scalar and cannot be indexed ({raw!r})")
            if index >= size_avail:
                raise ValueError(
                    f"params: {raw!r} is not in the model: {name} has {size_avail} entries "
                    f"(n = {sat.n_modes} modes per plane)"
                )
        key = (name, index)
        if (
            key in seen
            or (name, None) in seen
            or (index is None and any(k[0] == name for k in seen))
        ):
            raise ValueError(f"params: {raw!r} is given twice")
        seen.add(key)
        size = 1 if index is not None else int(np.size(value))
        out.append(Parameter(name, index, size, REGISTRY[name].positive))
    return out


def unit_of(label: str) -> str:
    """The SI unit of a parameter label (``"hub_inertia[1]"`` -> ``"kg m^2"``; ``"1"``:
    dimensionless), from ``REGISTRY``."""
    return REGISTRY[label.split("[")[0].strip()].units


def labels(params: list[Parameter]) -> list[str]:
    return [lab for p in params for lab in p.labels]


def get_vector(model, params: list[Parameter]):
    """The flat vector of the parameters' current values."""
    parts = []
    for p in params:
        v = _model_array(model, p.name)
        if p.index is not None:
            v = jnp.broadcast_to(v, (model[0].n_modes,)) if p.name == "log_decrement" else v
            v = v[p.index]
        parts.append(jnp.ravel(v))
    return jnp.concatenate(parts)


def set_vector(model, params: list[Parameter], vector):
    """A copy of ``model`` with the parameters set from the flat ``vector`` (differentiable)."""
    offset = 0
    for p in params:
        chunk = vector[offset : offset + p.size]
        offset += p.size
        current = _model_array(model, p.name)
        if p.index is not None:
            if p.name == "log_decrement":
                current = jnp.broadcast_to(current, (model[0].n_modes,))
            new = jnp.asarray(current).at[p.index].set(chunk[0])
        else:
            new = chunk.reshape(jnp.shape(current))
        model = set_parameters(model, {p.name: new}, checked=False)
    return model


def _rebuilt(module, changes: dict):
    """A copy of an equinox Module with fields changed, through its constructor (so its
    converters and ``__check_init__`` run)."""
    kwargs = {f.name: getattr(module, f.name) for f in dataclasses.fields(module)}
    kwargs.update(changes)
    return type(module)(**kwargs)


def set_parameters(model, values: dict, *, checked: bool = True):
    """A copy of ``model`` ``(sat, orbit, ic)`` with registry parameters set: the one setter of
    a parameter on a model (``set_vector``, the Monte Carlo samples).

    **Arguments:**

    - `model`: ``(sat, orbit, ic)``.
    - `values`: {registry name: value}, each the whole parameter (``hub_inertia``, not
      ``hub_inertia[1]``).
    - `checked`: ``True`` to rebuild the changed models through their constructors (values
      converted and range-checked: host values, such as one Monte Carlo sample's draws);
      ``False`` to replace the leaves with ``eqx.tree_at`` (differentiable, traced values: an
      absent leaf such as ``initial_q`` is filled).

    **Returns:** the new ``(sat, orbit, ic)``.

    **Raises:** ``ValueError`` (the models' own one-line message, naming the TOML field) when
    `checked` and a value is out of range.
    """
    if not checked:
        for name, value in values.items():
            where = REGISTRY[name].get
            if where(model) is None:
                # an absent initial_q / initial_qdot: fill the None leaf
                model = eqx.tree_at(where, model, value, is_leaf=lambda x: x is None)
            else:
                model = eqx.tree_at(where, model, value)
        return model
    changes: dict[str, dict] = {"hub": {}, "booms": {}, "orbit": {}, "initial": {}}
    for name, value in values.items():
        p = REGISTRY[name]
        parts = p.field.split(".")
        changes[parts[0] if p.model == "satellite" else p.model][parts[-1]] = value
    sat, orbit, ic = model
    if changes["hub"] or changes["booms"]:
        hub = _rebuilt(sat.hub, changes["hub"]) if changes["hub"] else sat.hub
        booms = _rebuilt(sat.booms, changes["booms"]) if changes["booms"] else sat.booms
        sat = _rebuilt(sat, {"hub": hub, "booms": booms})
    orbit = _rebuilt(orbit, changes["orbit"]) if changes["orbit"] else orbit
    ic = _rebuilt(ic, changes["initial"]) if changes["initial"] else ic
    return sat, orbit, ic


class Transform(eqx.Module):
    """Map between physical values x and unconstrained values z, elementwise.

    u = log x (positive entries) or x; with bounds (lo, hi) in u-space u = lo + (hi - lo) s(z)
    with s the logistic function, else u = z.
    """

    positive: jax.Array
    lower: jax.Array
    upper: jax.Array
    bounded: jax.Array

    def to_physical(self, z):
        s = jax.nn.sigmoid(z)
        lo = jnp.where(self.bounded, self.lower, 0.0)
        hi = jnp.where(self.bounded, self.upper, 1.0)
        u = jnp.where(self.bounded, lo + (hi - lo) * s, z)
        return jnp.where(self.positive, jnp.exp(u), u)

    def to_internal(self, x):
        u = jnp.where(self.positive, jnp.log(jnp.where(self.positive, x, 1.0)), x)
        lo = jnp.where(self.bounded, self.lower, 0.0)
        hi = jnp.where(self.bounded, self.upper, 1.0)
        s = jnp.clip((u - lo) / (hi - lo), 1e-12, 1 - 1e-12)
        return jnp.where(self.bounded, jnp.log(s) - jnp.log1p(-s), u)


def make_transform(params: list[Parameter], x0, bounds: dict | None = None) -> Transform:
    """The ``Transform`` of the parameters, with optional ``bounds`` {label or name: (lo, hi)}.

    **Raises:** ``ValueError`` if a bound names no chosen parameter, if lo >= hi, if a positive
    parameter's bound or value is not > 0, or if the start lies outside its bounds.
    """
    bounds = dict(bounds or {})
    labs = labels(params)
    positive = np.concatenate([np.full(p.size, p.positive) for p in params])
    names = [p.name for p in params for _ in range(p.size)]
    lower = np.full(len(labs), -np.inf)
    upper = np.full(len(labs), np.inf)
    for key, (lo, hi) in bounds.items():
        hits = [i for i, (lab, nm) in enumerate(zip(labs, names)) if key in (lab, nm)]
        if not hits:
            raise ValueError(
                f"bounds: {key!r} is not one of the chosen parameters ({', '.join(labs)})"
            )
        lo = -np.inf if lo is None else float(lo)
        hi = np.inf if hi is None else float(hi)
        if not lo < hi:
            raise ValueError(f"bounds: {key} = ({lo}, {hi}): the lower bound must be < the upper")
        lower[hits], upper[hits] = lo, hi
    x0 = np.asarray(x0, float)
    for i, lab in enumerate(labs):
        if positive[i] and not x0[i] > 0:
            raise ValueError(
                f"{lab} = {x0[i]:g}: must be > 0 to be optimized (it is optimized in log space)"
            )
        if not lower[i] <= x0[i] <= upper[i]:
            raise ValueError(
                f"{lab} = {x0[i]:g}: the start lies outside its bounds ({lower[i]}, {upper[i]})"
            )
        if positive[i] and lower[i] <= 0:
            lower[i] = -np.inf if np.isinf(upper[i]) else min(0.0, lower[i])
    both = np.isfinite(lower) & np.isfinite(upper)
    one_sided = (np.isfinite(lower) | np.isfinite(upper)) & ~both
    if one_sided.any():
        # A one-sided bound: close it far away so the logistic map applies (optimizers stay put).
        i = np.where(one_sided)[0]
        span = np.maximum(np.abs(x0[i]) * 1e3, 1e3)
        lower[i] = np.where(np.isfinite(lower[i]), lower[i], x0[i] - span)
        upper[i] = np.where(np.isfinite(upper[i]), upper[i], x0[i] + span)
    bounded = np.isfinite(lower) & np.isfinite(upper)
    with np.errstate(divide="ignore", invalid="ignore"):
        lo_u = np.where(positive & bounded, np.log(np.where(lower > 0, lower, 1e-300)), lower)
        hi_u = np.where(positive & bounded, np.log(np.where(upper > 0, upper, 1.0)), upper)
    lo_u = np.where(bounded, lo_u, 0.0)
    hi_u = np.where(bounded, hi_u, 1.0)
    return Transform(
        jnp.asarray(positive), jnp.asarray(lo_u), jnp.asarray(hi_u), jnp.asarray(bounded)
    )


def model_tuple(sat: Satellite, orbit, ic: InitialConditions | None):
    return (sat, orbit, InitialConditions() if ic is None else ic)


__all__ = [
    "unit_of",
    "PARAMETER_NAMES",
    "PHYSICAL_PARAMETERS",
    "Parameter",
    "Transform",
    "get_vector",
    "labels",
    "make_transform",
    "parse_parameters",
    "set_parameters",
    "set_vector",
]
