"""The chain model: a rigid hub and two booms, each a chain of K rigid uniform links.

Written from the frames and conventions of the README ("Frames and conventions") alone; it
imports nothing of flexsat's physics or numerics.

Geometry (body axes x1 x2 x3 fixed in the hub, origin at the hub's centre of mass P): boom b's
root at r_b = (-R2, 0, +-R1), axis e_b = (-sin g, 0, +-cos g), in-plane direction
t_b = x2 x e_b (the sign of the reference's own joint angles is never compared with flexsat's
modal coordinates), out-of-plane direction x2.

Each boom is K thin uniform rods of length l = L / K and mass m1 / K joined end to end, with a
point tip mass m2 at the free end. Joint j (j = 0 at the root) turns link j against link j - 1
(the hub for j = 0) by an exact finite rotation Q = R_n(a) R_t(b): a in the plane of the booms,
b out of it. A thin rod's kinetic energy and second moment follow exactly from its end points
(the velocity and position along the rod are linear between them):
T = (m/6)(va.va + va.vb + vb.vb), S = m (a a^T / 3 + (a b^T + b a^T) / 6 + b b^T / 3).

Joint springs discretise the bending energy int EJ/2 kappa^2 by the midpoint rule: the joint at
x = j l (j >= 1) carries EJ / l; the root joint carries the first half link, 2 EJ / l, in series
with the root spring k_r when there is one (clamped roots: 2 EJ / l alone). With these the
eigenvalues converge as O(1/K^2) (the free tip's missing half link carries no moment).

The Lagrangian of the free system about its instantaneous centre of mass:
T = 1/2 w.J0 w + sum of the rods' and tips' kinetic energies (velocities relative to P, in
body axes: w x r + r') - |p|^2 / (2 M), p the total momentum relative to P; the gravity-gradient
potential V = (mu / 2 r^3)(3 k.Theta k - tr Theta) = (mu / 2 r^3)(tr S - 3 k.S k), S the second
moment of all mass about the centre of mass, k the unit radius vector (Earth to satellite) in
body axes. The equations (``reduced.py``, whose basis may be the identity): Euler-Poincare for
the hub, d/dt dT/dw + w x dT/dw = k x dV/dk, and Lagrange for the joint angles; every
derivative by automatic differentiation.

Attitude: the direction-cosine matrix C[i, j] = x_i . z_j (orbital frame z) is a state,
C' = -[w_rel]x C with w_rel = w - nu' C z2. Orbit: Keplerian, true anomaly nu a state,
nu' = sqrt(mu / p^3)(1 + e cos nu)^2, r = p / (1 + e cos nu).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", True)


class Chain(eqx.Module):
    """A satellite as the chain model sees it (all SI); `k_links` links per boom.

    An equinox Module: the numbers are traced arrays, so one compiled program serves every
    satellite with the same K.
    """

    hub_mass: jax.Array
    hub_inertia: jax.Array  # (3,)
    length: jax.Array
    boom_mass: jax.Array
    tip_mass: jax.Array
    ej: jax.Array
    mount_angle: jax.Array
    root_offset: jax.Array  # (R2, R1)
    root_compliance: jax.Array  # (in-plane, out-of-plane) 1 / k_r; 0 for clamped roots
    mu: jax.Array
    semi_major_axis: jax.Array
    eccentricity: jax.Array
    k_links: int = eqx.field(static=True)

    @classmethod
    def from_dict(cls, sat: dict, k_links: int) -> Chain:
        """From a plain dict shaped like flexsat's TOML ([hub], [booms], [orbit] tables)."""
        hub, booms, orbit = sat["hub"], sat["booms"], sat["orbit"]
        kr = booms.get("root_stiffness")
        comp = [0.0, 0.0] if kr is None else 1.0 / np.broadcast_to(np.asarray(kr, float), (2,))

        def f(x):
            return jnp.asarray(x, dtype=jnp.float64)

        return cls(
            hub_mass=f(hub["mass"]),
            hub_inertia=f(hub["inertia"]),
            length=f(booms["length"]),
            boom_mass=f(booms["mass"]),
            tip_mass=f(booms["tip_mass"]),
            ej=f(booms["bending_stiffness"]),
            mount_angle=f(booms.get("mount_angle", 0.0)),
            root_offset=f(booms.get("root_offset", (0.0, 0.0))),
            root_compliance=f(comp),
            mu=f(orbit["mu"]),
            semi_major_axis=f(orbit["semi_major_axis"]),
            eccentricity=f(orbit.get("eccentricity", 0.0)),
            k_links=int(k_links),
        )

    @property
    def n_angles(self) -> int:
        return 4 * self.k_links  # 2 booms x K joints x 2 angles

    @property
    def total_mass(self):
        return self.hub_mass + 2 * (self.boom_mass + self.tip_mass)

    @property
    def mean_motion(self):
        return jnp.sqrt(self.mu / self.semi_major_axis**3)

    def boom_frames(self):
        """(roots (2, 3), bases (2, 3, 3) with columns e, t, n)."""
        g = self.mount_angle
        r2, r1 = self.root_offset[0], self.root_offset[1]
        roots, bases = [], []
        for s in (1.0, -1.0):
            e = jnp.array([-jnp.sin(g), 0.0, s * jnp.cos(g)])
            n = jnp.array([0.0, 1.0, 0.0])
            t = jnp.cross(n, e)
            roots.append(jnp.array([-r2, 0.0, s * r1]))
            bases.append(jnp.stack([e, t, n], axis=1))
        return jnp.stack(roots), jnp.stack(bases)

    def joint_stiffness(self):
        """(2 planes, K) spring constants (N m/rad) of the joints, root first."""
        kk = self.k_links
        el = self.length / kk
        inner = self.ej / el
        root = 1.0 / (self.root_compliance + el / (2.0 * self.ej))  # series with the half link
        return jnp.concatenate([root[:, None], jnp.full((2, kk - 1), inner)], axis=1)


_EX = jnp.array([1.0, 0.0, 0.0])
_EY = jnp.array([0.0, 1.0, 0.0])
_EZ = jnp.array([0.0, 0.0, 1.0])


def _rot(a, b):
    """Q = R_n(a) R_t(b) in a link's local (e, t, n) coordinates: a turns e towards t (in the
    plane of the booms), b turns e towards n (out of it)."""
    ca, sa, cb, sb = jnp.cos(a), jnp.sin(a), jnp.cos(b), jnp.sin(b)
    rz = jnp.array([[ca, -sa, 0.0], [sa, ca, 0.0], [0.0, 0.0, 1.0]])
    ry = jnp.array([[cb, 0.0, -sb], [0.0, 1.0, 0.0], [sb, 0.0, cb]])
    return rz, ry


def nodes_and_rates(ch: Chain, theta, thetadot):
    """Node positions and their rates in the body (2 booms, K + 1, 3), relative to P, body axes.

    theta, thetadot (4K,) ordered [boom, joint, plane]. The scan carries each link's rotation R
    (boom basis) and angular velocity relative to the hub, omega = omega_prev + R_prev (a' n -
    b' R_n(a) t), so no derivative is taken inside (cheaper to differentiate twice).
    """
    kk = ch.k_links
    el = ch.length / kk
    ang = theta.reshape(2, kk, 2)
    rate = thetadot.reshape(2, kk, 2)
    roots, bases = ch.boom_frames()

    def one(root, basis, angb, rateb):
        def step(carry, x):
            r, om = carry
            (a, b), (ad, bd) = x
            rz, ry = _rot(a, b)
            om = om + r @ (ad * _EZ - bd * (rz @ _EY))
            r = r @ rz @ ry
            d = r[:, 0]
            return (r, om), (d, jnp.cross(om, d))

        _, (dirs, ddirs) = jax.lax.scan(step, (jnp.eye(3), jnp.zeros(3)), (angb, rateb))
        pts = jnp.cumsum(el * dirs @ basis.T, axis=0)
        vel = jnp.cumsum(el * ddirs @ basis.T, axis=0)
        return (
            jnp.concatenate([root[None], root[None] + pts], axis=0),
            jnp.concatenate([jnp.zeros((1, 3)), vel], axis=0),
        )

    return jax.vmap(one)(roots, bases, ang, rate)


def nodes(ch: Chain, theta):
    return nodes_and_rates(ch, theta, jnp.zeros_like(theta))[0]


def _masses(ch: Chain):
    return ch.boom_mass / ch.k_links, ch.tip_mass


def kinetic(ch: Chain, theta, w, thetadot):
    """Kinetic energy relative to the centre of mass (J)."""
    ml, m2 = _masses(ch)
    p, pdot = nodes_and_rates(ch, theta, thetadot)
    v = jnp.cross(w, p) + pdot  # (2, K+1, 3)
    va, vb = v[:, :-1], v[:, 1:]
    t_rods = ml / 6.0 * jnp.sum(va * va + va * vb + vb * vb)
    t_tips = 0.5 * m2 * jnp.sum(v[:, -1] ** 2)
    mom = ml * 0.5 * jnp.sum(va + vb, axis=(0, 1)) + m2 * jnp.sum(v[:, -1], axis=0)
    j0 = ch.hub_inertia
    return 0.5 * jnp.sum(j0 * w * w) + t_rods + t_tips - 0.5 * mom @ mom / ch.total_mass


def second_moment(ch: Chain, theta):
    """S = sum m r r^T about the centre of mass (kg m^2), and the centre of mass (3,)."""
    ml, m2 = _masses(ch)
    p = nodes(ch, theta)
    a, b = p[:, :-1], p[:, 1:]
    s = ml * (
        jnp.einsum("bki,bkj->ij", a, a) / 3.0
        + (jnp.einsum("bki,bkj->ij", a, b) + jnp.einsum("bki,bkj->ij", b, a)) / 6.0
        + jnp.einsum("bki,bkj->ij", b, b) / 3.0
    )
    tips = p[:, -1]
    s = s + m2 * tips.T @ tips
    j0 = ch.hub_inertia
    s = s + 0.5 * jnp.sum(j0) * jnp.eye(3) - jnp.diag(j0)
    first = ml * 0.5 * jnp.sum(a + b, axis=(0, 1)) + m2 * jnp.sum(tips, axis=0)
    c = first / ch.total_mass
    return s - ch.total_mass * jnp.outer(c, c), c


def potential(ch: Chain, theta, k, mu_r3):
    """Gravity-gradient plus joint-spring potential (J)."""
    s, _ = second_moment(ch, theta)
    v_grav = 0.5 * mu_r3 * (jnp.trace(s) - 3.0 * k @ s @ k)
    ang = theta.reshape(2, ch.k_links, 2)
    v_el = 0.5 * jnp.sum(ch.joint_stiffness().T[None] * ang**2)
    return v_grav + v_el


def orbit_rates(ch: Chain, nu):
    """(nu', mu / r^3) at true anomaly nu."""
    e, a = ch.eccentricity, ch.semi_major_axis
    p = a * (1 - e * e)
    one = 1 + e * jnp.cos(nu)
    return jnp.sqrt(ch.mu / p**3) * one**2, ch.mu * (one / p) ** 3


def hat(v):
    return jnp.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


# --- attitude conventions (README: C = C_nom R1(roll) R3(yaw) R2(pitch), passive) -----------


def nominal_dcm(orientation: str):
    if orientation == "along_track":
        return np.eye(3)
    if orientation == "radial":  # x1 = z3, x2 = z2, x3 = -z1
        return np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    raise ValueError(f"orientation = {orientation!r}: must be along_track or radial")


def _r1(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, s], [0, -s, c]])


def _r2(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]])


def _r3(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])


def dcm_from_angles(pitch, yaw, roll, orientation="along_track"):
    return nominal_dcm(orientation) @ _r1(roll) @ _r3(yaw) @ _r2(pitch)


def angles_from_dcm(c, orientation="along_track"):
    """(pitch, yaw, roll) of DCMs (..., 3, 3)."""
    m = np.einsum("ji,...jk->...ik", nominal_dcm(orientation), c)
    yaw = np.arcsin(np.clip(m[..., 0, 1], -1, 1))
    pitch = np.arctan2(-m[..., 0, 2], m[..., 0, 0])
    roll = np.arctan2(-m[..., 2, 1], m[..., 1, 1])
    return pitch, yaw, roll
