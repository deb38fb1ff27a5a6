"""The chain model on its booms' lowest cantilever modes: whole trajectories at a bearable cost.

The full chain cannot be integrated for two orbits: its joint modes reach about
(K pi / L)^2 sqrt(EJ L / m1) (177 rad/s at K = 16, 2800 rad/s at K = 64 on the default booms),
which sets an explicit solver's step, and a straight start sets them all ringing, which sets an
implicit one's. Here the joint angles are restricted to theta = Phi eta: Phi holds the lowest r
modes of each boom and bending plane of the chain clamped to a fixed hub (no gravity, no recoil:
the discretised cantilever with its tip mass). Everything else is the chain's own (``chain.py``):
the exact finite joint rotations, the rods' exact kinetic energy about the instantaneous centre
of mass, the gravity-gradient potential, Euler-Poincare for the hub. Only the joint space is
restricted (a Ritz reduction), so the top frequency is the r-th cantilever mode's, not the K-th.

As K grows, the span of Phi tends to that of the continuous cantilever's lowest r modes, the
assumed modes of flexsat's ``clamped_free_tip`` shapes. So at r = n the reduced chain and flexsat
span the same deformations, and their difference is flexsat's own: its equations truncated at
second order in the deflection. (Larger r would measure what truncating to n modes costs, but
the chain's second cantilever mode converges in K too slowly for its phase over two orbits to
converge at K <= 64; ``cases.TRAJECTORY_MODES`` is 1.)
"""

from __future__ import annotations

import time

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .chain import Chain, angles_from_dcm, hat, kinetic, orbit_rates, potential


def cantilever_basis(ch: Chain, r: int):
    """(Phi (4K, 4r), frequencies (4, r) rad/s): the lowest r modes of each boom and bending plane
    of the chain clamped to a fixed hub, mass-normalised, in flexsat's modal order (boom 1
    in-plane, boom 1 out-of-plane, boom 2 in-plane, boom 2 out-of-plane)."""
    kk = ch.k_links
    if not 1 <= r <= kk:
        raise ValueError(f"modes per plane r = {r}: must be in [1, K = {kk}]")
    clamped = eqx.tree_at(lambda c: c.hub_mass, ch, jnp.asarray(1e30))  # no recoil
    zero = jnp.zeros(ch.n_angles)
    mass = np.asarray(jax.hessian(lambda v: kinetic(clamped, zero, jnp.zeros(3), v))(zero))
    stiff = np.asarray(ch.joint_stiffness())  # (plane, joint)
    phi = np.zeros((ch.n_angles, 4 * r))
    freqs = np.zeros((4, r))
    for b in range(2):
        for p in range(2):
            idx = np.array([(b * kk + j) * 2 + p for j in range(kk)])
            mb = mass[np.ix_(idx, idx)]
            low = np.linalg.cholesky(mb)
            li = np.linalg.inv(low)
            w2, v = np.linalg.eigh(li @ np.diag(stiff[p]) @ li.T)
            modes = li.T @ v[:, :r]  # M-orthonormal
            modes *= np.sign(modes.sum(axis=0))  # deterministic signs
            col = (2 * b + p) * r
            phi[idx, col : col + r] = modes
            freqs[2 * b + p] = np.sqrt(w2[:r])
    return phi, freqs


class Reduced(eqx.Module):
    """A chain with its joint angles restricted to theta = basis @ eta."""

    chain: Chain
    basis: jax.Array  # (4K, m)

    @property
    def n_coordinates(self) -> int:
        return self.basis.shape[1]


def accelerations(red: Reduced, eta, w, etadot, k, mu_r3):
    """(w', eta'') from the Euler-Poincare-Lagrange equations of the reduced chain."""
    ch, phi = red.chain, red.basis
    nw = 3

    def tfun(vel, e):
        return kinetic(ch, phi @ e, vel[:nw], phi @ vel[nw:])

    def vfun(e, kk):
        return potential(ch, phi @ e, kk, mu_r3)

    vel = jnp.concatenate([w, etadot])
    mass = jax.hessian(tfun)(jnp.zeros_like(vel), eta)
    grad_v = jax.grad(tfun)
    p, dp = jax.jvp(lambda e: grad_v(vel, e), (eta,), (etadot,))
    dt_de = jax.grad(tfun, argnums=1)(vel, eta)
    dv_dk = jax.grad(vfun, argnums=1)(eta, k)
    dv_de = jax.grad(vfun, argnums=0)(eta, k)
    rhs_w = -jnp.cross(w, p[:nw]) + jnp.cross(k, dv_dk)
    rhs_e = dt_de - dv_de
    acc = jnp.linalg.solve(mass, jnp.concatenate([rhs_w, rhs_e]) - dp)
    return acc[:nw], acc[nw:]


def vector_field(red: Reduced, y):
    """y = (C (9), w (3), eta (m), eta' (m), nu); C[i, j] = x_i . z_j, w the inertial body rate."""
    m = red.n_coordinates
    c = y[:9].reshape(3, 3)
    w = y[9:12]
    eta = y[12 : 12 + m]
    etadot = y[12 + m : 12 + 2 * m]
    nudot, mu_r3 = orbit_rates(red.chain, y[-1])
    cdot = -hat(w - nudot * c[:, 1]) @ c
    wdot, edd = accelerations(red, eta, w, etadot, c[:, 2], mu_r3)
    return jnp.concatenate([cdot.ravel(), wdot, etadot, edd, jnp.atleast_1d(nudot)])


def initial_state(red: Reduced, dcm, true_anomaly=0.0):
    """Booms straight at rest in the body, body rates zero relative to the orbital frame."""
    nudot = float(orbit_rates(red.chain, true_anomaly)[0])
    c = np.asarray(dcm, dtype=float)
    m = red.n_coordinates
    return np.concatenate([c.ravel(), nudot * c[:, 1], np.zeros(2 * m), [true_anomaly]])


def trajectory(red: Reduced, y0, ts, rtol=1e-11, atol=1e-13, chunks=20, progress=None):
    """Angles (pitch, yaw, roll; along-track orientation) at times ts, the step count and wall time.

    Dopri8 with a PID controller; integrated in `chunks` pieces of equal length (one compiled
    program) so that `progress(fraction, steps)` can report between them.
    """
    ts = np.asarray(ts, dtype=float)
    if (len(ts) - 1) % chunks:
        raise ValueError(f"len(ts) - 1 = {len(ts) - 1} must be a multiple of chunks = {chunks}")
    per = (len(ts) - 1) // chunks
    term = diffrax.ODETerm(lambda t, y, args: vector_field(args, y))

    @jax.jit
    def piece(red, y0, t_save):
        sol = diffrax.diffeqsolve(
            term,
            diffrax.Dopri8(),
            t_save[0],
            t_save[-1],
            None,
            y0,
            args=red,
            saveat=diffrax.SaveAt(ts=t_save),
            stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
            max_steps=2_000_000,
        )
        return sol.ys, sol.stats["num_steps"], sol.result == diffrax.RESULTS.successful

    t0 = time.perf_counter()
    ys, steps, y = [np.asarray(y0)[None]], 0, jnp.asarray(y0)
    for i in range(chunks):
        out, n, ok = piece(red, y, jnp.asarray(ts[i * per : (i + 1) * per + 1]))
        if not bool(ok):
            raise RuntimeError(f"the reduced chain's integration failed in chunk {i + 1}")
        steps += int(n)
        out = np.asarray(out)
        ys.append(out[1:])
        y = jnp.asarray(out[-1])
        if progress is not None:
            progress((i + 1) / chunks, steps)
    ys = np.concatenate(ys)
    c = ys[:, :9].reshape(-1, 3, 3)
    u, _, vt = np.linalg.svd(c)  # the DCM is integrated directly; re-orthonormalise
    return {
        "angles": np.stack(angles_from_dcm(u @ vt), axis=1),
        "steps": steps,
        "seconds": time.perf_counter() - t0,
    }
