"""Assumed-mode shapes of a boom whose root is a rotational spring (non-ideal attachment).

Model (``Booms.root_springs``): the boom of ``_modes`` (length L, distributed mass m1,
bending stiffness EJ, tip mass m2, dimensionless arc length s = y / L in [0, 1]) is attached to
the hub by a hinge with a rotational spring k_r (N m/rad) in the bending plane instead of being
clamped. The transverse deflection stays w(s, t) = sum_a q_a(t) phi_a(s) with w(0) = 0, but the
root slope w'(0) / L (rad) is now free: the spring stores 1/2 k_r (w'(0) / L)^2.

Families (the ``mode_shape`` of ``Booms``, reinterpreted when a root spring is present):

- ``"clamped_free_tip"``: the exact normal modes of the uniform beam on the root spring carrying
  the tip mass, the solutions of w'''' = lam^4 w with

      w(0) = 0,   w''(0) = kappa w'(0),   w''(1) = 0,   w'''(1) = -mu lam^4 w(1),

  kappa = k_r L / EJ (dimensionless root stiffness), mu = m2 / m1. With the weights
  a = kappa / (1 + kappa) and b = 1 / (1 + kappa) (a + b = 1, so kappa in (0, inf) stays bounded)

      phi(s) = a (cosh x - cos x) + b lam (sinh x + sin x) + Q (sinh x - sin x),  x = lam s,
      Q = -(a (cosh lam + cos lam) + b lam (sinh lam - sin lam)) / (sinh lam + sin lam)

  (root conditions by construction, zero tip moment fixing Q), and lam the roots of the
  tip-shear condition, which reduces to

      a [1 + cos lam cosh lam + mu lam (cos lam sinh lam - sin lam cosh lam)]
        + b lam [cos lam sinh lam - sin lam cosh lam - 2 mu lam sin lam sinh lam] = 0.

  kappa -> inf (b = 0) is the clamped family of ``_modes`` exactly; kappa -> 0 (a = 0) is the
  pinned-free beam, whose first root tends to zero (lam_1^4 ~ 3 kappa / (1 + 3 mu): the rigid
  rotation of the boom about its hinge) and whose others tend to the roots of
  tan lam = tanh lam (mu = 0).
- ``"clamped_free"``: the same shapes with mu = 0 whatever the tip mass.
- ``"polynomial"``: phi_a(s) = s^a, a = 1..n (admissible for a free root slope).

Normalisation as in ``_modes``: int_0^1 phi^2 ds + mu_shape phi(1)^2 = 1 + mu_shape; the sign
makes phi'(0) > 0 (and phi''(0) > 0, which continues the clamped convention). The roots are found
by bracketing and bisection and differentiated implicitly in (mu, kappa) (``jax.custom_jvp``), so
every derivative with respect to the masses, EJ, L and k_r passes through them.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from ._modes import family_mass_ratio, gauss_legendre, power_shapes


def _weights(kappa):
    """(a, b) = (kappa, 1) / (1 + kappa)."""
    b = 1.0 / (1.0 + kappa)
    return kappa * b, b


def spring_frequency_function(lam, mass_ratio, kappa):
    """The root-spring, tip-mass frequency equation (module docstring) divided by cosh(lam).

    The division keeps it bounded for large lam; at lam -> 0 it tends to 2 a >= 0.
    """
    a, b = _weights(kappa)
    c, s, t = jnp.cos(lam), jnp.sin(lam), jnp.tanh(lam)
    clamped = 1.0 / jnp.cosh(lam) + c + mass_ratio * lam * (c * t - s)
    pinned = lam * (c * t - s - 2.0 * mass_ratio * lam * s * t)
    return a * clamped + b * pinned


def _grid(lam_max):
    # Geometric near zero, where the first root sits for a soft spring (lam_1 ~ kappa^(1/4)),
    # then as fine as ``_modes`` (roots are at least ~pi/2 apart above it).
    return jnp.concatenate(
        [jnp.geomspace(1e-6, 0.05, 200, endpoint=False), jnp.linspace(0.05, lam_max, 4000)]
    )


def _bracket_and_bisect(n: int, mass_ratio, kappa):
    # Every root lies below its clamped counterpart (a stiffer root raises every frequency),
    # which lies below (2k - 1) pi / 2 + 0.2 for all mu >= 0 (see ``_modes``).
    grid = _grid((2 * n - 1) * np.pi / 2 + 0.5)
    values = spring_frequency_function(grid, mass_ratio, kappa)
    change = jnp.sign(values[:-1]) != jnp.sign(values[1:])
    (idx,) = jnp.nonzero(change, size=n, fill_value=0)
    lo, hi = grid[idx], grid[idx + 1]
    f_lo = spring_frequency_function(lo, mass_ratio, kappa)

    def body(_, carry):
        lo, hi, f_lo = carry
        mid = 0.5 * (lo + hi)
        f_mid = spring_frequency_function(mid, mass_ratio, kappa)
        same = jnp.sign(f_mid) == jnp.sign(f_lo)
        return jnp.where(same, mid, lo), jnp.where(same, hi, mid), jnp.where(same, f_mid, f_lo)

    lo, hi, _ = jax.lax.fori_loop(0, 64, body, (lo, hi, f_lo))
    return 0.5 * (lo + hi)


@functools.partial(jax.custom_jvp, nondiff_argnums=(0,))
def spring_roots(n: int, mass_ratio, kappa):
    """The first ``n`` roots lam_k of the root-spring, tip-mass frequency equation.

    **Arguments:**

    - `n`: number of roots (static).
    - `mass_ratio`: mu = m2 / m1 >= 0 (scalar).
    - `kappa`: k_r L / EJ > 0 (scalar), the dimensionless root stiffness.

    **Returns:** array of shape (n,), ascending; between the pinned-free roots (kappa -> 0, the
    first tending to 0) and the clamped-free roots of ``_modes.beam_roots`` (kappa -> inf).
    Derivatives are implicit: d lam = -(F_mu d mu + F_kappa d kappa) / F_lam.
    """
    return _bracket_and_bisect(n, jax.lax.stop_gradient(mass_ratio), jax.lax.stop_gradient(kappa))


@spring_roots.defjvp
def _spring_roots_jvp(n, primals, tangents):
    mass_ratio, kappa = primals
    dmu, dkappa = tangents
    lam = spring_roots(n, mass_ratio, kappa)
    grads = jax.vmap(
        jax.grad(spring_frequency_function, argnums=(0, 1, 2)), in_axes=(0, None, None)
    )(lam, mass_ratio, kappa)
    f_lam, f_mu, f_kappa = grads
    return lam, -(f_mu * dmu + f_kappa * dkappa) / f_lam


def _sinh_minus_sin(x):
    """sinh x - sin x, by its series for x < 1 (the direct difference cancels as x^3 / 3)."""
    x2 = x * x
    term, total = x * x2 / 6.0, x * x2 / 6.0
    for k in range(1, 8):
        term = term * x2 * x2 / ((4 * k) * (4 * k + 1) * (4 * k + 2) * (4 * k + 3))
        total = total + term
    return jnp.where(x < 1.0, 2.0 * total, jnp.sinh(x) - jnp.sin(x))


def _spring_shape_raw(lam, kappa, s):
    """phi, phi', phi'', phi''' of the unnormalised root-spring shape; lam (n,), s (m,) -> (n, m).

    Two evaluations of the same function, chosen per root: for lam >= 1 in exponentials, with
    the coefficient of e^x (of order e^-lam) formed without cancellation, as ``_modes`` does;
    for lam < 1 (the soft-spring first mode) in the functions cosh x -+ cos x, sinh x +- sin x,
    each computed without cancellation.
    """
    a, b = _weights(kappa)
    lam = lam[:, None]
    x = lam * s[None, :]
    p, r = a, b * lam  # coefficients of (cosh x - cos x) and (sinh x + sin x)
    cl, sl = jnp.cos(lam), jnp.sin(lam)

    # Large lam: phi = alpha e^x + beta e^-x - p cos x + g sin x.
    em = jnp.exp(-lam)
    denom = 1.0 - em**2 + 2.0 * sl * em  # 2 e^-lam (sinh lam + sin lam)
    q_big = -(a * (1.0 + em**2 + 2.0 * cl * em) + b * lam * (1.0 - em**2 - 2.0 * sl * em)) / denom
    ep = (a * (sl - cl - em) + 2.0 * b * lam * sl) * jnp.exp(x - lam) / denom  # alpha e^x
    en = 0.5 * (p - r - q_big) * jnp.exp(-x)  # beta e^-x
    g = r - q_big
    c, sn = jnp.cos(x), jnp.sin(x)
    big = (
        ep + en - p * c + g * sn,
        lam * (ep - en + p * sn + g * c),
        lam**2 * (ep + en + p * c - g * sn),
        lam**3 * (ep - en - p * sn - g * c),
    )

    # Small lam: phi = p f1 + r f2 + q f3 with f1' = f2, f2' = f4, f3' = f1, f4' = f3.
    def fs(y):
        f1 = 2.0 * (jnp.sinh(0.5 * y) ** 2 + jnp.sin(0.5 * y) ** 2)  # cosh - cos
        return f1, jnp.sinh(y) + jnp.sin(y), _sinh_minus_sin(y), jnp.cosh(y) + jnp.cos(y)

    _, f2l, f3l, f4l = fs(lam)
    q_small = -(a * f4l + b * lam * f3l) / f2l
    f1, f2, f3, f4 = fs(x)
    small = (
        p * f1 + r * f2 + q_small * f3,
        lam * (p * f2 + r * f4 + q_small * f1),
        lam**2 * (p * f4 + r * f3 + q_small * f2),
        lam**3 * (p * f3 + r * f1 + q_small * f4),
    )
    use_small = lam < 1.0
    return tuple(jnp.where(use_small, u, v) for u, v in zip(small, big))


def spring_mode_functions(mode_shape: str, n: int, mass_ratio, kappa, s, n_quad: int = 64):
    """Normalised root-spring shapes and their first three derivatives at points ``s``.

    **Arguments:**

    - `mode_shape`: ``"clamped_free_tip"``, ``"clamped_free"`` or ``"polynomial"`` (static).
    - `n`: number of modes per bending plane (static).
    - `mass_ratio`: mu = m2 / m1 of the boom.
    - `kappa`: k_r L / EJ > 0, the dimensionless root stiffness of this bending plane.
    - `s`: points in [0, 1], shape (m,).
    - `n_quad`: Gauss-Legendre points of the normalisation integral.

    **Returns:** `(phi, dphi, ddphi, dddphi)`, each of shape (n, m); derivatives with respect
    to s.
    """
    s = jnp.asarray(s)
    if mode_shape == "polynomial":
        return power_shapes(s, 1, n)
    mu = family_mass_ratio(mode_shape, mass_ratio)
    kappa = jnp.asarray(kappa)
    lam = spring_roots(n, mu, kappa)
    xq, wq = gauss_legendre(n_quad)
    m = s.shape[0]
    raw = _spring_shape_raw(lam, kappa, jnp.concatenate([s, jnp.asarray(xq), jnp.ones((1,))]))
    phi_q, phi_1 = raw[0][:, m:-1], raw[0][:, -1]
    gen_mass = phi_q**2 @ jnp.asarray(wq) + mu * phi_1**2
    scale = jnp.sqrt((1.0 + mu) / gen_mass)[:, None]
    return tuple(scale * f[:, :m] for f in raw)
