"""Stability maps: the linearised modes over a two-parameter grid (``flexsat stability``).

For every point of a grid of two parameters the relative equilibrium on the circular orbit is
solved and linearised (``flexsat.state_matrix``, closed around the configured torque law), the
state matrices of all points are built by one ``jax.vmap`` (in chunks of ``chunk`` points), and
their eigenvalues lambda are taken (batched LAPACK). Each point gets

- `max_real_part` = max Re(lambda) (rad/s): > 0 is an exponentially growing motion;
- `min_damping` = min over the modes of zeta = -Re(lambda) / |lambda|: the least-damped mode's
  damping ratio (negative where unstable);
- `stable` = max Re(lambda) <= `tol` n, n the orbital rate;
- `status`: ``0`` ``"ok"``; ``1`` ``"singular"`` (k1 k3 = 1: no inertia has those ratios);
  ``2`` ``"non-physical hub inertia"`` (the point implies a hub inertia that is not positive or
  breaks the triangle inequality, which ``Hub`` refuses). Masked points (status != 0) are not
  linearised (a valid point stands in for them in the batch, so no NaN or inf reaches LAPACK);
  there `stable` is False and `max_real_part`, `min_damping` are NaN.

A rigid, undamped satellite is at best *marginally* stable: its eigenvalues are purely imaginary,
and in floating point their real parts are ~ eps |A| / |lambda| instead of 0 (up to ~1e-9 n for
booms 1e5 times stiffer than the orbit). Hence the tolerance: `tol` = 1e-6 by default, far above
the round-off and far below the growth rates of the instabilities (~0.01 n and more a few grid
steps inside an unstable region; they grow like the square root of the distance from a boundary
where two frequencies merge).

Parameters (``NAME`` in ``--grid NAME=lo:hi:n``):

- any name of ``flexsat.PARAMETER_NAMES`` that is a scalar or indexed (``bending_stiffness``,
  ``tip_mass``, ``hub_inertia[0]``, ``semi_major_axis`` ...), SI units;
- ``k1``, ``k3``: the inertia ratios k1 = (I2 - I3) / I1, k3 = (I2 - I1) / I3 of the total
  undeformed inertia I about the centre of mass (x2 the orbit normal, x3 the local vertical, the
  along-track orientation), set through the hub inertia with I2 kept at the base satellite's
  value: I1 = I2 (1 - k3) / (1 - k1 k3), I3 = I2 (1 - k1) / (1 - k1 k3), J_hub = I - I_booms.
  The hub inertia must stay positive: use light booms (the rigid, hub-dominated limit);
- ``control.rate_gain`` (N m s, all three axes), ``control.wheel_momentum`` (N m s): the gains of
  the ``[control]`` torque laws (``flexsat._physics._control``).

Classical rigid-body regions (along-track, circular orbit; Hughes, Spacecraft Attitude Dynamics,
sec. 9.3; DeBra and Delp 1961): pitch is stable iff I1 > I3, i.e. k1 > k3; roll-yaw iff
k1 k3 > 0 and 1 + 3 k1 + k1 k3 > 4 sqrt(k1 k3). Both hold in the Lagrange region k1 > k3 > 0
(I2 > I1 > I3) and in the DeBra-Delp region (k3 < k1 < 0 below the curve).
"""

from __future__ import annotations

import dataclasses
import re

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._numerics._inputs import check_model
from .._numerics._linear import state_matrix
from .._numerics._parameters import REGISTRY, parse_parameters, set_vector
from .._physics._checks import require_x64
from .._physics._coefficients import coefficients
from .._physics._control import BiasWheel, RateDamping, check_linearisable, component_laws
from .._physics._dynamics import SumTorque, torque_law_or_none
from .._physics._initial import InitialConditions
from .._physics._orbit import Orbit, circular_orbit
from .._physics._satellite import Satellite
from .._numerics._exports import exported
from .._numerics._progress import reporter

CONTROL_PARAMETERS = {"control.rate_gain": RateDamping, "control.wheel_momentum": BiasWheel}
INERTIA_RATIOS = ("k1", "k3")
STATUS_NAMES = ("ok", "singular", "non-physical hub inertia")
OK, SINGULAR, NON_PHYSICAL = 0, 1, 2

_GRID_RE = re.compile(
    r"^\s*([A-Za-z_][\w.]*(?:\[\d+\])?)\s*=\s*([^:]+):([^:]+):(\d+)(?::(lin|log))?\s*$"
)


def parse_grid(text: str):
    """``"NAME=lo:hi:n"`` (or ``...:n:log`` for log spacing) -> ``(NAME, values (n,))``.

    **Raises:** ``ValueError`` (one line) for bad syntax, n < 2, lo >= hi, or log with lo <= 0.
    """
    m = _GRID_RE.match(text)
    if m is None:
        raise ValueError(f"--grid {text!r}: expected NAME=lo:hi:n or NAME=lo:hi:n:log")
    name, lo, hi, n, spacing = m.groups()
    try:
        lo, hi = float(lo), float(hi)
    except ValueError:
        raise ValueError(f"--grid {text!r}: lo and hi must be numbers") from None
    n = int(n)
    if n < 2:
        raise ValueError(f"--grid {text!r}: n = {n} must be an integer >= 2")
    if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
        raise ValueError(f"--grid {text!r}: need finite lo < hi")
    if spacing == "log":
        if lo <= 0:
            raise ValueError(f"--grid {text!r}: log spacing needs lo > 0")
        return name, np.geomspace(lo, hi, n)
    return name, np.linspace(lo, hi, n)


def _check_names(names, sat, orbit, law):
    if len(names) != 2 or names[0] == names[1]:
        raise ValueError(f"stability: give two different grid parameters, got {list(names)}")
    model = (sat, orbit, InitialConditions())
    for name in names:
        if name in INERTIA_RATIOS:
            continue
        if name in CONTROL_PARAMETERS:
            cls = CONTROL_PARAMETERS[name]
            if not any(isinstance(x, cls) for x in component_laws(law)):
                raise ValueError(
                    f"stability: grid parameter {name} needs that law in the [control] table "
                    f"(give {name.split('.')[1]} a non-zero value)"
                )
            continue
        try:
            (p,) = parse_parameters([name], model)
        except ValueError as err:
            raise ValueError(
                f"stability: {err}; or k1, k3, {', '.join(CONTROL_PARAMETERS)}"
            ) from None
        if p.size != 1:
            raise ValueError(f"stability: {name} is a vector; index one entry ({name}[0])")
        if p.name.startswith("initial_"):
            raise ValueError(f"stability: {name} is an initial condition, not a model parameter")
    check_linearisable(law, "stability", "map")


def _apply(sat: Satellite, orbit: Orbit, law, names, values):
    """The model with the two grid parameters set (traceable: values may be tracers)."""
    model = (sat, orbit, InitialConditions())
    ratios = {}
    for name, v in zip(names, values):
        if name in INERTIA_RATIOS:
            ratios[name] = v
        elif name not in CONTROL_PARAMETERS:
            params = parse_parameters([name], model)
            model = set_vector(model, params, jnp.atleast_1d(v))
    sat, orbit = model[0], model[1]
    if ratios:
        base = jnp.diag(coefficients(sat).theta0)  # total inertia, body axes (kg m^2)
        booms = base - sat.hub.inertia  # independent of the hub inertia
        k1 = ratios.get("k1", (base[1] - base[2]) / base[0])
        k3 = ratios.get("k3", (base[1] - base[0]) / base[2])
        i2 = base[1]
        den = 1.0 - k1 * k3
        total = jnp.stack([i2 * (1.0 - k3) / den, i2, i2 * (1.0 - k1) / den])
        sat = eqx.tree_at(lambda s: s.hub.inertia, sat, total - booms)
    new_laws = []
    for x in component_laws(law):
        for name, v in zip(names, values):
            if name == "control.rate_gain" and isinstance(x, RateDamping):
                x = eqx.tree_at(lambda m: m.gain, x, jnp.broadcast_to(v, jnp.shape(x.gain)))
            if name == "control.wheel_momentum" and isinstance(x, BiasWheel):
                x = eqx.tree_at(lambda m: m.momentum, x, jnp.asarray(v, float))
        new_laws.append(x)
    law = new_laws[0] if len(new_laws) == 1 else SumTorque(tuple(new_laws))
    return sat, orbit, law


@dataclasses.dataclass(frozen=True)
class StabilityMap:
    """A two-parameter stability map (see the module docstring).

    `names` (2,), `values` (two arrays), `max_real_part` (n1, n2) (rad/s), `min_damping`
    (n1, n2), `stable` (n1, n2) bool, `orbital_rate` n (rad/s), `tol` (in units of n),
    `orientation`, `status` (n1, n2) int8 (codes of ``STATUS_NAMES``; ``valid`` is status 0).
    """

    names: tuple
    values: tuple
    max_real_part: np.ndarray
    min_damping: np.ndarray
    stable: np.ndarray
    orbital_rate: float
    tol: float
    orientation: str
    status: np.ndarray

    @property
    def valid(self) -> np.ndarray:
        """(n1, n2) bool: the points that were linearised (status ``"ok"``)."""
        return self.status == OK

    def counts(self) -> dict:
        """``{status name: number of points}`` over the grid, every name included."""
        return {name: int(np.sum(self.status == code)) for code, name in enumerate(STATUS_NAMES)}

    def as_dict(self) -> dict:
        def nan_to_none(a):  # JSON has no NaN: masked points are null
            return np.where(np.isnan(a), None, a).tolist()

        return {
            "names": list(self.names),
            # {grid name or key: unit}; the grid names' units are those of their parameters
            "units": {
                **{n: parameter_units(n) for n in self.names},
                "max_real_part_rad_s": "1/s",
                "min_damping": "1",
                "orbital_rate_rad_s": "rad/s",
                "tol": "orbital rate n (max Re(lambda) <= tol * n)",
            },
            "values": [list(map(float, v)) for v in self.values],
            "max_real_part_rad_s": nan_to_none(self.max_real_part),
            "min_damping": nan_to_none(self.min_damping),
            "stable": self.stable.tolist(),
            "status": self.status.tolist(),
            "status_names": list(STATUS_NAMES),
            "orbital_rate_rad_s": self.orbital_rate,
            "tol": self.tol,
            "orientation": self.orientation,
        }

    def to_xarray(self):
        """An ``xarray.Dataset`` over the grid (``flexsat.io``'s layout)."""
        return exported("stability_map.to_xarray")(self)


def parameter_units(name: str) -> str:
    """The SI unit of a grid parameter (``"1"`` for k1, k3), as the NetCDF file writes it."""
    if name in INERTIA_RATIOS:
        return "1"
    if name in CONTROL_PARAMETERS:
        return "N m s"
    return REGISTRY[name.split("[")[0]].units


def _status(hub_inertia, k1k3):
    """Codes of ``STATUS_NAMES`` from the implied hub inertias (m, 3) and k1 k3 (m,) (or None)."""
    j = np.asarray(hub_inertia)
    with np.errstate(invalid="ignore"):
        ok = np.all(np.isfinite(j), axis=-1) & np.all(j > 0, axis=-1)
        for i in range(3):  # the triangle inequality exactly as ``Hub`` checks it
            ok &= j[:, i] <= j[:, (i + 1) % 3] + j[:, (i + 2) % 3] * (1 + 1e-12)
    status = np.where(ok, OK, NON_PHYSICAL).astype(np.int8)
    if k1k3 is not None:
        # 1 - k1 k3 at round-off from 0: the inertias blow up (or are 0/0)
        status[np.abs(1.0 - np.asarray(k1k3)) <= 1e-12] = SINGULAR
    return status


def _eig_summary(amats, n_rate):
    lam = np.linalg.eigvals(amats)
    max_re = lam.real.max(axis=-1)
    mag = np.abs(lam)
    zeta = np.where(mag > 1e-12 * n_rate, -lam.real / np.where(mag > 0, mag, 1.0), np.inf)
    return max_re, zeta.min(axis=-1)


def stability_map(
    sat: Satellite,
    orbit: Orbit,
    grid: dict,
    orientation: str = "along_track",
    torque_law=None,
    *,
    tol: float = 1e-6,
    chunk: int = 512,
    progress=False,
) -> StabilityMap:
    """The stability map over a grid of two parameters.

    **Arguments:**

    - `sat`, `orbit`: the base model (an elliptic orbit is replaced by the circular one of the
      same semi-major axis, as in ``flexsat.modes``).
    - `grid`: ``{name: values}`` with two entries (see the module docstring for the names).
    - `orientation`: the nominal attitude.
    - `torque_law`: the closed-loop control law (``RateDamping``, ``BiasWheel``, ...), or ``None``.
    - `tol`: stability tolerance on max Re(lambda), in units of the orbital rate.
    - `chunk`: grid points per vmapped batch.
    - `progress`: ``True`` for a line on stderr after each batch (points done of the valid
      ones), or a callable taking that line; default off.

    **Returns:** a ``StabilityMap``; points masked as singular or non-physical (its `status`)
    are not linearised.

    **Raises:** ``ValueError`` for unknown or unsuitable parameter names.
    """
    require_x64("stability_map")
    check_model("stability_map", sat, orbit)
    law = torque_law_or_none(torque_law)
    names = tuple(grid)
    _check_names(names, sat, orbit, law)
    v0, v1 = (np.asarray(grid[k], float) for k in names)
    p0, p1 = np.meshgrid(v0, v1, indexing="ij")
    pts = np.stack([p0.ravel(), p1.ravel()], axis=1)
    orbit = circular_orbit(orbit)

    # The implied hub inertia of every point first (no LAPACK): masked points never reach it.
    hub = jax.jit(jax.vmap(lambda v: _apply(sat, orbit, law, names, (v[0], v[1]))[0].hub.inertia))
    k1k3 = None
    if set(INERTIA_RATIOS) <= set(names):
        k1k3 = pts[:, names.index("k1")] * pts[:, names.index("k3")]
    status = _status(hub(jnp.asarray(pts)), k1k3)
    valid = status == OK

    @jax.jit
    def batch(values):
        def one(v):
            s, o, tl = _apply(sat, orbit, law, names, (v[0], v[1]))
            return state_matrix(s, o, orientation, tl)[0]

        return jax.vmap(one)(values)

    n_rate = float(orbit.mean_motion)
    max_re = np.full(len(pts), np.nan)
    zeta = np.full(len(pts), np.nan)
    todo = np.flatnonzero(valid)
    chunk = max(1, min(int(chunk), len(todo)))
    report = reporter(progress, "stability", total=len(todo))
    for start in range(0, len(todo), chunk):
        idx = todo[start : start + chunk]
        part = pts[idx]
        pad = chunk - len(part)
        amats = np.asarray(batch(jnp.asarray(np.concatenate([part, part[-1:].repeat(pad, 0)]))))
        max_re[idx], zeta[idx] = _eig_summary(amats[: len(part)], n_rate)
        if report is not None:
            done, masked = start + len(part), len(pts) - len(todo)
            report(f"{done} of {len(todo)} points done ({masked} masked)", done=done)
    if report is not None:
        report.close()
    max_re = max_re.reshape(p0.shape)
    zeta = zeta.reshape(p0.shape)
    with np.errstate(invalid="ignore"):
        stable = valid.reshape(p0.shape) & (max_re <= tol * n_rate)
    return StabilityMap(
        names=names,
        values=(v0, v1),
        max_real_part=max_re,
        min_damping=zeta,
        stable=stable,
        orbital_rate=n_rate,
        tol=float(tol),
        orientation=orientation,
        status=status.reshape(p0.shape),
    )


def classical_boundaries(k1):
    """The DeBra-Delp roll-yaw boundary 1 + 3 k1 + k1 k3 = 4 sqrt(k1 k3) in the third quadrant:
    k3 = (2 - sqrt(3 (1 - k1)))^2 / k1 for -1/3 < k1 < 0 (NaN elsewhere). For the plots."""
    k1 = np.asarray(k1, float)
    with np.errstate(invalid="ignore", divide="ignore"):
        k3 = (2.0 - np.sqrt(3.0 * (1.0 - k1))) ** 2 / k1
    return np.where((k1 > -1.0 / 3.0) & (k1 < 0), k3, np.nan)


__all__ = [
    "STATUS_NAMES",
    "StabilityMap",
    "classical_boundaries",
    "parameter_units",
    "parse_grid",
    "stability_map",
]
