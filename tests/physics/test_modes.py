"""Beam mode shapes and roots against textbook values, boundary conditions, the beam ODE,
orthogonality, implicit derivatives and an extended-precision evaluation."""

from decimal import Decimal, getcontext

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import flexsat as fs

MASS_RATIOS = [0.0, 0.3, 1.0, 16.7]

# Jitted entry points (n and the family are static): eager bisection is slow to dispatch.
beam_roots = jax.jit(fs.beam_roots, static_argnums=0)
mode_functions = jax.jit(fs.mode_functions, static_argnums=(0, 1))


def _derivative_in_s(f, s):
    """Elementwise d/ds of a function mapping s (m,) -> (n, m), by forward-mode autodiff."""
    return jax.jvp(f, (s,), (jnp.ones_like(s),))[1]


def test_roots_textbook_cantilever():
    # Textbook clamped-free roots (e.g. Blevins, Formulas for Natural Frequency and Mode Shape,
    # table 8-1), quoted to 8 decimals: agreement to 1e-8 is all the quote allows.
    lam = np.asarray(beam_roots(4, jnp.asarray(0.0)))
    ref = np.array([1.87510407, 4.69409113, 7.85475744, 10.99554073])
    np.testing.assert_allclose(lam, ref, atol=1e-8)


def test_root_textbook_tip_mass():
    # lam1 = 1.24792 for m2/m1 = 1 (Blevins table 8-8), quoted to 5 decimals.
    lam = float(beam_roots(1, jnp.asarray(1.0))[0])
    assert abs(lam - 1.24792) < 1e-5


@pytest.mark.parametrize("mu", MASS_RATIOS)
def test_roots_solve_frequency_equation(mu):
    n = 6
    lam = np.asarray(beam_roots(n, jnp.asarray(mu)))
    assert np.all(np.diff(lam) > 1.0)  # ascending, distinct (roots are ~pi apart)
    # Residual of the *undivided* equation, relative to the size of its terms (cosh lam and
    # mu lam cosh lam): a root good to machine precision leaves ~1e-14 of that.
    c, ch, s, sh = np.cos(lam), np.cosh(lam), np.sin(lam), np.sinh(lam)
    resid = 1.0 + c * ch + mu * lam * (c * sh - s * ch)
    scale = ch * (1.0 + mu * lam)
    assert np.max(np.abs(resid) / scale) < 1e-12
    # No root is missed: between the cantilever roots, a root per interval (the k-th root lies
    # between the clamped-pinned root (k - 1/4) pi ~ and the k-th cantilever root).
    lam0 = np.asarray(beam_roots(n, jnp.asarray(0.0)))
    assert np.all(lam <= lam0 + 1e-12)
    assert np.all(lam[1:] > lam0[:-1])


@pytest.mark.parametrize("mu", MASS_RATIOS)
def test_shapes_boundary_conditions_and_ode(mu):
    n = 5
    lam = np.asarray(beam_roots(n, jnp.asarray(mu)))
    s0 = jnp.array([0.0])
    s1 = jnp.array([1.0])
    phi0, d10, _, _ = mode_functions("clamped_free_tip", n, mu, s0)
    phi1, _d11, d21, d31 = mode_functions("clamped_free_tip", n, mu, s1)
    phi0, d10, phi1, d21, d31 = (np.asarray(x)[:, 0] for x in (phi0, d10, phi1, d21, d31))
    # Shapes are O(1) and phi''' ~ lam^3: compare each condition on its natural scale.
    scale3 = lam**3
    np.testing.assert_allclose(phi0, 0.0, atol=1e-12)  # clamped: no displacement
    np.testing.assert_allclose(d10, 0.0, atol=1e-11)  # clamped: no slope
    np.testing.assert_allclose(d21 / lam**2, 0.0, atol=1e-10)  # free: no moment
    # Shear at the tip. Varying 1/2 int (m1/L) w_t^2 dy + 1/2 m2 w_t(L)^2 - 1/2 int EJ w_yy^2 dy
    # gives the boundary term EJ w_yyy(L) = m2 w_tt(L) = -m2 omega^2 w(L); with
    # omega^2 = lam^4 EJ / (m1 L^3) and y = L s: phi'''(1) = -mu lam^4 phi(1).
    np.testing.assert_allclose((d31 + mu * lam**4 * phi1) / scale3, 0.0, atol=1e-9)

    # The beam equation phi'''' = lam^4 phi in the interior, and the returned derivatives are
    # the derivatives of the returned shape (autodiff of each against the next).
    s = jnp.linspace(0.01, 0.99, 23)
    funcs = [lambda x, i=i: mode_functions("clamped_free_tip", n, mu, x)[i] for i in range(4)]
    vals = mode_functions("clamped_free_tip", n, mu, s)
    for i in range(3):
        ad = np.asarray(_derivative_in_s(funcs[i], s))
        np.testing.assert_allclose(
            ad / lam[:, None] ** (i + 1),
            np.asarray(vals[i + 1]) / lam[:, None] ** (i + 1),
            atol=1e-10,
        )
    d4 = np.asarray(_derivative_in_s(funcs[3], s))
    np.testing.assert_allclose(d4 / lam[:, None] ** 4, np.asarray(vals[0]), atol=1e-9)
    # Textbook sign: phi''(0) > 0 (the mu = 0 shape has phi''(0) = 2 lam^2 before scaling).
    _, _, d20, _ = mode_functions("clamped_free_tip", n, mu, s0)
    assert np.all(np.asarray(d20) > 0)


@pytest.mark.parametrize("mu", MASS_RATIOS)
def test_orthogonality_and_normalisation(mu):
    n = 6
    x, w = np.polynomial.legendre.leggauss(120)  # independent of the model's 64-point rule
    s, w = 0.5 * (x + 1), 0.5 * w
    phi, *_ = mode_functions("clamped_free_tip", n, mu, jnp.asarray(s))
    tip, *_ = mode_functions("clamped_free_tip", n, mu, jnp.ones(1))
    phi, tip = np.asarray(phi), np.asarray(tip)[:, 0]
    gram = (phi * w) @ phi.T + mu * np.outer(tip, tip)
    # Distinct eigenfunctions of the tip-mass problem are orthogonal in this inner product;
    # each is scaled to generalized mass 1 + mu. 120-point Gauss is exact to roundoff here.
    np.testing.assert_allclose(gram, (1.0 + mu) * np.eye(n), atol=1e-11 * (1 + mu))
    # Stiffness is diagonal too, with entries lam^4 (1 + mu) (Rayleigh quotient of a mode).
    _, _, d2, _ = mode_functions("clamped_free_tip", n, mu, jnp.asarray(s))
    d2 = np.asarray(d2)
    lam = np.asarray(beam_roots(n, jnp.asarray(mu)))
    stiff = (d2 * w) @ d2.T
    np.testing.assert_allclose(
        stiff / np.sqrt(np.outer(lam**4, lam**4)), (1.0 + mu) * np.eye(n), atol=1e-9 * (1 + mu)
    )


@pytest.mark.parametrize("mu", [0.0, 0.5, 2.0])
def test_root_derivative_vs_finite_difference(mu):
    n = 4

    def f(m):
        return beam_roots(n, m)

    fwd = np.asarray(jax.jacfwd(f)(jnp.asarray(mu)))
    rev = np.asarray(jax.jacrev(f)(jnp.asarray(mu)))
    # Central differences with h = 1e-5: truncation ~ h^2 lam''' ~ 1e-10, roundoff of the
    # bisected roots (~1e-15) / h ~ 1e-10; so 1e-7 relative is a safe margin.
    h = 1e-5
    fd = (np.asarray(f(jnp.asarray(mu + h))) - np.asarray(f(jnp.asarray(mu - h)))) / (2 * h)
    assert np.all(fd < 0)  # a heavier tip lowers every root
    np.testing.assert_allclose(fwd, fd, rtol=1e-7)
    np.testing.assert_allclose(rev, fd, rtol=1e-7)


def test_shape_derivative_wrt_mass_ratio():
    # The gradient of a shape value passes through the root (implicit) and sigma.
    s = jnp.array([0.3, 0.7, 1.0])

    def f(m):
        return mode_functions("clamped_free_tip", 3, m, s)[0]

    mu, h = 0.8, 1e-5
    ad = np.asarray(jax.jacfwd(f)(jnp.asarray(mu)))
    fd = (np.asarray(f(jnp.asarray(mu + h))) - np.asarray(f(jnp.asarray(mu - h)))) / (2 * h)
    np.testing.assert_allclose(ad, fd, rtol=1e-6, atol=1e-8)


def test_clamped_free_family_ignores_tip_mass():
    s = jnp.linspace(0, 1, 7)
    a = mode_functions("clamped_free", 3, 2.5, s)
    b = mode_functions("clamped_free_tip", 3, 0.0, s)
    for x, y in zip(a, b):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=0, atol=1e-13)


def test_polynomial_family():
    n = 5
    s = jnp.linspace(0.0, 1.0, 11)
    phi, d1, d2, d3 = (np.asarray(x) for x in mode_functions("polynomial", n, 0.0, s))
    sn = np.asarray(s)
    for a in range(n):
        p = a + 2
        np.testing.assert_allclose(phi[a], sn**p, atol=1e-15)
        np.testing.assert_allclose(d1[a], p * sn ** (p - 1), atol=1e-13)
        np.testing.assert_allclose(d2[a], p * (p - 1) * sn ** (p - 2), atol=1e-12)
        np.testing.assert_allclose(
            d3[a], p * (p - 1) * (p - 2) * (sn ** (p - 3) if p >= 3 else 0 * sn), atol=1e-12
        )
    # Admissible: clamped root conditions.
    assert np.all(phi[:, 0] == 0) and np.all(d1[:, 0] == 0)
    assert np.all(np.isfinite(d3))
    assert mode_functions("polynomial", n, 0.0, s)[0].shape == (n, 11)


# --- extended-precision reference for n = 10 ------------------------------------------------

getcontext().prec = 60


def _dec_sin_cos(x: Decimal):
    """sin, cos by Taylor series in 60-digit decimal arithmetic (|x| <= ~35 here)."""
    term_s, term_c = x, Decimal(1)
    s, c = term_s, term_c
    x2 = x * x
    k = 1
    while True:
        term_c = -term_c * x2 / ((2 * k - 1) * (2 * k))
        term_s = -term_s * x2 / ((2 * k) * (2 * k + 1))
        c += term_c
        s += term_s
        k += 1
        if abs(term_s) < Decimal(10) ** -55 and abs(term_c) < Decimal(10) ** -55 and k > 5:
            return s, c


def _dec_shape(lam: float, s: float):
    """The textbook formula cosh - cos - sigma (sinh - sin), evaluated in 60 digits."""
    L = Decimal(lam)
    ch, sh = (L.exp() + (-L).exp()) / 2, (L.exp() - (-L).exp()) / 2
    sn, cn = _dec_sin_cos(L)
    sigma = (ch + cn) / (sh + sn)
    x = L * Decimal(s)
    chx, shx = (x.exp() + (-x).exp()) / 2, (x.exp() - (-x).exp()) / 2
    snx, cnx = _dec_sin_cos(x)
    return float(chx - cnx - sigma * (shx - snx))


@pytest.mark.parametrize("mu", [0.0, 1.0])
def test_shape_n10_matches_extended_precision(mu):
    n = 10
    lam = np.asarray(beam_roots(n, jnp.asarray(mu)))
    assert lam[-1] > 28  # cosh(lam) ~ 1e12: the direct formula loses ~12 digits
    s = np.array([0.1, 0.35, 0.6, 0.85, 0.97, 1.0])
    model = np.asarray(mode_functions("clamped_free_tip", n, mu, jnp.asarray(s))[0])
    x, w = np.polynomial.legendre.leggauss(100)
    sq, wq = 0.5 * (x + 1), 0.5 * w
    for a in (n - 3, n - 1):
        raw_q = np.array([_dec_shape(float(lam[a]), float(si)) for si in sq])
        tip = _dec_shape(float(lam[a]), 1.0)
        scale = np.sqrt((1 + mu) / (raw_q**2 @ wq + mu * tip**2))
        ref = scale * np.array([_dec_shape(float(lam[a]), float(si)) for si in s])
        # Shapes are O(1); the reference is exact to ~1e-15, the model's stable evaluation should
        # be good to ~1e-12; 1e-10 leaves margin. The naive float64 formula misses by ~1e-4.
        np.testing.assert_allclose(model[a], ref, atol=1e-10)
        la = lam[a]
        sigma = (np.cosh(la) + np.cos(la)) / (np.sinh(la) + np.sin(la))
        naive = scale * (
            np.cosh(la * s) - np.cos(la * s) - sigma * (np.sinh(la * s) - np.sin(la * s))
        )
        assert np.max(np.abs(naive - ref)) > 1e3 * np.max(np.abs(model[a] - ref))


def _bisect_roots(n, mu):
    """The first n roots of the clamped-free-with-tip-mass frequency equation
    1 + cos l cosh l + mu l (cos l sinh l - sin l cosh l) = 0 (divided by cosh l), found here by a
    scan for sign changes and bisection in plain Python floats (nothing of flexsat)."""
    import math

    def f(x):
        return 1.0 / math.cosh(x) + math.cos(x) + mu * x * (math.cos(x) * math.tanh(x) - math.sin(x))

    roots, x, step = [], 1e-3, 1e-3
    while len(roots) < n:
        if f(x) * f(x + step) < 0:
            lo, hi = x, x + step
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if f(lo) * f(mid) > 0 else (lo, mid)
            roots.append(0.5 * (lo + hi))
        x += step
    return np.array(roots)


@pytest.mark.parametrize("mode_shape, tip_mass", [("clamped_free", 5.0), ("clamped_free_tip", 0.6),
                                                  ("clamped_free_tip", 5.0)])  # fmt: skip
def test_cantilever_frequencies_are_the_euler_bernoulli_frequencies(mode_shape, tip_mass):
    """omega_k = lam_k^2 sqrt(EJ / (m1 L^3)) with lam_k the roots of the frequency equation,
    root-found here (no tip mass: lam_1 = 1.8751...); with a heavy tip mass the first is
    also close to the spring-mass limit sqrt(k / (m2 + 33/140 m1)), k = 3 EJ / L^3."""
    from helpers import default_like

    frequencies = jax.jit(fs.cantilever_frequencies, static_argnums=1)
    sat = default_like(n_modes=3, mode_shape=mode_shape, tip_mass=tip_mass, EJ=4.0, length=12.0)
    m1, ej, length = 0.3, 4.0, 12.0
    mu = 0.0 if mode_shape == "clamped_free" else tip_mass / m1
    lam = _bisect_roots(4, mu)
    if mu == 0.0:
        assert abs(lam[0] - 1.8751040687) < 1e-9
    scale = np.sqrt(ej / (m1 * length**3))
    # The roots are bisected to ~1e-16 and the model's to ~1e-14 (test_roots_solve_frequency_
    # equation): the frequencies agree to a few ulps of lam^2.
    np.testing.assert_allclose(np.asarray(frequencies(sat)), lam[:3] ** 2 * scale,
                               rtol=1e-12)  # fmt: skip
    np.testing.assert_allclose(np.asarray(frequencies(sat, 4)), lam**2 * scale,
                               rtol=1e-12)  # fmt: skip
    if mu > 10:
        # Rayleigh's spring-mass model of the first mode: 0.1 % for m2 / m1 = 16.7 (measured
        # 0.006 %: it is exact as m2 / m1 -> infinity).
        rayleigh = np.sqrt(3 * ej / length**3 / (tip_mass + 33 / 140 * m1))
        np.testing.assert_allclose(float(frequencies(sat)[0]), rayleigh, rtol=1e-3)


def test_cantilever_frequencies_of_polynomial_shapes_are_none():
    from helpers import default_like

    assert fs.cantilever_frequencies(default_like(mode_shape="polynomial")) is None
