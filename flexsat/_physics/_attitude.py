"""Attitude kinematics: unit quaternions, direction-cosine matrices, pitch/yaw/roll.

Conventions (physics notes section 2):

- Quaternions are scalar-first, q = (q0, q1, q2, q3), Hamilton product. The state quaternion q
  rotates the orbital frame onto the body frame (the active rotation R(q) takes orbital-frame
  vectors to where the body axes are), so the direction-cosine matrix is
  C = R(q)^T, C[i, j] = x_i . z_j (row i = body axis i in orbital components, and
  v_body = C v_orbital).
- Kinematics: q' = q (x) (0, w_rel) / 2 with w_rel the body's angular velocity relative to the
  orbital frame in body axes; then C' = -[w_rel x] C.
- Nominal orientations: ``along_track`` (x1 = z1, x2 = z2, x3 = z3; booms vertical for g = 0)
  and ``radial`` (x1 = z3, x2 = z2, x3 = -z1). The auxiliary axes x* of the seed (Fig. 4) coincide
  with the orbital axes at zero angles: C = C_nom C*, C_nom the nominal DCM.
- Pitch psi, yaw theta, roll phi (the seed's psi, theta, phi) are a 2-3-1 sequence of the
  auxiliary axes from the orbital axes: C* = R1(phi) R3(theta) R2(psi), first pitch about the
  orbit normal z2, then yaw about the new 3-axis (the local vertical at zero pitch), then roll
  about the new 1-axis (along track). R_i(a) are passive (frame) rotations. Singular at
  yaw = +-pi/2.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

ORIENTATIONS = ("along_track", "radial")
# What each nominal orientation means, in words (figures' titles): ``along_track`` puts x1 along
# the motion and the booms (x3) on the local vertical; ``radial`` puts x1 on the vertical and the
# booms along the track.
ORIENTATION_LABELS = {
    "along_track": "booms vertical, x1 along the track",
    "radial": "booms along the track, x1 vertical",
}

_NOMINAL = {
    "along_track": np.eye(3),
    "radial": np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]),
}


def nominal_dcm(orientation: str):
    """C_nom of a nominal orientation (numpy, 3x3)."""
    try:
        return _NOMINAL[orientation]
    except KeyError:
        raise ValueError(
            f"attitude.orientation = {orientation!r}: must be one of {', '.join(ORIENTATIONS)}"
        ) from None


def quat_multiply(a, b):
    """Hamilton product a (x) b of scalar-first quaternions."""
    a0, av = a[0], a[1:]
    b0, bv = b[0], b[1:]
    return jnp.concatenate([jnp.array([a0 * b0 - av @ bv]), a0 * bv + b0 * av + jnp.cross(av, bv)])


def quat_conjugate(q):
    return q * jnp.array([1.0, -1.0, -1.0, -1.0])


def quat_rate(q, w_rel):
    """q' = q (x) (0, w_rel) / 2."""
    q0, qv = q[0], q[1:]
    return 0.5 * jnp.concatenate([jnp.array([-qv @ w_rel]), q0 * w_rel + jnp.cross(qv, w_rel)])


def dcm_from_quat(q):
    """C = R(q)^T for a (not necessarily normalised) quaternion; C[i, j] = x_i . z_j."""
    q = q / jnp.linalg.norm(q)
    q0, v = q[0], q[1:]
    vx = jnp.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return (q0**2 - v @ v) * jnp.eye(3) + 2.0 * jnp.outer(v, v) - 2.0 * q0 * vx


def quat_from_dcm(c):
    """The unit quaternion (q0 >= 0) with ``dcm_from_quat(q) == c`` (Shepperd's method, numpy).

    `c` is one matrix (3, 3) or a stack of them (..., 3, 3); the result has shape (..., 4).
    """
    r = np.swapaxes(np.asarray(c, dtype=float), -1, -2)  # active rotation
    shape = r.shape[:-2]
    r = r.reshape(-1, 3, 3)
    tr = np.trace(r, axis1=1, axis2=2)
    largest = np.argmax(np.stack([tr, r[:, 0, 0], r[:, 1, 1], r[:, 2, 2]], axis=1), axis=1)
    q = np.empty((r.shape[0], 4))
    # Shepperd: the largest of |q0|, ..., |q3| from the diagonal, the others from the
    # off-diagonal sums and differences divided by it (never by a small number).
    for i in range(4):
        m = largest == i
        if not m.any():
            continue
        a = r[m]
        t = tr[m]
        diff = np.stack(
            [a[:, 2, 1] - a[:, 1, 2], a[:, 0, 2] - a[:, 2, 0], a[:, 1, 0] - a[:, 0, 1]], axis=1
        )
        if i == 0:
            big = 0.5 * np.sqrt(1.0 + t)
            q[m, 0] = big
            q[m, 1:] = diff / (4 * big)[:, None]
            continue
        k = i - 1
        big = 0.5 * np.sqrt(1.0 + 2 * a[:, k, k] - t)
        part = np.empty((a.shape[0], 4))
        part[:, 0] = diff[:, k] / (4 * big)
        for j in range(3):
            if j == k:
                part[:, 1 + j] = big
            else:
                part[:, 1 + j] = (a[:, j, k] + a[:, k, j]) / (4 * big)
        q[m] = part
    q = np.where(q[:, :1] >= 0, q, -q)
    return q.reshape(*shape, 4)


def _passive(axis: int, a):
    c, s = jnp.cos(a), jnp.sin(a)
    one, zero = jnp.ones_like(a), jnp.zeros_like(a)
    if axis == 0:
        rows = [[one, zero, zero], [zero, c, s], [zero, -s, c]]
    elif axis == 1:
        rows = [[c, zero, -s], [zero, one, zero], [s, zero, c]]
    else:
        rows = [[c, s, zero], [-s, c, zero], [zero, zero, one]]
    return jnp.stack([jnp.stack(r) for r in rows])


def dcm_from_angles(pitch, yaw, roll, orientation: str = "along_track"):
    """C = C_nom R1(roll) R3(yaw) R2(pitch)."""
    cstar = _passive(0, roll) @ _passive(2, yaw) @ _passive(1, pitch)
    return jnp.asarray(nominal_dcm(orientation)) @ cstar


def angles_from_dcm(c, orientation: str = "along_track"):
    """(pitch, yaw, roll) of a DCM, inverting ``dcm_from_angles``."""
    cs = jnp.asarray(nominal_dcm(orientation)).T @ c
    yaw = jnp.arcsin(jnp.clip(cs[0, 1], -1.0, 1.0))
    pitch = jnp.arctan2(-cs[0, 2], cs[0, 0])
    roll = jnp.arctan2(-cs[2, 1], cs[1, 1])
    return pitch, yaw, roll
