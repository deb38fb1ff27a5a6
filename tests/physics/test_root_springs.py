"""Root rotational springs and dashpots (``booms.root_stiffness``, ``booms.root_damping``).

References written here, independently of ``flexsat._spring_modes``:

- the characteristic equation of the uniform beam with a rotational root spring and a tip mass as
  the 4x4 determinant of its boundary conditions in the basis cosh, sinh, cos, sin (roots by
  scipy's brentq), and the pinned-free one (w''(0) = 0) likewise;
- the rigid hinged boom: the bar on a spring and dashpot, I = L^2 (m1 / 3 + m2),
  omega^2 = k_r / I, zeta = c_r / (2 sqrt(k_r I));
- the hinged rigid boom in a circular orbit (hub inert and fixed in the orbital frame), derived
  from the Hill potential -3/2 n^2 x_radial^2 + 1/2 n^2 x_normal^2 about a hinge at height R1:
  in-plane omega^2 = 3 n^2 (1 + R1 S1 / S2), out-of-plane omega^2 = n^2 (4 + 3 R1 S1 / S2),
  S1 = int x dm = L (m1 / 2 + m2), S2 = int x^2 dm = L^2 (m1 / 3 + m2);
- a free hub of realistic mass and inertia with two rigid bars (uniform rods plus tip masses)
  hinged at the roots on rotational springs (``hinged_reference_eigenvalues``): its Lagrangian
  is written from the positions of point masses about the system's centre of mass, in the
  orbiting frame with Hill's tidal potential (or in free space), and linearised by autodiff.
"""

import warnings

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
import scipy.optimize

import flexsat as fs
from flexsat._physics._spring_modes import spring_roots
from flexsat.config import config_from_models, parse_config

L, M1, M2, EJ = 15.0, 0.3, 5.0, 5.0
MU_RATIO = M2 / M1
BASE = np.sqrt(EJ / (M1 * L**3))  # lam^2 BASE = omega (rad/s)


def boundary_matrix(lam, kappa, mu, root="spring"):
    """Rows: w(0) = 0, the root condition (``root``: "spring" w''(0) - kappa w'(0) = 0,
    "pinned" w''(0) = 0, "clamped" w'(0) = 0), w''(1) = 0,
    w'''(1) + mu lam^4 w(1) = 0, for w = A cosh + B sinh + C cos + D sin of lam s (divided by
    powers of lam)."""
    lam = np.asarray(lam, float)
    ch, sh, c, s = np.cosh(lam), np.sinh(lam), np.cos(lam), np.sin(lam)
    one, zero = np.ones_like(lam), np.zeros_like(lam)
    root = {
        "spring": [lam, -kappa * one, -lam, -kappa * one],
        "pinned": [one, zero, -one, zero],
        "clamped": [zero, one, zero, one],
    }[root]
    rows = [
        [one, zero, one, zero],
        root,
        [ch, sh, -c, -s],
        [sh + mu * lam * ch, ch + mu * lam * sh, s + mu * lam * c, -c + mu * lam * s],
    ]
    return np.moveaxis(np.array(rows), (0, 1), (-2, -1))  # (..., 4, 4)


def reference_roots(n, kappa, mu, root="spring"):
    """The first n positive roots of det(boundary_matrix) = 0 (scan plus brentq)."""

    def det(x):
        return np.linalg.det(boundary_matrix(x, kappa, mu, root)) / np.cosh(x) ** 2

    # (The pinned determinant also vanishes at lam = 0, the rigid rotation: start above it.)
    low = [] if root == "pinned" else [np.geomspace(1e-4, 0.1, 400)]
    grid = np.concatenate([*low, np.linspace(0.1, 4 * n + 2, 20000)])
    vals = det(grid)
    roots = [
        scipy.optimize.brentq(det, grid[i], grid[i + 1], xtol=1e-15, rtol=1e-15)
        for i in np.nonzero(np.sign(vals[:-1]) != np.sign(vals[1:]))[0]
    ]
    return np.array(roots[:n])


def reference_shape(lam, kappa, mu):
    """The null vector of the boundary matrix as a function phi(s) and phi'(0)."""
    _, _, vt = np.linalg.svd(boundary_matrix(lam, kappa, mu))
    a, b, c, d = vt[-1]

    def phi(s):
        x = lam * s
        return a * np.cosh(x) + b * np.sinh(x) + c * np.cos(x) + d * np.sin(x)

    return phi, lam * (b + d)


def satellite(root_stiffness, root_damping=0.0, n_modes=2, hub_mass=1e12, ej=EJ, log_dec=0.0):
    # Springs as [in-plane, out-of-plane] arrays throughout: one compiled model per n_modes.
    if root_stiffness is not None:
        root_stiffness = np.broadcast_to(np.asarray(root_stiffness, float), (2,))
    root_damping = np.broadcast_to(np.asarray(root_damping, float), (2,))
    hub = fs.Hub(hub_mass, [1.2 * hub_mass, 1.5 * hub_mass, hub_mass])
    booms = fs.Booms(
        L,
        M1,
        M2,
        ej,
        0.0,
        [0.0, 0.5],
        log_dec,
        n_modes,
        root_stiffness=root_stiffness,
        root_damping=root_damping,
    )
    return fs.Satellite(hub, booms)


def orbit_with_rate(n_rate):
    mu = 3.986004418e14
    return fs.Orbit(mu, (mu / n_rate**2) ** (1.0 / 3.0), 0.0, 0.0)


CANTILEVER = orbit_with_rate(1e-9)  # orbital effects (n / omega)^2 ~ 1e-15: negligible


def boom_modes(sat, orbit):
    """(frequencies, damping ratios) of the 4n boom modes (the 3 slow attitude modes dropped)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = fs.modes(sat, orbit)
    keep = np.argsort(m.frequencies_rad_s)[3:]
    return m.frequencies_rad_s[keep], m.damping_ratios[keep]


def test_roots_against_boundary_determinant():
    # The model's roots (bisection on its own closed form) against the independent determinant,
    # over 15 decades of kappa; bisection converges to ~1e-15, brentq to 1e-15.
    roots = jax.jit(spring_roots, static_argnums=0)
    for kappa in [1e-8, 1e-3, 0.1, 1.0, 10.0, 1e3, 1e7]:
        for mu in [0.0, MU_RATIO]:
            lam = np.asarray(roots(3, mu, kappa))
            ref = reference_roots(3, kappa, mu)
            np.testing.assert_allclose(lam, ref, rtol=1e-10)


@pytest.mark.verify
def test_cantilever_limit_frequencies_both_planes():
    # Inert hub, negligible orbital rate: the 4n boom frequencies are lam_k(kappa_p)^2 BASE, each
    # twice (two booms), for in-plane and out-of-plane root stiffnesses that differ.
    kr = np.array([0.2, 7.0])  # N m/rad
    freqs, _ = boom_modes(satellite(kr), CANTILEVER)
    expected = np.sort(
        np.concatenate(
            [np.repeat(reference_roots(2, k * L / EJ, MU_RATIO) ** 2 * BASE, 2) for k in kr]
        )
    )
    # The assumed modes are the exact eigenfunctions: agreement to the eigen-solver's accuracy.
    np.testing.assert_allclose(freqs, expected, rtol=1e-8)


def test_stiff_and_soft_limits():
    # Frequencies rise monotonically with k_r, reach the clamped model (root_stiffness omitted) as
    # k_r -> inf and the pinned-free beam (plus the rigid hinged rotation) as k_r -> 0.
    clamped = np.repeat(reference_roots(2, 0.0, MU_RATIO, "clamped") ** 2 * BASE, 4)
    sweep = [1e-7, 1e-4, 1e-2, 1.0, 1e2, 1e4, 1e7]
    freqs = np.array([boom_modes(satellite(k), CANTILEVER)[0] for k in sweep])
    assert np.all(np.diff(freqs, axis=0) > 0)
    # 1 - f(k_r) / f_clamped = O(1 / kappa) = O(1e-7) at k_r = 1e7 N m/rad.
    np.testing.assert_allclose(freqs[-1], clamped, rtol=1e-6)
    assert np.max(np.abs(freqs[-2] / clamped - 1)) > 1e-5  # and it is a limit, not a plateau
    # Soft end: the rigid rotation of the bar on the spring, omega^2 = k_r / I (relative error
    # O(kappa) = 1e-7), and the first pinned-free elastic root (error O(kappa)).
    inertia = L**2 * (M1 / 3 + M2)
    np.testing.assert_allclose(freqs[0, :4], np.sqrt(sweep[0] / inertia), rtol=1e-5)
    pinned = reference_roots(1, 0.0, MU_RATIO, "pinned")[0] ** 2 * BASE
    np.testing.assert_allclose(freqs[0, 4:], pinned, rtol=1e-5)
    assert np.max(np.abs(freqs[1, 4:] / pinned - 1)) > 1e-5


def test_root_dashpot_damping():
    # The first mode of each plane: the dashpot's modal damping ratio
    # zeta = c_r theta'^2 / (2 omega M_gen), theta' = phi'(0) / L, with the shape written here
    # (exact for one mode; the dashpot's coupling to the second mode shifts it by O(zeta^2)).
    kr, cr = np.array([2.0, 2.0]), np.array([0.05, 0.2])
    freqs, zetas = (x[:4] for x in boom_modes(satellite(kr, cr), CANTILEVER))
    kappa = kr[0] * L / EJ
    lam = reference_roots(1, kappa, MU_RATIO)[0]
    phi, slope = reference_shape(lam, kappa, MU_RATIO)
    m_gen = M1 * scipy.integrate.quad(lambda s: phi(s) ** 2, 0, 1, epsabs=0, epsrel=1e-13)[0]
    m_gen += M2 * phi(1.0) ** 2
    omega = lam**2 * BASE
    expected = np.sort(np.repeat(cr * (slope / L) ** 2 / (2 * omega * m_gen), 2))
    np.testing.assert_allclose(freqs, omega, rtol=1e-6)  # shifted O(zeta^2) ~ 2e-7 by damping
    np.testing.assert_allclose(np.sort(zetas), expected, rtol=1e-5)
    # Soft spring: the rigid bar's zeta = c_r / (2 sqrt(k_r I)) (relative error O(kappa) = 3e-5).
    kr, cr = 1e-5, 1e-4
    zetas = boom_modes(satellite(kr, cr), CANTILEVER)[1][:4]
    inertia = L**2 * (M1 / 3 + M2)
    np.testing.assert_allclose(zetas, cr / (2 * np.sqrt(kr * inertia)), rtol=1e-4)


def test_hinged_boom_libration_in_orbit():
    # A stiff boom (EJ = 5e4 N m^2, elastic modes ~70 rad/s) on a very soft hinge spring, inert
    # hub, 800 km orbit: the boom librates like a rigid pendulum in the gravity-gradient field.
    orbit = fs.Orbit(3.986004418e14, 7178137.0, 0.0, 0.0)
    n = float(np.sqrt(orbit.mu / orbit.semi_major_axis**3))
    kr = 1e-9  # N m/rad; k_r / S2 ~ 1e-12 (rad/s)^2 is kept in the reference
    freqs = boom_modes(satellite(kr, ej=5e4), orbit)[0][:4]
    r1, s1, s2 = 0.5, L * (M1 / 2 + M2), L**2 * (M1 / 3 + M2)
    in_plane = np.sqrt(3 * n**2 * (1 + r1 * s1 / s2) + kr / s2)
    out_plane = np.sqrt(n**2 * (4 + 3 * r1 * s1 / s2) + kr / s2)
    # Errors: boom elasticity (n / 70)^2 ~ 2e-10, hub coupling ~ boom/hub inertia ~ 1e-6.
    np.testing.assert_allclose(freqs, [in_plane] * 2 + [out_plane] * 2, rtol=1e-5)


@pytest.mark.verify
def test_gradient_of_frequency_wrt_root_stiffness():
    # d(boom frequency on its spring) / d(k_r), through the implicit root derivatives and the
    # shapes, against central differences of the model and of the determinant written here.
    base = satellite([0.5, 0.5], n_modes=1, hub_mass=100.0)

    def first_bending(kr):
        booms = eqx.tree_at(lambda b: b.root_stiffness, base.booms, jnp.stack([kr, kr]))
        return fs.coefficients(fs.Satellite(base.hub, booms)).boom_frequencies[0]

    kr, h = 0.5, 1e-4  # central-difference error ~ h^2 f''' / f' ~ 1e-8, round-off ~ 1e-12
    grad = jax.grad(first_bending)(kr)
    fd = (first_bending(kr + h) - first_bending(kr - h)) / (2 * h)
    assert grad > 1e-3
    np.testing.assert_allclose(grad, fd, rtol=1e-6)
    ref = [reference_roots(1, (kr + s * h) * L / EJ, MU_RATIO)[0] ** 2 * BASE for s in (1, -1)]
    np.testing.assert_allclose(grad, (ref[0] - ref[1]) / (2 * h), rtol=1e-6)


def test_clamped_default_unchanged():
    # The spring path with equal, very stiff springs reaches the clamped coefficients, and the
    # option is off by default (no key: clamped, the same object as before).
    sat = satellite(None, n_modes=2, hub_mass=100.0)
    assert sat.booms.root_stiffness is None
    c0 = fs.coefficients(sat)
    c1 = fs.coefficients(satellite(1e9, n_modes=2, hub_mass=100.0))
    assert np.all(np.asarray(c0.root_slope) == 0.0)
    # The spring family contains the clamped family as its limit: root slopes O(1 / kappa),
    # kappa = k_r L / EJ = 3e9. Measured, relative to each tensor's largest entry: 1.0e-12 (a,
    # g1: second order in the slope), 6.6e-10 (theta2), 1.3e-9 (k, which has the spring term
    # k_r phi'(0)^2 / L^2 ~ 1 / kappa). Bound: 5e-9 of the largest entry.
    for name in ("a", "theta2", "g1", "k"):
        ref = np.asarray(getattr(c0, name))
        np.testing.assert_allclose(getattr(c1, name), ref, rtol=0, atol=5e-9 * np.max(np.abs(ref)))


def test_config_keys_and_errors():
    cfg = parse_config({"booms": {"root_stiffness": [0.5, 3.0], "root_damping": 0.01}})
    assert np.allclose(cfg.satellite.booms.root_stiffness, [0.5, 3.0])
    assert np.allclose(cfg.satellite.booms.root_damping, 0.01)
    again = config_from_models(cfg.satellite, cfg.orbit)
    assert np.allclose(again.satellite.booms.root_stiffness, [0.5, 3.0])
    assert parse_config({}).satellite.booms.root_stiffness is None
    with pytest.raises(ValueError, match=r"booms\.root_stiffness = -1.0: must be finite and > 0"):
        parse_config({"booms": {"root_stiffness": -1.0}})
    with pytest.raises(ValueError, match=r"booms\.root_damping = \[-0.1, 0.0\]"):
        parse_config({"booms": {"root_stiffness": 1.0, "root_damping": [-0.1, 0.0]}})
    with pytest.raises(ValueError, match=r"booms\.root_damping needs booms\.root_stiffness"):
        parse_config({"booms": {"root_damping": 0.1}})
    with pytest.raises(ValueError, match=r"booms\.root_stiffness must be a scalar or \[in-plane"):
        parse_config({"booms": {"root_stiffness": [1.0, 2.0, 3.0]}})


# --- a free hub: rigid bars hinged on the root springs -----------------------------------------

HUB_MASS, HUB_J = 100.0, np.array([10.0, 12.0, 8.0])  # the default satellite's hub
HINGE_K = np.array([0.8, 2.0])  # N m/rad [in-plane, out-of-plane]


def _rotation(theta):
    """exp([theta x]) by its series to fourth order: exact through the second order in theta,
    which is all a linearisation about theta = 0 sees."""
    s = jnp.array(
        [[0.0, -theta[2], theta[1]], [theta[2], 0.0, -theta[0]], [-theta[1], theta[0], 0.0]]
    )
    r, term = jnp.eye(3), jnp.eye(3)
    for k in range(1, 5):
        term = term @ s / k
        r = r + term
    return r


def _hinged_lagrangian(z, n_rate, roots, axes, inplane):
    """L = T - V of the hub and the two hinged bars at z = (coordinates (7), rates (7)); see
    ``hinged_reference_eigenvalues``."""
    x, w = np.polynomial.legendre.leggauss(24)
    dist = np.concatenate([0.5 * (x + 1) * L, [L]])
    mass = np.concatenate([M1 / 2 * w, [M2]])
    normal = jnp.array([0.0, 1.0, 0.0])
    masses = np.concatenate([[HUB_MASS], mass, mass])
    frame_rate = jnp.stack([0.0, n_rate, 0.0])

    def positions(coords):
        hinge = coords[3:]
        pts = [jnp.zeros((1, 3))]
        for b in range(2):
            d = axes[b] + hinge[2 * b] * inplane[b] + hinge[2 * b + 1] * normal
            pts.append(roots[b] + dist[:, None] * (d / jnp.linalg.norm(d)))
        pts = jnp.concatenate(pts)
        pts = pts - masses @ pts / masses.sum()
        return pts @ _rotation(coords[:3]).T

    coords, rates = z[:7], z[7:]
    xs, xd = jax.jvp(positions, (coords,), (rates,))
    r, rd = jax.jvp(_rotation, (coords[:3],), (rates[:3],))
    wrel = r.T @ rd
    w_hub = jnp.stack([wrel[2, 1], wrel[0, 2], wrel[1, 0]]) + r.T @ frame_rate
    kinetic = 0.5 * masses @ jnp.sum((xd + jnp.cross(frame_rate, xs)) ** 2, axis=1)
    kinetic += 0.5 * w_hub @ (HUB_J * w_hub)
    k = r[2]  # the radial unit vector z3 in body axes
    tidal = -0.5 * n_rate**2 * masses @ (3 * xs[:, 2] ** 2 - jnp.sum(xs**2, axis=1))
    tidal += 0.5 * n_rate**2 * (3 * k @ (HUB_J * k) - HUB_J.sum())
    hinge = coords[3:]
    spring = 0.5 * (HINGE_K[0] * (hinge[0] ** 2 + hinge[2] ** 2))
    spring += 0.5 * (HINGE_K[1] * (hinge[1] ** 2 + hinge[3] ** 2))
    return kinetic - tidal - spring


# One compiled program for every orbit and geometry (they are arguments, not constants);
# forward over forward compiles about 3x faster than jax.hessian's reverse mode here.
_hinged_hessian = jax.jit(jax.jacfwd(jax.jacfwd(_hinged_lagrangian)))


def hinged_reference_eigenvalues(n_rate, g, r2, r1=0.5):
    """Eigenvalues of the linearised hub + two hinged rigid bars, about the along-track
    relative equilibrium (n_rate > 0) or rest in free space (n_rate ~ 0).

    Coordinates: the hub's rotation vector theta (body axes = orbital axes at 0) and per boom b
    the hinge angles (a_b in plane, c_b out of plane), the bar's direction
    d_b = normalize(e_b + a_b t_b + c_b x2). Point masses: the hub (at the body origin), each
    rod by 24 Gauss points, the tip; positions about the system's centre of mass (the hub's
    translation follows from it), rotated into the orbital frame, which turns at n_rate about
    z2. T = 1/2 sum m |x' + Omega x x|^2 + 1/2 w_hub.J w_hub; V = Hill's tidal potential
    -n^2 / 2 sum m (3 x_3^2 - |x|^2) (the hub's own inertia by MacCullagh's
    n^2 / 2 (3 k.J k - tr J)) plus 1/2 k_r (a^2 + c^2) per boom and plane.
    Linearised: M q'' + (C - C^T) q' - K q = 0 with M, C, K the blocks of the Hessian of L.
    """
    sg, cg = np.sin(g), np.cos(g)
    roots = jnp.array([[-r2, 0.0, r1], [-r2, 0.0, -r1]])
    axes = jnp.array([[-sg, 0.0, cg], [-sg, 0.0, -cg]])
    inplane = jnp.array([[cg, 0.0, sg], [-cg, 0.0, sg]])
    h = np.asarray(_hinged_hessian(jnp.zeros(14), jnp.asarray(n_rate), roots, axes, inplane))
    stiff, cross, mass_matrix = h[:7, :7], h[7:, :7], h[7:, 7:]
    a = np.block(
        [
            [np.zeros((7, 7)), np.eye(7)],
            [np.linalg.solve(mass_matrix, stiff), -np.linalg.solve(mass_matrix, cross - cross.T)],
        ]
    )
    return np.linalg.eigvals(a)


def _hinged_flexsat(n_rate, ej, g, r2):
    """flexsat's frequencies (rad/s, ascending) of the satellite of the hinged reference."""
    hub = fs.Hub(HUB_MASS, HUB_J)
    booms = fs.Booms(L, M1, M2, ej, g, [r2, 0.5], 0.0, 2, root_stiffness=HINGE_K)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # neutral attitude modes in free space
        return fs.modes(fs.Satellite(hub, booms), orbit_with_rate(n_rate)).frequencies_rad_s


@pytest.mark.verify
@pytest.mark.parametrize(
    "n_rate, g, r2",
    [(1e-9, 0.2, 0.3), (float(np.sqrt(3.986004418e14 / 7178137.0**3)), 0.0, 0.0)],
    ids=["free space, swept and offset booms", "800 km orbit"],
)
def test_free_hub_on_soft_root_springs_against_hinged_rigid_bars(n_rate, g, r2):
    # Stiff booms (EJ >= 1e5 N m^2) on soft root springs (0.8 and 2 N m/rad): rigid bars on
    # hinges, coupled to a free 100 kg hub (its rotation, and its recoil through the centre of
    # mass). In free space the 4 hinge modes (the symmetric ones recoil the hub, the
    # antisymmetric ones turn it); in orbit also the 3 librations, coupled with them. The beam
    # on its spring approaches the bar as kappa = k_r L / EJ -> 0 (error ~ kappa), so the
    # agreement improves tenfold per decade of EJ: measured 5.3e-5, 5.3e-6, 5.3e-7 relative
    # at EJ = 1e5, 1e6, 1e7 (both cases; the librations in orbit agree to better than 1e-8).
    lam = hinged_reference_eigenvalues(n_rate, g, r2)
    assert np.max(np.abs(lam.real)) < 1e-9 * np.max(np.abs(lam))  # conservative, stable
    ref = np.sort(lam[lam.imag > 1e-7].imag)
    count = 4 if n_rate < 1e-6 else 7
    assert len(ref) == count
    errors = []
    for ej in (1e5, 1e6, 1e7):
        got = _hinged_flexsat(n_rate, ej, g, r2)
        got = got[3:7] if n_rate < 1e-6 else got[:7]
        errors.append(np.max(np.abs(got / ref - 1)))
    assert errors[-1] < 1e-6
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 8) & (ratios < 12)), errors  # the O(kappa) law, so a true limit
