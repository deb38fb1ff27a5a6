"""Relative equilibrium, linearisation and natural modes on a circular orbit.

On a circular orbit of radius a (mean motion n = sqrt(mu / a^3)) the satellite has a relative
equilibrium fixed in the orbital frame: attitude C_eq (the nominal one, corrected by the solve if
the design is not symmetric), body rate w = n C_eq z2, and a static boom deflection q_eq under
the gravity-gradient and centrifugal loads (non-zero for swept booms, g != 0). It is found by
Newton's method on the static equations f(w, q, q' = 0) = 0 (``_dynamics.forces``), with implicit
derivatives (``jax.lax.custom_root``), so it is differentiable in every parameter.

The linearisation is the Jacobian of the full vector field in the coordinates
x = (dtheta, w, q, q') about that equilibrium, with the attitude perturbed as
quat = quat_eq (x) exp(dtheta / 2) and dtheta' = 2 vec(quat^-1 (x) quat'). Its eigenvalues
lambda give the natural frequencies |lambda| (rad/s) and damping ratios -Re(lambda) / |lambda|.
Elliptic orbits have no fixed equilibrium: ``modes`` then warns and analyses the circular orbit of
the same semi-major axis.

Mode labels come from where the mode's (mass-weighted) displacement lives: ``pitch`` (about the
orbit normal, body x2), ``roll/yaw`` (body x1, x3), or boom bending ``in-plane``/``out-of-plane``
(in the x1-x3 plane of the booms or along x2), ``symmetric`` (mirror-symmetric under x3 -> -x3:
the bow shape that moves the centre of mass and is stiffened by hub recoil) or ``antisymmetric``
(the S shape that couples with rotation).
"""

from __future__ import annotations

import warnings

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._physics._attitude import (
    dcm_from_quat,
    nominal_dcm,
    quat_conjugate,
    quat_from_dcm,
    quat_multiply,
)
from .._physics._checks import require_x64
from .._physics._coefficients import Coefficients, coefficients
from .._physics._dynamics import (
    Params,
    forces,
    loads_initial_aux,
    torque_law_or_none,
    vector_field,
)
from .._physics._observables import coordinate_names, tip_deflection
from .._physics._orbit import Orbit, circular_orbit
from .._physics._satellite import Satellite
from ._inputs import check_model, guarded, refuse_traced


def _rotvec_quat(v):
    angle = jnp.sqrt(v @ v + 1e-300)
    half = 0.5 * angle
    return jnp.concatenate([jnp.atleast_1d(jnp.cos(half)), jnp.sin(half) / angle * v])


def _static_residual(x, coeffs: Coefficients, n_rate, quat_nom):
    dth, q = x[:3], x[3:]
    quat = quat_multiply(quat_nom, _rotvec_quat(dth))
    dcm = dcm_from_quat(quat)
    w = n_rate * dcm[:, 1]
    f_w, f_q, _, _ = forces(coeffs, w, q, jnp.zeros_like(q), dcm[:, 2], n_rate**2, jnp.zeros(3))
    return jnp.concatenate([f_w, f_q])


def _lstsq(a, b):
    # Least squares keeps a neutral direction (e.g. yaw when I1 = I2) at its starting value
    # instead of turning the whole solution into NaN.
    return jnp.linalg.lstsq(a, b)[0]


def _newton(residual, x0):
    def body(_, x):
        jac = jax.jacfwd(residual)(x)
        return x - _lstsq(jac, residual(x))

    return jax.lax.fori_loop(0, 12, body, x0)


class Equilibrium(eqx.Module):
    """Relative equilibrium on a circular orbit: `quaternion` (4,), `omega` (3,) (rad/s),
    `q` (N,) static modal deflection (m), `tip_deflection` (2, 3) of both tips (m, body axes,
    relative to the undeformed tips), `residual` (max |f| at the solution)."""

    quaternion: jax.Array
    omega: jax.Array
    q: jax.Array
    tip_deflection: jax.Array
    residual: jax.Array


def equilibrium(sat: Satellite, orbit: Orbit, orientation: str = "along_track", coeffs=None):
    """Solve for the relative equilibrium (differentiable, implicit derivatives)."""
    require_x64("equilibrium")
    check_model("equilibrium", sat, orbit, in_program=False)
    coeffs = coefficients(sat) if coeffs is None else coeffs
    n_rate = circular_orbit(orbit).mean_motion
    quat_nom = jnp.asarray(quat_from_dcm(nominal_dcm(orientation)))
    big_n = coeffs.n_coordinates

    def residual(x):
        return _static_residual(x, coeffs, n_rate, quat_nom)

    def solve(f, x0):
        return _newton(f, x0)

    def tangent_solve(g, y):
        return _lstsq(jax.jacfwd(g)(y), y)

    x = jax.lax.custom_root(residual, jnp.zeros(3 + big_n), solve, tangent_solve)
    quat = quat_multiply(quat_nom, _rotvec_quat(x[:3]))
    q = x[3:]
    return Equilibrium(
        quaternion=quat,
        omega=n_rate * dcm_from_quat(quat)[:, 1],
        q=q,
        tip_deflection=tip_deflection(coeffs, q),
        residual=jnp.max(jnp.abs(residual(x))),
    )


def state_matrix(
    sat: Satellite, orbit: Orbit, orientation: str = "along_track", torque_law=None, loads=()
):
    """The linearised system x' = A x, x = (dtheta, w, q, q', aux), and the equilibrium.

    `torque_law`: a control torque law (``flexsat.NoTorque`` signature), closed around the
    equilibrium; `loads`: a tuple of ``flexsat.Load`` (controllers with states of their own,
    e.g. an actuator lag); their M auxiliary states are linearised about ``initial_aux`` at
    t = 0. The equilibrium itself is the one without control or loads, so both should vanish
    there (true of feedback laws; an environment load that does not is linearised about a state
    that is not an equilibrium, and A then describes only the local dynamics).

    **Returns:** `(A (6 + 2N + M, 6 + 2N + M), Equilibrium)`.
    """
    require_x64("state_matrix")
    check_model("state_matrix", sat, orbit, in_program=False)
    coeffs = coefficients(sat)
    circ = circular_orbit(orbit)
    eq = equilibrium(sat, circ, orientation, coeffs)
    loads = tuple(loads)
    params = Params(coeffs, circ, torque_law_or_none(torque_law), loads)
    big_n = coeffs.n_coordinates
    aux0 = loads_initial_aux(loads, coeffs, circ) if loads else jnp.zeros(0)

    def reduced(x):
        dth, w, q, qd = x[:3], x[3:6], x[6 : 6 + big_n], x[6 + big_n : 6 + 2 * big_n]
        aux = x[6 + 2 * big_n :]
        # normalize(1, dtheta/2): equal to exp(dtheta/2) to first order and smooth at zero (the
        # exponential map's second derivative is not), so parameter derivatives of A exist.
        dq = jnp.concatenate([jnp.ones(1), 0.5 * dth])
        quat = quat_multiply(eq.quaternion, dq / jnp.linalg.norm(dq))
        y = jnp.concatenate([quat, w, q, qd, jnp.zeros(1), aux])
        dy = vector_field(0.0, y, params)
        dquat = dy[0:4]
        dth_dot = 2.0 * quat_multiply(quat_conjugate(quat), dquat)[1:]
        return jnp.concatenate(
            [
                dth_dot,
                dy[4:7],
                dy[7 : 7 + big_n],
                dy[7 + big_n : 7 + 2 * big_n],
                dy[8 + 2 * big_n :],
            ]
        )

    x0 = jnp.concatenate([jnp.zeros(3), eq.omega, eq.q, jnp.zeros(big_n), aux0])
    return jax.jacfwd(reduced)(x0), eq


def linearize(
    sat: Satellite, orbit: Orbit, orientation: str = "along_track", torque_law=None, loads=()
):
    """Equilibrium and linearisation in one call: ``(A, Equilibrium)``, see ``state_matrix``.

    Jit-compiled; differentiable in every parameter of ``sat`` and ``orbit``. For the full
    linear model of control design (A, B, C, D; M, D_damping, K; mode shapes, files) see
    ``flexsat.linear_model``, whose A (in the coordinates (dtheta, q, dtheta', q')) has the same
    eigenvalues.
    """
    require_x64("linearize")
    traced = check_model("linearize", sat, orbit)
    amat, eq = _state_matrix_jit(sat, orbit, orientation, torque_law, tuple(loads))
    return guarded(amat, traced), eq


_state_matrix_jit = eqx.filter_jit(state_matrix)

_GROUPS = (
    "pitch",
    "roll/yaw",
    "in-plane symmetric bending",
    "in-plane antisymmetric bending",
    "out-of-plane symmetric bending",
    "out-of-plane antisymmetric bending",
)


def _label(vec, theta0, amat, n):
    """Dominant motion of one eigenvector (displacement part)."""
    dth = vec[:3]
    qb = vec[6 : 6 + 4 * n].reshape(2, 2, n)  # boom, plane, mode
    att = np.abs(dth) ** 2 * np.diag(theta0)
    # Mirror x3 -> -x3 maps boom-1 in-plane q to boom-2 -q, out-of-plane q to +q.
    in_sym = (qb[0, 0] - qb[1, 0]) / np.sqrt(2)
    in_anti = (qb[0, 0] + qb[1, 0]) / np.sqrt(2)
    out_sym = (qb[0, 1] + qb[1, 1]) / np.sqrt(2)
    out_anti = (qb[0, 1] - qb[1, 1]) / np.sqrt(2)

    def e(v):
        return float(np.real(np.conj(v) @ amat @ v))

    shares = np.array([att[1], att[0] + att[2], e(in_sym), e(in_anti), e(out_sym), e(out_anti)])
    return _GROUPS[int(np.argmax(shares))], shares / max(shares.sum(), 1e-300)


class Modes(eqx.Module):
    """Natural modes about the relative equilibrium, ascending in frequency.

    `frequencies_rad_s`, `damping_ratios`, `labels`, `eigenvalues` (complex, one per mode),
    `shares` (mode, group) fraction of each mode's displacement in each ``_GROUPS`` entry,
    `stable` (no eigenvalue with Re > 1e-6 n), `equilibrium`, `orbital_rate_rad_s`,
    `vectors` (state, mode) the eigenvectors in x = (dtheta, w, q, q', aux), `coordinates` the
    names of the displacement part (dtheta, q) of x, `boom_shapes` (mode, boom, plane, s) the
    bending displacement of each boom along ``shape_s`` (s = x / L, root 0 to tip 1).

    Modes are numbered from 1 in the order of these arrays (``mode_name``). A real eigenvalue
    (no oscillation) is a mode too: its "frequency" |lambda| is a rate, not a frequency, and
    ``is_real`` marks it; ``rates_1_s`` is Re(lambda) (growth > 0, decay < 0) for every mode.
    """

    frequencies_rad_s: np.ndarray
    damping_ratios: np.ndarray
    labels: list
    eigenvalues: np.ndarray
    shares: np.ndarray
    stable: bool
    equilibrium: Equilibrium
    orbital_rate_rad_s: float
    max_real_part: float
    vectors: np.ndarray | None = None
    coordinates: tuple = ()
    boom_shapes: np.ndarray | None = None
    shape_s: np.ndarray | None = None

    @property
    def is_real(self) -> np.ndarray:
        """True for the modes of a real eigenvalue (a growth or decay, no oscillation)."""
        lam = np.asarray(self.eigenvalues)
        scale = max(float(np.abs(lam).max(initial=0.0)), float(self.orbital_rate_rad_s))
        return np.abs(lam.imag) <= 1e-9 * scale

    @property
    def rates_1_s(self) -> np.ndarray:
        """Re(lambda) of each mode (1/s): > 0 grows, < 0 decays."""
        return np.asarray(self.eigenvalues).real

    def mode_name(self, number: int) -> str:
        """``"frequency[k] (label)"`` of mode k, counted from 1 as in the ``modes`` table.

        **Raises:** ``ValueError`` naming the range for k outside 1 .. number of modes.
        """
        count = len(self.labels)
        if not 1 <= int(number) <= count:
            raise ValueError(
                f"mode {number}: out of range; modes are numbered 1 to {count} "
                f"(frequency[1] .. frequency[{count}])"
            )
        return f"frequency[{int(number)}] ({self.labels[int(number) - 1]})"

    def describe(self, i: int) -> str:
        """How mode `i` (0-based position) reads in a table: a frequency with its damping, or,
        for a real eigenvalue, ``"unstable (growth 1/s)"`` / ``"decaying (1/s)"``."""
        lam = complex(self.eigenvalues[i])
        if self.is_real[i]:
            kind = "unstable (growth" if lam.real > 0 else "non-oscillatory (decay"
            return f"{kind} {abs(lam.real):.6g} 1/s)"
        return f"{self.frequencies_rad_s[i]:.6g} rad/s, zeta {self.damping_ratios[i]:.3g}"

    def as_dict(self):
        real = self.is_real
        out = {
            "frequencies_rad_s": [float(x) for x in self.frequencies_rad_s],
            "damping_ratios": [float(x) for x in self.damping_ratios],
            "labels": list(self.labels),
            "stable": bool(self.stable),
            "max_real_part_rad_s": float(self.max_real_part),
            "orbital_rate_rad_s": float(self.orbital_rate_rad_s),
            "equilibrium_tip_deflection_m": [
                float(x) for x in np.asarray(self.equilibrium.tip_deflection[0])
            ],
            "equilibrium_modal_q_m": [float(x) for x in np.asarray(self.equilibrium.q)],
            "eigenvalues_real": [float(x) for x in np.real(self.eigenvalues)],
            "eigenvalues_imag": [float(x) for x in np.imag(self.eigenvalues)],
        }
        modes = []
        for i, lab in enumerate(self.labels):
            lam = complex(self.eigenvalues[i])
            entry = {
                "number": i + 1,
                "name": f"frequency[{i + 1}]",
                "label": lab,
                "kind": ("unstable" if lam.real > 0 else "decaying") if real[i] else "oscillatory",
                "frequency_rad_s": None if real[i] else float(self.frequencies_rad_s[i]),
                "damping_ratio": None if real[i] else float(self.damping_ratios[i]),
                "growth_rate_1_s": float(lam.real),
                "eigenvalue": [lam.real, lam.imag],
            }
            if self.vectors is not None:
                v = np.asarray(self.vectors[:, i])
                entry["shape"] = {
                    name: [float(v[k].real), float(v[k].imag)]
                    for name, k in zip(self.coordinates, _displacement_index(self.coordinates))
                }
            if self.boom_shapes is not None:
                entry["boom_shapes"] = {
                    f"boom{b + 1}_{plane}": [float(x) for x in self.boom_shapes[i, b, p]]
                    for b in range(2)
                    for p, plane in enumerate(("in_plane", "out_of_plane"))
                }
            modes.append(entry)
        out["modes"] = modes
        if self.shape_s is not None:
            out["shape_s"] = [float(x) for x in self.shape_s]
        out["units"] = {
            "frequencies_rad_s": "rad/s",
            "damping_ratios": "1",
            "max_real_part_rad_s": "1/s",
            "orbital_rate_rad_s": "rad/s",
            "equilibrium_tip_deflection_m": "m",
            "equilibrium_modal_q_m": "m",
            "eigenvalues_real": "1/s",
            "eigenvalues_imag": "rad/s",
            "modes.frequency_rad_s": "rad/s",
            "modes.growth_rate_1_s": "1/s",
            "modes.eigenvalue": "[1/s, rad/s]",
            "modes.shape": "[re, im] of the eigenvector, scaled so that its largest displacement "
            "component is 1: rad (theta_*) or m (q_*)",
            "modes.boom_shapes": "m, on the same scale as modes.shape, at the shape_s stations",
            "shape_s": "1 (s = x / L, root 0, tip 1)",
        }
        return out


def _displacement_index(coordinates) -> list[int]:
    """Indices in x = (dtheta, w, q, q', aux) of the displacement coordinates (dtheta, q)."""
    big_n = len(coordinates) - 3
    return [0, 1, 2, *range(6, 6 + big_n)]


def _normalize_shape(vec, big_n):
    """Scale an eigenvector so that its largest displacement component is 1 (real)."""
    disp = np.concatenate([vec[:3], vec[6 : 6 + big_n]])
    k = int(np.argmax(np.abs(disp)))
    return vec / disp[k] if abs(disp[k]) > 0 else vec


def damping_ratios(lam, amat) -> np.ndarray:
    """-Re(lambda) / |lambda| of eigenvalues `lam` of the state matrix `amat`, 0 where Re(lambda)
    is below the eigensolver's resolution.

    LAPACK's ``eig`` is backward stable: each eigenvalue is exact for a matrix within about
    eps ||A||_2 of `amat`, so a real part smaller than that is not resolved. A model without
    dissipation gives its rigid modes real parts of ~1e-17 rad/s (eps ||A||_2 ~ 2e-15 rad/s for
    the default satellite): zero, not a damping ratio of 1e-13. The damping that the booms'
    log decrement gives the libration is real and larger (1e-14 to 1e-13 rad/s there, in
    proportion to the decrement), and is kept.
    """
    lam = np.asarray(lam)
    freq = np.abs(lam)
    zeta = -lam.real / np.where(freq > 0, freq, 1.0)
    resolution = np.finfo(float).eps * np.linalg.norm(np.asarray(amat), 2)
    return np.where(np.abs(lam.real) <= resolution, 0.0, zeta)


def modes(
    sat: Satellite, orbit: Orbit, orientation: str = "along_track", torque_law=None, loads=()
) -> Modes:
    """Equilibrium, linearisation and labelled natural modes (see the module docstring).

    `torque_law`, `loads`: a closed control loop (see ``state_matrix``); the modes are then the
    closed-loop ones (controller states included in `eigenvalues`' count, labelled by their
    attitude and bending parts).

    Warns (``UserWarning``) if the orbit is elliptic (the circular orbit of the same semi-major
    axis is analysed) or if the equilibrium is unstable.
    """
    require_x64("modes")
    refuse_traced("modes", "use flexsat.linearize there (differentiable)", sat, orbit)
    check_model("modes", sat, orbit)
    nominal_dcm(orientation)
    if float(orbit.eccentricity) > 0:
        warnings.warn(
            f"modes: the orbit is elliptic (e = {float(orbit.eccentricity):g}); analysing the "
            "circular orbit of the same semi-major axis",
            stacklevel=2,
        )
    amat, eq = _state_matrix_jit(sat, orbit, orientation, torque_law, tuple(loads))
    amat = np.asarray(amat)
    lam, vecs = np.linalg.eig(amat)
    n_rate = float(circular_orbit(orbit).mean_motion)
    n = sat.n_modes
    n_dof = 3 + 4 * n
    scale = max(np.abs(lam).max(), n_rate)
    osc = np.where(lam.imag > 1e-9 * scale)[0]
    real = np.where(np.abs(lam.imag) <= 1e-9 * scale)[0]
    real = real[np.argsort(-lam[real].real)][: max(0, 2 * n_dof - 2 * len(osc)) // 2]
    keep = np.concatenate([osc, real])
    lam_k, vec_k = lam[keep], vecs[:, keep]
    freq = np.abs(lam_k)
    zeta = damping_ratios(lam_k, amat)
    order = np.argsort(freq)
    coeffs = coefficients(sat)
    amat_boom = np.asarray(
        sat.booms.mass * coeffs.integrals.A_star
        + sat.booms.tip_mass * np.outer(coeffs.phi_tip, coeffs.phi_tip)
    )
    labels, shares = [], []
    for i in order:
        lab, sh = _label(vec_k[:, i], np.asarray(coeffs.theta0), amat_boom, n)
        labels.append(lab)
        shares.append(sh)
    big_n = 4 * n
    vectors = np.stack([_normalize_shape(vec_k[:, i], big_n) for i in order], axis=1)
    samples = coeffs.shapes
    shape_s = np.concatenate([[0.0], np.asarray(samples.nodes), [1.0]])
    phi = np.concatenate(
        [np.zeros((2, n, 1)), np.asarray(samples.phi), np.asarray(samples.tip)[:, :, None]], axis=2
    )  # (plane, mode, s): zero deflection at the root (clamped or hinged on a spring)
    qb = vectors[6 : 6 + big_n].T.reshape(-1, 2, 2, n)  # mode, boom, plane, k
    boom_shapes = np.real(np.einsum("mbpk,pks->mbps", qb, phi))
    max_re = float(lam.real.max())
    stable = bool(max_re <= 1e-6 * n_rate)
    if not stable:
        warnings.warn(
            f"modes: the relative equilibrium is unstable (max Re(lambda) = {max_re:.3e} rad/s)",
            stacklevel=2,
        )
    return Modes(
        frequencies_rad_s=freq[order],
        damping_ratios=zeta[order],
        labels=labels,
        eigenvalues=lam_k[order],
        shares=np.array(shares),
        stable=stable,
        equilibrium=eq,
        orbital_rate_rad_s=n_rate,
        max_real_part=max_re,
        vectors=vectors,
        coordinates=coordinate_names(n),
        boom_shapes=boom_shapes,
        shape_s=shape_s,
    )
