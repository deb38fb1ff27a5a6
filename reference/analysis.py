"""Relative equilibrium, linearisation and natural frequencies of the chain model.

Circular orbit of mean motion n. In the orbital frame (rotating at the constant rate n about
z2) the system is autonomous, with generalized coordinates q = (dphi, theta): dphi a small
rotation of the body from a reference attitude C_ref (C = exp(-[dphi]x) C_ref) and the joint
angles theta. Its Lagrangian L(q, q') = T(theta, w, theta') - V(theta, k) with the inertial body
rate w = w_rel + n C z2 and [w_rel]x = -C' C^T (exact), k = C z3. The relative equilibrium is a
stationary point of L(q, 0) (Newton's method, re-centring C_ref at each step); the linearisation
of Lagrange's equations about it, with H the Hessian of L in (q, q'):

    M dq'' + G dq' + K dq = 0,   M = L_vv,  G = L_vq - L_qv,  K = -L_qq,

whose eigenvalues +-i omega are the natural frequencies (gyroscopic and stiffness terms, the
centrifugal and gravity-gradient stiffness and geometric stiffness of the bowed booms included).
"""

from __future__ import annotations

import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .chain import (
    Chain,
    hat,
    kinetic,
    nodes,
    nominal_dcm,
    potential,
)


def rodrigues(v):
    """exp([v]x) for a finite rotation vector v (numpy)."""
    v = np.asarray(v, dtype=float)
    ang = float(np.linalg.norm(v))
    if ang < 1e-300:
        return np.eye(3)
    kx = np.asarray(hat(v / ang))
    return np.eye(3) + np.sin(ang) * kx + (1 - np.cos(ang)) * kx @ kx


def _exp_series(v):
    # exp([v]x) to third order: exact value and first three derivatives at v = 0, all the
    # Hessian at dphi = 0 needs.
    a = hat(v)
    return jnp.eye(3) + a + a @ a / 2.0 + a @ a @ a / 6.0


def lagrangian(ch: Chain, c_ref, z):
    """L(q, q') in the orbital frame of a circular orbit; z = (q, q'), q = (dphi, theta)."""
    n = ch.mean_motion
    nq = 3 + ch.n_angles
    q, qd = z[:nq], z[nq:]
    dphi, theta = q[:3], q[3:]

    def dcm(d):
        return _exp_series(-d) @ c_ref

    c, cdot = jax.jvp(dcm, (dphi,), (qd[:3],))
    wx = -cdot @ c.T
    w_rel = jnp.array([wx[2, 1], wx[0, 2], wx[1, 0]])
    w = w_rel + n * c[:, 1]
    return kinetic(ch, theta, w, qd[3:]) - potential(ch, theta, c[:, 2], n**2)


_grad = eqx.filter_jit(jax.grad(lagrangian, argnums=2))
_hess = eqx.filter_jit(jax.hessian(lagrangian, argnums=2))
_nodes = eqx.filter_jit(nodes)


def equilibrium(ch: Chain, orientation="along_track", iterations=40):
    """(C_eq, theta_eq, residual, Hessian of L there): Newton's method on dL(q, 0)/dq = 0
    (least-squares steps, so a neutral direction keeps its starting value)."""
    nq = 3 + ch.n_angles
    c_ref = np.asarray(nominal_dcm(orientation), dtype=float)
    theta = np.zeros(ch.n_angles)
    for it in range(iterations):
        z = np.concatenate([np.zeros(3), theta, np.zeros(nq)])
        g = np.asarray(_grad(ch, c_ref, z))[:nq]
        if it < 4:  # then chord steps: the Hessian is the costly part at large K
            h = np.asarray(_hess(ch, c_ref, z))
        dq = np.linalg.lstsq(h[:nq, :nq], g, rcond=None)[0]
        c_ref = rodrigues(dq[:3]) @ c_ref  # C = exp(-[dphi]x) C_ref with dphi = -dq[:3]
        theta = theta - dq[3:]
        if np.max(np.abs(dq)) < 1e-13:
            break
    z = np.concatenate([np.zeros(3), theta, np.zeros(nq)])
    resid = float(np.max(np.abs(np.asarray(_grad(ch, c_ref, z))[:nq])))
    return c_ref, theta, resid, np.asarray(_hess(ch, c_ref, z))


def linear_matrices(hess, nq):
    """(M, G, K) of the linearisation from the Hessian of L in (q, q')."""
    lqq, lqv, lvq, lvv = hess[:nq, :nq], hess[:nq, nq:], hess[nq:, :nq], hess[nq:, nq:]
    return lvv, lvq - lqv, -lqq


def natural_frequencies(ch: Chain, orientation="along_track", count=12):
    """Equilibrium and the lowest `count` natural frequencies (rad/s)."""
    t0 = time.perf_counter()
    c_eq, theta_eq, resid, hess = equilibrium(ch, orientation)
    nq = 3 + ch.n_angles
    m, g, k = linear_matrices(hess, nq)
    minv = np.linalg.inv(m)
    amat = np.block([[np.zeros((nq, nq)), np.eye(nq)], [-minv @ k, -minv @ g]])
    lam = np.linalg.eigvals(amat)
    scale = np.abs(lam).max()
    # |lambda| of the oscillatory pairs (Im > 0) and of the real pairs (Re > 0), as flexsat does
    osc = lam[lam.imag > 1e-9 * scale]
    real = lam[(np.abs(lam.imag) <= 1e-9 * scale) & (lam.real > 0)]
    freq = np.sort(np.abs(np.concatenate([osc, real])))[:count]
    tips = np.asarray(_nodes(ch, jnp.asarray(theta_eq))[:, -1])
    straight = np.asarray(_nodes(ch, jnp.zeros(ch.n_angles))[:, -1])
    return {
        "frequencies_rad_s": freq.tolist(),
        "max_real_part_rad_s": float(lam.real.max()),
        "equilibrium_residual": resid,
        "equilibrium_dcm": c_eq.tolist(),
        "tip_deflection_m": (tips - straight).tolist(),
        "seconds": time.perf_counter() - t0,
    }
