"""The linear model about the relative equilibrium, for control design: ``linear_model``.

Second-order form, generalized coordinates p = (dtheta, q) (3 + N), dtheta the small rotation
(rad, body axes) of the body from its equilibrium attitude (quat = quat_eq (x) normalize(1,
dtheta / 2)) and q (m) the N = 4n modal coordinates; velocities p' = (dtheta', q'), with
dtheta' = w_rel = w - n C z2 the body rate relative to the orbital frame (rad/s, body axes):

    M p'' + D_damping p' + K p = E tau + ...,        D_damping = D_structural + G + D_control,

M = M(q_eq) the generalized mass matrix at the equilibrium (``_dynamics.mass_matrix``),
D_structural = blockdiag(0, D_boom) the booms' modal (and root) damping, G the gyroscopic part of
the open-loop velocity terms (skew-symmetric: the orbital rotation, the hub's spin n), D_control
and K_control what a closed ``[control]`` law adds, E = [I3; 0] a body torque tau (N m). The
state is x = (p, p') = (dtheta, q, dtheta', q'), so

    x' = A x + B u,  A = [[0, I], [-M^-1 K, -M^-1 D_damping]],  y = C x + D u,

u = (tau, control commands), y = (pitch, yaw, roll, tip deflections) minus their equilibrium
values; D = 0 (outputs, inputs), no input reaches an output directly. The damping matrix is
`D_damping`, never `D`: in the files (and python-control, MATLAB) `D` is the feedthrough of the
state-space quadruple. A is the Jacobian of the full nonlinear vector field
(``_dynamics.vector_field``) in these coordinates, obtained by forward-mode differentiation, B its
Jacobian in the inputs and C that of the observables (``_observables``); M is the model's mass
matrix and D_damping, K follow from A's lower blocks. The coordinates differ from
``state_matrix``'s x = (dtheta, w, q, q') by the invertible map w = dtheta' + n C(dtheta) z2, so
A has the same eigenvalues as ``state_matrix``'s (and ``modes``').

Control inputs, where the torque law has the ready laws of ``_control``: a rate command w_c
(rad/s, 3) of ``RateDamping`` (M^C = -K_d (w_meas - w_c)), and a change dh (N m s) of a
``BiasWheel``'s momentum (M^C = -w x (h + dh) x2). The law itself is closed in A; the open loop
is `A_open`, and the law's linearisation F (torque = F x) gives A = A_open + B_torque F.
"""

from __future__ import annotations

import dataclasses
import warnings

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._physics._attitude import (
    dcm_from_quat,
    nominal_dcm,
    quat_conjugate,
    quat_multiply,
)
from .._physics._checks import require_x64
from .._physics._coefficients import Coefficients, coefficients
from .._physics._control import BiasWheel, RateDamping, check_linearisable, component_laws
from .._physics._dynamics import (
    AbstractTorqueLaw,
    Params,
    State,
    mass_matrix,
    split_state,
    torque_law_or_none,
    vector_field,
)
from .._physics._modes import mode_functions
from .._physics._observables import (
    attitude_angles,
    coordinate_names,
    coordinate_units,
    deprecated_coordinate_names,
    tip_deflection,
)
from .._physics._orbit import Orbit, circular_orbit
from .._physics._satellite import Booms, Satellite
from .._physics._spring_modes import spring_mode_functions
from .._version import __version__
from ._exports import exported
from ._inputs import check_model, refuse_traced
from ._linear import damping_ratios, equilibrium

SCHEMA = "flexsat-linear-model-1"
OUTPUT_NAMES = (
    "pitch",
    "yaw",
    "roll",
    *(f"tip_deflection_b{b}_x{i}" for b in (1, 2) for i in (1, 2, 3)),
)
OUTPUT_UNITS = ("rad", "rad", "rad", *(["m"] * 6))

_GEN_FORCE = "rows: N m (attitude), N (modal)"
# The units of every array of a ``LinearModel`` (by block where an array mixes coordinates).
UNITS: dict[str, str] = {
    "M": "kg m^2 | kg m | kg (attitude-attitude | attitude-modal | modal-modal blocks)",
    "D_damping": "N m s/rad | N s | N s/m (blocks as M; total velocity matrix)",
    "D_structural": "as D_damping: the booms' modal and root damping",
    "G": "as D_damping: gyroscopic (skew-symmetric) open-loop velocity terms",
    "D_control": "as D_damping: velocity terms of the closed [control] law",
    "K": "N m/rad | N | N/m (blocks as M; total stiffness)",
    "K_control": "as K: stiffness terms of the closed [control] law",
    "A": "1/s (state derivative units per state units, see x_units)",
    "A_open": "as A: without the [control] law",
    "B": "state derivative units per input units (see x_units, u_units)",
    "B_torque": "rad/s^2 per N m (attitude rows), m/s^2 per N m (modal rows)",
    "B_control": "state derivative units per control input units (see u_units)",
    "F_control": "N m per state unit: the [control] law's torque = F_control x",
    "C": "output units per state units (see y_units, x_units)",
    "D": "output units per input units (see y_units, u_units): zero, no feedthrough",
    "y_equilibrium": "rad (angles), m (tip deflections)",
    "eigenvalues": "rad/s (complex)",
    "eigenvectors": "state units (see x_units); columns, unit 2-norm",
    "frequencies_rad_s": "rad/s (|eigenvalue|)",
    "damping_ratios": "1 (-Re / |eigenvalue|)",
    "s_over_L": "1 (position along the boom / boom length)",
    "mode_shapes": "m per unit eigenvector (eigenvector, boom, plane [in, out], s_over_L)",
    "equilibrium_shape": "m (boom, plane [in, out], s_over_L): static deflection",
    "equilibrium_quaternion": "1 (scalar first, orbital to body)",
    "equilibrium_omega": "rad/s (inertial body rate, body axes)",
    "equilibrium_q": "m",
    "equilibrium_tip_deflection": "m (boom, body axis)",
    "orbital_rate_rad_s": "rad/s",
    "max_real_part_rad_s": "rad/s",
}

# The arrays of the files, in file order: the fields, and `D` the state-space feedthrough.
ARRAYS = tuple(UNITS)
# The arrays of the files that are not fields of the same name (derived from the fields).
_DERIVED = {"D": "D_feedthrough"}
# The name fields (tuples of str) and their meaning.
NAMES = ("q_names", "q_units", "x_names", "x_units", "u_names", "u_units", "y_names", "y_units")


@dataclasses.dataclass(frozen=True, eq=False)
class LinearModel:
    """The linear model about the relative equilibrium (module docstring): numpy arrays.

    **Fields:** `M`, `D_damping`, `D_structural`, `G`, `D_control`, `K`, `K_control`
    ((3+N, 3+N)); `A`, `A_open` ((2(3+N),) * 2); `B` (2(3+N), 3 + k) = [`B_torque` |
    `B_control`]; `F_control` (3, 2(3+N)); `C` (9, 2(3+N)); `y_equilibrium` (9,); `eigenvalues`
    (2(3+N),) ascending in |lambda| (conjugate pairs: positive imaginary part first),
    `eigenvectors` (columns), `frequencies_rad_s`, `damping_ratios`; `s_over_L` (m,),
    `mode_shapes` (2(3+N), 2, 2, m) the boom deflection of each eigenvector (boom, plane
    [in-plane t_b, out-of-plane x2], s/L), `equilibrium_shape` (2, 2, m); the equilibrium
    (`equilibrium_quaternion`, `equilibrium_omega`, `equilibrium_q`,
    `equilibrium_tip_deflection`); `orbital_rate_rad_s`,
    `max_real_part_rad_s`; `stable` (max Re(lambda) <= 1e-6 n, as ``modes``); the names and units
    of q, x, u and y (``NAMES``); `orientation`, `config_toml` (the configuration used, or ""),
    `flexsat_version`, `schema`.

    `D_feedthrough` is the state-space D, zero (9, 3 + k); the files name it `D`, so that
    ``(A, B, C, D)`` is the quadruple python-control and MATLAB take. `D` on the object is the
    damping matrix's former name, kept for one release (``DeprecationWarning``).

    `units` gives the unit of every array (``UNITS``). ``save(path)`` writes ``.npz``, ``.mat``
    or ``.json`` (``flexsat.io.save_linear_model``); ``to_statespace()`` a
    ``control.StateSpace``.
    """

    M: np.ndarray
    D_damping: np.ndarray
    D_structural: np.ndarray
    G: np.ndarray
    D_control: np.ndarray
    K: np.ndarray
    K_control: np.ndarray
    A: np.ndarray
    A_open: np.ndarray
    B: np.ndarray
    B_torque: np.ndarray
    B_control: np.ndarray
    F_control: np.ndarray
    C: np.ndarray
    y_equilibrium: np.ndarray
    eigenvalues: np.ndarray
    eigenvectors: np.ndarray
    frequencies_rad_s: np.ndarray
    damping_ratios: np.ndarray
    s_over_L: np.ndarray
    mode_shapes: np.ndarray
    equilibrium_shape: np.ndarray
    equilibrium_quaternion: np.ndarray
    equilibrium_omega: np.ndarray
    equilibrium_q: np.ndarray
    equilibrium_tip_deflection: np.ndarray
    orbital_rate_rad_s: float
    max_real_part_rad_s: float
    q_names: tuple
    q_units: tuple
    x_names: tuple
    x_units: tuple
    u_names: tuple
    u_units: tuple
    y_names: tuple
    y_units: tuple
    stable: bool
    orientation: str = "along_track"
    config_toml: str = ""
    flexsat_version: str = __version__
    schema: str = SCHEMA

    @property
    def units(self) -> dict[str, str]:
        return dict(UNITS)

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def D_feedthrough(self) -> np.ndarray:
        """The state-space D (outputs, inputs) of y = C x + D u: zero (the files' `D`)."""
        return np.zeros((self.C.shape[0], self.B.shape[1]))

    @property
    def D(self) -> np.ndarray:
        """Deprecated: the damping matrix `D_damping` under its former name."""
        warnings.warn(
            "LinearModel.D is the damping matrix's former name: use D_damping (the files' D is "
            "the state-space feedthrough, D_feedthrough here); LinearModel.D will be removed",
            DeprecationWarning,
            stacklevel=2,
        )
        return self.D_damping

    def arrays(self) -> dict[str, np.ndarray]:
        """Every array of the files by name (``ARRAYS`` order: the array fields, `D` the
        feedthrough `D_feedthrough`; the two scalars as 0-d arrays)."""
        return {name: np.asarray(getattr(self, _DERIVED.get(name, name))) for name in ARRAYS}

    def save(self, path):
        """Write the model to `path`: ``.npz``, ``.mat`` (needs scipy) or ``.json`` by suffix,
        atomically (``flexsat.io.save_linear_model``). **Returns:** the path."""
        return exported("linear_model.save")(self, path)

    def _save_as(self, path, suffix):
        from pathlib import Path

        if Path(path).suffix.lower() != suffix:
            raise ValueError(f"{path}: the file name must end in {suffix}")
        return self.save(path)

    def to_npz(self, path):
        """``save`` to a ``.npz`` file."""
        return self._save_as(path, ".npz")

    def to_mat(self, path):
        """``save`` to a MATLAB ``.mat`` file (needs scipy)."""
        return self._save_as(path, ".mat")

    def to_json(self, path):
        """``save`` to a ``.json`` file."""
        return self._save_as(path, ".json")

    def to_statespace(self, inputs: str = "all"):
        """``control.StateSpace(A, B, C, D)`` (the python-control package; D = 0).

        `inputs`: ``"all"`` (B: the body torques, then the control commands) or ``"torque"``
        (`B_torque` only). Input, output and state names are set.

        **Raises:** ``ImportError`` if python-control is not installed.
        """
        try:
            import control
        except ImportError:
            raise ImportError(
                "LinearModel.to_statespace needs the python-control package: pip install control"
            ) from None
        if inputs not in ("all", "torque"):
            raise ValueError(f"inputs = {inputs!r}: must be 'all' or 'torque'")
        b = self.B if inputs == "all" else self.B_torque
        names = self.u_names if inputs == "all" else self.u_names[:3]
        return control.ss(
            self.A,
            b,
            self.C,
            self.D_feedthrough[:, : b.shape[1]],
            inputs=list(names),
            outputs=list(self.y_names),
            states=list(self.x_names),
        )


def _state_names(q_names: tuple) -> tuple:
    """x = (p, p'): the names of p, then the same with ``_dot``."""
    return q_names + tuple(f"{name}_dot" for name in q_names)


# Written into the files beside the names for one release: the older spelling of `q_names` and
# `x_names` (``dtheta_1``, ``q_b1_in_1``; docs/linearize.md). Reading ignores them.
DEPRECATED_NAMES = ("q_names_deprecated", "x_names_deprecated")


def deprecated_names(model: LinearModel) -> dict[str, tuple]:
    """`q_names` and `x_names` of `model` in the older spelling (``DEPRECATED_NAMES``)."""
    n = (len(model.q_names) - 3) // 4
    old = deprecated_coordinate_names(n)
    return {"q_names_deprecated": old, "x_names_deprecated": _state_names(old)}


class _Driven(AbstractTorqueLaw):
    """The torque law `law` plus the inputs u = (body torque (3), control commands)."""

    law: eqx.Module
    u: jax.Array

    def __call__(self, t, state: State, dcm, coeffs, orbit):
        torque = self.law(t, state, dcm, coeffs, orbit) + self.u[:3]
        i = 3
        for part in component_laws(self.law):
            if isinstance(part, RateDamping):
                torque = torque + part.gain * self.u[i : i + 3]
                i += 3
            elif isinstance(part, BiasWheel):
                torque = torque - jnp.cross(state.omega, jnp.array([0.0, 1.0, 0.0]) * self.u[i])
                i += 1
        return torque


def _control_inputs(law) -> tuple[tuple, tuple]:
    names, units = [], []
    for part in component_laws(law):
        if isinstance(part, RateDamping):
            names += [f"rate_command_{i}" for i in (1, 2, 3)]
            units += ["rad/s"] * 3
        elif isinstance(part, BiasWheel):
            names.append("wheel_momentum")
            units.append("N m s")
    return tuple(names), tuple(units)


def _attitude(quat_eq, dth):
    # normalize(1, dtheta/2), as state_matrix: exp(dtheta/2) to first order, smooth at zero.
    dq = jnp.concatenate([jnp.ones(1), 0.5 * dth])
    return quat_multiply(quat_eq, dq / jnp.linalg.norm(dq))


def _field(x, u, coeffs: Coefficients, orbit: Orbit, quat_eq, law):
    """x' of x = (dtheta, q, dtheta', q') with inputs u, from the full vector field."""
    big_n = coeffs.n_coordinates
    nd = 3 + big_n
    dth, q, dthd, qd = x[:3], x[3:nd], x[nd : nd + 3], x[nd + 3 :]
    quat = _attitude(quat_eq, dth)
    z2 = dcm_from_quat(quat)[:, 1]  # the orbit normal in body axes
    n_rate = orbit.mean_motion
    w = dthd + n_rate * z2  # dtheta' = w_rel (circular orbit: nu' = n)
    y = jnp.concatenate([quat, w, q, qd, jnp.zeros(1)])
    dy = vector_field(0.0, y, Params(coeffs, orbit, _Driven(law, u)))
    s = split_state(dy, big_n)
    dth_dot = 2.0 * quat_multiply(quat_conjugate(quat), s.quaternion)[1:]
    # d/dt w_rel = w' - n d/dt(C z2), and d/dt(C z2) = -w_rel x C z2 (z2 fixed in the orbit).
    dthd_dot = s.omega + n_rate * jnp.cross(w - n_rate * z2, z2)
    return jnp.concatenate([dth_dot, s.q, dthd_dot, s.qdot])


def _outputs(x, coeffs: Coefficients, quat_eq, orientation: str):
    big_n = coeffs.n_coordinates
    dcm = dcm_from_quat(_attitude(quat_eq, x[:3]))
    tips = tip_deflection(coeffs, x[3 : 3 + big_n])
    return jnp.concatenate([attitude_angles(dcm, orientation), tips.reshape(-1)])


def _law_torque(x, coeffs: Coefficients, orbit: Orbit, quat_eq, law):
    big_n = coeffs.n_coordinates
    nd = 3 + big_n
    quat = _attitude(quat_eq, x[:3])
    dcm = dcm_from_quat(quat)
    w = x[nd : nd + 3] + orbit.mean_motion * dcm[:, 1]
    state = State(quat, w, x[3:nd], x[nd + 3 :], jnp.zeros(()), jnp.zeros(0))
    return law(0.0, state, dcm, coeffs, orbit)


# Compiled apart from ``_matrices``: another grid recompiles only this small program.
@eqx.filter_jit
def _shapes_on_grid(booms: Booms, s):
    """phi_a(s) of each plane (2, n, m): the shapes of the equations of motion."""
    n = booms.n_modes
    if booms.root_springs:
        kappa = booms.root_stiffness_planes * booms.length / booms.bending_stiffness
        return jax.vmap(
            lambda k: spring_mode_functions(booms.mode_shape, n, booms.mass_ratio, k, s)[0]
        )(kappa)
    phi = mode_functions(booms.mode_shape, n, booms.mass_ratio, s)[0]
    return jnp.stack([phi, phi])


@eqx.filter_jit
def _matrices(sat: Satellite, orbit: Orbit, orientation: str, law, n_inputs: int):
    coeffs = coefficients(sat)
    circ = circular_orbit(orbit)
    eq = equilibrium(sat, circ, orientation, coeffs)
    big_n = coeffs.n_coordinates
    x0 = jnp.concatenate([jnp.zeros(3), eq.q, jnp.zeros(3 + big_n)])
    u0 = jnp.zeros(n_inputs)
    a, b = jax.jacfwd(_field, argnums=(0, 1))(x0, u0, coeffs, circ, eq.quaternion, law)
    f_control = jax.jacfwd(_law_torque)(x0, coeffs, circ, eq.quaternion, law)
    # The law's torque enters the field additively, as the input torque does.
    a_open = a - b[:, :3] @ f_control
    c = jax.jacfwd(_outputs)(x0, coeffs, eq.quaternion, orientation)
    return {
        "A": a,
        "A_open": a_open,
        "B": b,
        "F_control": f_control,
        "C": c,
        "y_equilibrium": _outputs(x0, coeffs, eq.quaternion, orientation),
        "M": mass_matrix(coeffs, eq.q),
        "D_boom": coeffs.d,
        "equilibrium_quaternion": eq.quaternion,
        "equilibrium_omega": eq.omega,
        "equilibrium_q": eq.q,
        "equilibrium_tip_deflection": eq.tip_deflection,
        "orbital_rate_rad_s": circ.mean_motion,
    }


def _sorted_eig(a):
    lam, vecs = np.linalg.eig(a)
    order = np.lexsort((-lam.imag, np.round(np.abs(lam), 12)))
    return lam[order], vecs[:, order]


def linear_model(
    sat: Satellite,
    orbit: Orbit,
    orientation: str = "along_track",
    torque_law=None,
    grid_points: int = 21,
    config_toml: str = "",
) -> LinearModel:
    """The linear model about the relative equilibrium, for control design (module docstring).

    **Arguments:**

    - `sat`, `orbit`: the satellite and its orbit (an elliptic orbit is replaced, with a
      ``UserWarning``, by the circular orbit of the same semi-major axis, as in ``modes``).
    - `orientation`: ``"along_track"`` or ``"radial"``.
    - `torque_law`: a control law (``flexsat.NoTorque`` signature) closed in `A`, as in
      ``modes``; the ready laws' commands become inputs (``B_control``). The time-varying
      magnetic damper has no constant linearisation and is refused.
    - `grid_points`: samples of s/L in [0, 1] for the mode shapes (>= 2).
    - `config_toml`: the configuration text to record (the command line passes its own).

    **Returns:** a ``LinearModel`` (numpy; for derivatives with respect to parameters use
    ``flexsat.linearize``, which is differentiable).

    **Raises:** ``ValueError`` for a magnetic damper or `grid_points` < 2.
    """
    require_x64("linear_model")
    refuse_traced("linear_model", "use flexsat.linearize there (differentiable)", sat, orbit)
    check_model("linear_model", sat, orbit)
    nominal_dcm(orientation)
    check_linearisable(torque_law, "linear_model", "linear model")
    if int(grid_points) != grid_points or grid_points < 2:
        raise ValueError(f"grid_points = {grid_points!r}: must be an integer >= 2")
    if float(orbit.eccentricity) > 0:
        warnings.warn(
            f"linear_model: the orbit is elliptic (e = {float(orbit.eccentricity):g}); "
            "linearising on the circular orbit of the same semi-major axis",
            stacklevel=2,
        )
    law = torque_law_or_none(torque_law)
    c_names, c_units = _control_inputs(law)
    s = np.linspace(0.0, 1.0, int(grid_points))
    raw = {
        k: np.asarray(v)
        for k, v in _matrices(sat, orbit, orientation, law, 3 + len(c_names)).items()
    }
    n = sat.booms.n_modes
    nd = 3 + 4 * n
    mass = raw["M"]
    a, a_open = raw["A"], raw["A_open"]
    k_total, d_total = -mass @ a[nd:, :nd], -mass @ a[nd:, nd:]
    k_open, d_open = -mass @ a_open[nd:, :nd], -mass @ a_open[nd:, nd:]
    d_struct = np.zeros((nd, nd))
    d_struct[3:, 3:] = raw["D_boom"]
    lam, vecs = _sorted_eig(a)
    freq = np.abs(lam)
    zeta = damping_ratios(lam, a)
    phi = np.asarray(_shapes_on_grid(sat.booms, s))  # (plane, mode, s)
    qv = vecs[3:nd].T.reshape(-1, 2, 2, n)  # (eigenvector, boom, plane, mode)
    shapes = np.einsum("kbpa,pas->kbps", qv, phi)
    eq_shape = np.einsum("bpa,pas->bps", raw["equilibrium_q"].reshape(2, 2, n), phi)
    n_rate = float(raw["orbital_rate_rad_s"])
    max_re = float(lam.real.max())
    q_names, q_units = coordinate_names(n), coordinate_units(n)
    x_names = _state_names(q_names)
    x_units = q_units + tuple(f"{u}/s" for u in q_units)
    return LinearModel(
        M=mass,
        D_damping=d_total,
        D_structural=d_struct,
        G=d_open - d_struct,
        D_control=d_total - d_open,
        K=k_total,
        K_control=k_total - k_open,
        A=a,
        A_open=a_open,
        B=raw["B"],
        B_torque=raw["B"][:, :3],
        B_control=raw["B"][:, 3:],
        F_control=raw["F_control"],
        C=raw["C"],
        y_equilibrium=raw["y_equilibrium"],
        eigenvalues=lam,
        eigenvectors=vecs,
        frequencies_rad_s=freq,
        damping_ratios=zeta,
        s_over_L=s,
        mode_shapes=shapes,
        equilibrium_shape=eq_shape,
        equilibrium_quaternion=raw["equilibrium_quaternion"],
        equilibrium_omega=raw["equilibrium_omega"],
        equilibrium_q=raw["equilibrium_q"],
        equilibrium_tip_deflection=raw["equilibrium_tip_deflection"],
        orbital_rate_rad_s=n_rate,
        max_real_part_rad_s=max_re,
        q_names=q_names,
        q_units=q_units,
        x_names=x_names,
        x_units=x_units,
        u_names=("torque_1", "torque_2", "torque_3") + c_names,
        u_units=("N m",) * 3 + c_units,
        y_names=OUTPUT_NAMES,
        y_units=OUTPUT_UNITS,
        stable=bool(max_re <= 1e-6 * n_rate),
        orientation=orientation,
        config_toml=str(config_toml),
    )
