"""Assumed-mode shapes of a clamped-free boom, as pure JAX functions.

Model (seed section 2, physics notes section 5): a boom of length L is described in the
dimensionless arc length s = y / L in [0, 1], clamped at the root s = 0 and free at s = 1, where
a point tip mass m2 sits (no rotary inertia). The transverse deflection in either bending plane is
w(s, t) = sum_a q_a(t) phi_a(s); the same shapes serve both planes and both booms (seed (2.6)).

Families (``mode_shape`` in the configuration):

- ``"clamped_free_tip"`` (default): the normal modes of the uniform clamped-free beam carrying the
  tip mass, phi(s) = cosh(lam s) - cos(lam s) - sigma (sinh(lam s) - sin(lam s)), with
  sigma = (cosh lam + cos lam) / (sinh lam + sin lam) (zero moment at the tip) and lam the roots of
  1 + cos(lam) cosh(lam) + mu lam (cos(lam) sinh(lam) - sin(lam) cosh(lam)) = 0, mu = m2 / m1.
  The roots depend on mu, so derivatives with respect to the masses pass through them: they are
  found by bracketing and bisection and differentiated implicitly (``jax.custom_jvp``).
- ``"clamped_free"``: the same shapes with mu = 0 whatever the tip mass (the textbook cantilever).
- ``"polynomial"``: phi_a(s) = s^(a + 1), a = 1..n (admissible: phi(0) = phi'(0) = 0).

Normalisation: the beam shapes are scaled so that the boom's generalized mass
int_0^1 phi^2 ds + mu_shape phi(1)^2 equals 1 + mu_shape (mu_shape = the mass ratio the shapes
were built with). For mu_shape = 0 this is the textbook shape, with phi''(0) = 2 lam^2 > 0 fixing
the sign. Modal coordinates q_a therefore carry the unit of length (metres).

All functions are differentiable in ``mass_ratio``; ``n`` and the family are static.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

MODE_SHAPES = ("clamped_free_tip", "clamped_free", "polynomial")


def frequency_function(lam, mass_ratio):
    """The clamped-free-with-tip-mass frequency equation divided by cosh(lam).

    Its roots are those of 1 + cos(lam) cosh(lam) + mu lam (cos(lam) sinh(lam) - sin(lam)
    cosh(lam)); the division keeps it bounded for large lam.
    """
    return (
        1.0 / jnp.cosh(lam)
        + jnp.cos(lam)
        + mass_ratio * lam * (jnp.cos(lam) * jnp.tanh(lam) - jnp.sin(lam))
    )


def _bracket_and_bisect(n: int, mass_ratio):
    # The k-th root lies below (2k - 1) pi / 2 + 0.2 for every mu >= 0 (it falls from the
    # cantilever root towards the clamped-pinned root as mu grows), and roots are at least
    # ~pi/2 apart: a fine grid brackets each one.
    lam_max = (2 * n - 1) * np.pi / 2 + 0.5
    grid = jnp.linspace(1e-4, lam_max, int(lam_max / 5e-3) + 1)
    values = frequency_function(grid, mass_ratio)
    change = jnp.sign(values[:-1]) != jnp.sign(values[1:])
    (idx,) = jnp.nonzero(change, size=n, fill_value=0)
    lo, hi = grid[idx], grid[idx + 1]
    f_lo = frequency_function(lo, mass_ratio)

    def body(_, carry):
        lo, hi, f_lo = carry
        mid = 0.5 * (lo + hi)
        f_mid = frequency_function(mid, mass_ratio)
        same = jnp.sign(f_mid) == jnp.sign(f_lo)
        return jnp.where(same, mid, lo), jnp.where(same, hi, mid), jnp.where(same, f_mid, f_lo)

    lo, hi, _ = jax.lax.fori_loop(0, 64, body, (lo, hi, f_lo))
    return 0.5 * (lo + hi)


@functools.partial(jax.custom_jvp, nondiff_argnums=(0,))
def beam_roots(n: int, mass_ratio):
    """The first ``n`` roots lam_k of the clamped-free frequency equation with tip-mass ratio mu.

    **Arguments:**

    - `n`: number of roots (static).
    - `mass_ratio`: mu = m2 / m1 >= 0 (scalar).

    **Returns:** array of shape (n,), ascending. lam_1 = 1.87510 for mu = 0, 1.24792 for mu = 1.
    Derivatives with respect to mu are implicit: d lam / d mu = -(dF/dmu) / (dF/dlam).
    """
    return _bracket_and_bisect(n, jax.lax.stop_gradient(mass_ratio))


@beam_roots.defjvp
def _beam_roots_jvp(n, primals, tangents):
    (mass_ratio,) = primals
    (dmu,) = tangents
    lam = beam_roots(n, mass_ratio)
    f_lam = jax.vmap(jax.grad(frequency_function, argnums=0), in_axes=(0, None))(lam, mass_ratio)
    f_mu = jax.vmap(jax.grad(frequency_function, argnums=1), in_axes=(0, None))(lam, mass_ratio)
    return lam, -f_mu / f_lam * dmu


def _beam_shape_raw(lam, s):
    """phi, phi', phi'', phi''' of the unnormalised beam shape, evaluated stably.

    cosh(x) - sigma sinh(x) loses all digits for large x when written directly; with
    a = 1 - sigma computed without cancellation it equals (a e^x + (2 - a) e^-x) / 2.
    Shapes: lam (n,), s (m,) -> four arrays of shape (n, m).
    """
    lam = lam[:, None]
    x = lam * s[None, :]
    em = jnp.exp(-lam)
    denom = 1.0 - em**2 + 2.0 * jnp.sin(lam) * em  # 2 e^-lam (sinh lam + sin lam)
    one_minus_sigma_num = jnp.sin(lam) - jnp.cos(lam) - em  # (1 - sigma)(sinh + sin)
    sigma = (jnp.cosh(lam) + jnp.cos(lam)) / (jnp.sinh(lam) + jnp.sin(lam))
    e1 = one_minus_sigma_num * 2.0 * jnp.exp(x - lam) / denom  # (1 - sigma) e^x
    e2 = (1.0 + sigma) * jnp.exp(-x)  # (1 + sigma) e^-x
    ch = 0.5 * (e1 + e2)  # cosh x - sigma sinh x
    sh = 0.5 * (e1 - e2)  # sinh x - sigma cosh x
    c, sn = jnp.cos(x), jnp.sin(x)
    phi = ch - c + sigma * sn
    d1 = lam * (sh + sn + sigma * c)
    d2 = lam**2 * (ch + c - sigma * sn)
    d3 = lam**3 * (sh - sn - sigma * c)
    return phi, d1, d2, d3


def gauss_legendre(n_points: int):
    """Gauss-Legendre nodes and weights on [0, 1] (numpy, float64)."""
    x, w = np.polynomial.legendre.leggauss(n_points)
    return 0.5 * (x + 1.0), 0.5 * w


def power_shapes(s, first: int, n: int):
    """s^p, p = first .. first + n - 1, and their first three derivatives, each (n, m)."""
    p = jnp.arange(first, first + n, dtype=s.dtype)[:, None]

    def power(k):  # s^(p - k), zero where p < k (a derivative of a lower power)
        return jnp.where(p >= k, s[None, :] ** jnp.maximum(p - k, 0), 0.0)

    return power(0), p * power(1), p * (p - 1) * power(2), p * (p - 1) * (p - 2) * power(3)


def family_mass_ratio(mode_shape: str, mass_ratio):
    """The tip-mass ratio a beam family's shapes use (0 for ``clamped_free``)."""
    if mode_shape == "clamped_free_tip":
        return jnp.asarray(mass_ratio)
    if mode_shape == "clamped_free":
        return jnp.zeros_like(jnp.asarray(mass_ratio))
    raise ValueError(f"mode_shape must be one of {MODE_SHAPES}, got {mode_shape!r}")


def mode_functions(mode_shape: str, n: int, mass_ratio, s, n_quad: int = 64):
    """Evaluate the normalised shapes and their first three derivatives at points ``s``.

    **Arguments:**

    - `mode_shape`: one of ``MODE_SHAPES`` (static).
    - `n`: number of modes per bending plane (static).
    - `mass_ratio`: mu = m2 / m1 of the boom (used by ``"clamped_free_tip"``).
    - `s`: points in [0, 1], shape (m,).
    - `n_quad`: Gauss-Legendre points of the normalisation integral.

    **Returns:** `(phi, dphi, ddphi, dddphi)`, each of shape (n, m); derivatives are with
    respect to s.
    """
    s = jnp.asarray(s)
    if mode_shape == "polynomial":
        return power_shapes(s, 2, n)
    mu = family_mass_ratio(mode_shape, mass_ratio)
    lam = beam_roots(n, mu)
    xq, wq = gauss_legendre(n_quad)
    m = s.shape[0]
    # One evaluation at the requested points, the normalisation nodes and the tip.
    raw = _beam_shape_raw(lam, jnp.concatenate([s, jnp.asarray(xq), jnp.ones((1,))]))
    phi_q, phi_1 = raw[0][:, m:-1], raw[0][:, -1]
    gen_mass = phi_q**2 @ jnp.asarray(wq) + mu * phi_1**2
    scale = jnp.sqrt((1.0 + mu) / gen_mass)[:, None]
    return tuple(scale * f[:, :m] for f in raw)


def mode_roots(mode_shape: str, n: int, mass_ratio):
    """lam_k of the beam families (``None`` for ``"polynomial"``)."""
    if mode_shape == "polynomial":
        return None
    mu = mass_ratio if mode_shape == "clamped_free_tip" else jnp.zeros_like(mass_ratio)
    return beam_roots(n, jnp.asarray(mu))
