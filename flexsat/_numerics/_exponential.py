"""An exponential Runge-Kutta integrator for the stiff, lightly damped boom oscillators, as a
diffrax solver (``solver = "exprk4"``).

The ODE y' = f(t, y) is split about a fixed reference state y_ref as

    y' = L (y - y_ref) + g(t, y),      g(t, y) = f(t, y) - L (y - y_ref),

with L the Jacobian of the vector field at y_ref (the nominal attitude in the orbital frame,
undeformed booms at rest): the splitting is exact for any L; L only decides which part is
propagated exactly (the bending oscillators, whose top frequency sets an explicit method's
step) and which part is treated explicitly (the slow attitude motion and every nonlinearity).
L is diagonalised once per solve into a real block form L = P B P^-1 (blocks [lambda] for real
eigenvalues and [[a, b], [-b, a]] for pairs), so the phi-functions of h B are O(d) scalar work
per step and each stage costs two real d x d matrix-vector products and one vector field.

The method is Hochbruck and Ostermann's explicit exponential Runge-Kutta method of stiff order
4 (five stages, c = 0, 1/2, 1/2, 1, 1/2; M. Hochbruck, A. Ostermann, "Explicit exponential
Runge-Kutta methods for semilinear parabolic problems", SIAM J. Numer. Anal. 43(3), 2005, and
"Exponential integrators", Acta Numerica 19, 2010). Its error estimate is the distance to the
exponential trapezoid rule, h (4 phi_3 - 2 phi_2)(hB) (g1 + g4 - 2 g5): a second difference of
g over the step (at both ends and the middle) that sees an unresolved oscillation of g, where
embedded solutions built from the midpoint stages alone do not. Dense output is the method's
stiff-order-3 continuous extension (exact for the free oscillators between steps).

L is held constant (``stop_gradient``): the discrete solution is a convergent approximation for
every fixed L, so parameter derivatives through f alone are those of a convergent method, and
the eigen-decomposition (whose derivative is singular at the degenerate eigenvalues of two
identical booms) is never differentiated.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import ClassVar

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp

_TAYLOR_TERMS = 16  # of phi_3 on |z| < 1: truncation error < 1 / 19!


def _factorial(k: int) -> float:
    out = 1.0
    for i in range(2, k + 1):
        out *= i
    return out


def phis(z, kmax: int = 3) -> list:
    """[exp(z), phi_1(z), ..., phi_kmax(z)] elementwise for complex z, phi_k(z) = sum_m
    z^m / (m + k)!. For |z| >= 1 the forward recurrence phi_k = (phi_{k-1} - 1/(k-1)!) / z; for
    |z| < 1 the Taylor series of phi_kmax and the backward recurrence phi_{k-1} = z phi_k +
    1/(k-1)!, which has no cancellation."""
    small = jnp.abs(z) < 1.0
    zs = jnp.where(small, 1.0, z)
    value = jnp.exp(z)
    large = [value]
    for k in range(1, kmax + 1):
        value = (value - 1.0 / _factorial(k - 1)) / zs
        large.append(value)
    zt = jnp.where(small, z, 0.0)
    s = jnp.ones_like(zt) / _factorial(_TAYLOR_TERMS + kmax)
    for m in range(_TAYLOR_TERMS - 1, -1, -1):
        s = s * zt + 1.0 / _factorial(m + kmax)
    series = [s]
    for k in range(kmax, 0, -1):
        s = zt * s + 1.0 / _factorial(k - 1)
        series.append(s)
    series = series[::-1]
    return [jnp.where(small, a, b) for a, b in zip(series, large)]


def _matvec(m, x, fused: bool):
    """m @ x; `fused`: as a product and a sum, which XLA fuses into one loop. Under vmap with a
    matrix per sample (a dispersed satellite) a batch of small dots costs microseconds per
    sample each on a CPU, the fused form a fraction of that; with one matrix for the whole
    batch the dot (then a matrix-matrix product) is faster."""
    return jnp.sum(m * x[..., None, :], axis=-1) if fused else m @ x


class LinearPart(eqx.Module):
    """L = P B P^-1 in real block form, about the reference state `y_ref`.

    `lam` (d,) the complex eigenvalues (pairs adjacent, positive imaginary part first), `up`,
    `down` (d,) 1.0 where an entry is the first or the second member of a pair, `p`, `p_inv`
    (d, d) real, `mat` L itself; `fused` (static): products with `p`, `p_inv` as fused loops
    (``_matvec``: for a linear part per sample under vmap).
    """

    lam: jax.Array
    up: jax.Array
    down: jax.Array
    p: jax.Array
    p_inv: jax.Array
    mat: jax.Array
    y_ref: jax.Array
    fused: bool = eqx.field(static=True, default=False)

    @classmethod
    def from_matrix(cls, mat, y_ref, fused: bool = False) -> LinearPart:
        mat = jax.lax.stop_gradient(jnp.asarray(mat, float))
        y_ref = jax.lax.stop_gradient(jnp.asarray(y_ref, float))
        lam, v = jnp.linalg.eig(mat)
        im = lam.imag
        up = (im > 0).astype(mat.dtype)
        down = (im < 0).astype(mat.dtype)
        # Columns (Re v, Im v) of each pair's first eigenvector (one scale for both columns).
        p = jnp.where(im[None, :] < 0, -v.imag, v.real)
        return cls(lam, up, down, p, jnp.linalg.inv(p), mat, y_ref, fused)

    def partner(self, x):
        """x at each entry's pair partner (0 for real eigenvalues), by shifts, not gathers."""
        nxt = jnp.concatenate([x[1:], x[:1]])
        prv = jnp.concatenate([x[-1:], x[:-1]])
        return self.up * nxt + self.down * prv

    def apply(self, f, x):
        """F(B) x for a real-analytic F given by its values f (d,) at the eigenvalues."""
        return f.real * x + f.imag * self.partner(x)

    def to_modal(self, y):
        return _matvec(self.p_inv, y - self.y_ref, self.fused)

    def from_modal(self, x):
        return self.y_ref + _matvec(self.p, x, self.fused)

    def remainder(self, terms, t, y, args):
        """g(t, y) = f(t, y) - L (y - y_ref) in modal coordinates."""
        return _matvec(
            self.p_inv,
            terms.vf(t, y, args) - _matvec(self.mat, y - self.y_ref, self.fused),
            self.fused,
        )


def linear_part(vector_field, t, y_ref, args, fused: bool = False) -> LinearPart:
    """The ``LinearPart`` of df/dy at (t, y_ref) (held constant: no derivatives through it)."""
    mat = jax.lax.stop_gradient(jax.jacfwd(lambda y: vector_field(t, y, args))(y_ref))
    return LinearPart.from_matrix(mat, y_ref, fused)


def _output_weights(p1, p2, p3):
    """The weights (b1, b4, b5) of the stages g1, g4, g5 in the solution:
    b1 = P1 - 3 P2 + 4 P3, b4 = -P2 + 4 P3, b5 = 4 P2 - 8 P3."""
    return p1 - 3 * p2 + 4 * p3, -p2 + 4 * p3, 4 * p2 - 8 * p3


def _weights(z, theta=1.0):
    """exp(theta z) and the output weights at t0 + theta h, with Pk = theta^k phi_k(theta z)."""
    e, p1, p2, p3 = phis(theta * z)
    return e, *_output_weights(theta * p1, theta**2 * p2, theta**3 * p3)


class ExpRK4Interpolation(diffrax.AbstractLocalInterpolation):
    """The stiff-order-3 continuous extension of ``ExpRK4`` on one step."""

    t0: float
    t1: float
    y0: jax.Array
    x0: jax.Array
    g1: jax.Array
    g4: jax.Array
    g5: jax.Array
    lin: LinearPart

    def evaluate(self, t0, t1=None, left=True):
        del left
        if t1 is not None:
            return self.evaluate(t1) - self.evaluate(t0)
        h = self.t1 - self.t0
        theta = (t0 - self.t0) / jnp.where(h == 0, 1.0, h)
        e, b1, b4, b5 = _weights(h * self.lin.lam, theta)
        a = self.lin.apply
        x = a(e, self.x0) + h * (a(b1, self.g1) + a(b4, self.g4) + a(b5, self.g5))
        # At the step's start, the state itself (not its round trip through the modal basis).
        return jnp.where(theta == 0, self.y0, self.lin.from_modal(x))


class ExpRK4(diffrax.AbstractAdaptiveSolver):
    """Exponential Runge-Kutta method of stiff order 4 with the constant linear part `lin`
    (module docstring); adaptive (``diffrax.PIDController``) or fixed step
    (``diffrax.ConstantStepSize``).

    Its state is (x, r): the modal coordinates x = P^-1 (y - y_ref) at the start of the step,
    and r, the largest local error estimate of the steps taken so far as a ratio to the
    tolerance `rtol`, `atol` (the RMS norm of err / (atol + rtol max(|y0|, |y1|)), the norm of
    diffrax's PID controller: r <= 1 for every step the controller accepts). With fixed steps
    r says how far the run was from the accuracy an adaptive run at the same tolerance keeps.
    """

    lin: LinearPart
    rtol: float = 1e-7
    atol: float = 1e-9
    term_structure: ClassVar = diffrax.AbstractTerm
    interpolation_cls: ClassVar[Callable[..., ExpRK4Interpolation]] = ExpRK4Interpolation

    def order(self, terms):
        return 4

    def error_order(self, terms):
        return 3  # the local error of the exponential trapezoid rule compared with

    def init(self, terms, t0, t1, y0, args):
        return self.lin.to_modal(y0), jnp.zeros((), y0.dtype)

    def step(self, terms, t0, t1, y0, args, solver_state, made_jump):
        lin, a = self.lin, self.lin.apply
        h = t1 - t0
        z = h * lin.lam
        e1, p1, p2, p3 = phis(z)
        eh, q1, q2, q3 = phis(0.5 * z)
        x0, ratio = solver_state
        if not (isinstance(made_jump, bool) and not made_jump):
            x0 = jnp.where(made_jump, lin.to_modal(y0), x0)
        g = lin.remainder
        g1 = g(terms, t0, y0, args)
        half = a(eh, x0)
        x2 = half + h * a(0.5 * q1, g1)
        g2 = g(terms, t0 + 0.5 * h, lin.from_modal(x2), args)
        x3 = half + h * (a(0.5 * q1 - q2, g1) + a(q2, g2))
        g3 = g(terms, t0 + 0.5 * h, lin.from_modal(x3), args)
        full = a(e1, x0)
        x4 = full + h * (a(p1 - 2 * p2, g1) + a(p2, g2 + g3))
        g4 = g(terms, t1, lin.from_modal(x4), args)
        a52 = 0.5 * q2 - p3 + 0.25 * p2 - 0.5 * q3
        a54 = 0.25 * q2 - a52
        a51 = 0.5 * q1 - 2 * a52 - a54
        x5 = half + h * (a(a51, g1) + a(a52, g2 + g3) + a(a54, g4))
        g5 = g(terms, t0 + 0.5 * h, lin.from_modal(x5), args)
        b1, b4, b5 = _output_weights(p1, p2, p3)
        x1 = full + h * (a(b1, g1) + a(b4, g4) + a(b5, g5))
        y1 = lin.from_modal(x1)
        err = _matvec(lin.p, h * a(4 * p3 - 2 * p2, g1 + g4 - 2.0 * g5), lin.fused)
        scale = self.atol + self.rtol * jnp.maximum(jnp.abs(y0), jnp.abs(y1))
        ratio = jnp.maximum(ratio, jnp.sqrt(jnp.mean((err / scale) ** 2)))
        dense_info = dict(y0=y0, x0=x0, g1=g1, g4=g4, g5=g5, lin=lin)
        return y1, err, dense_info, (x1, ratio), diffrax.RESULTS.successful

    def func(self, terms, t0, y0, args):
        return terms.vf(t0, y0, args)
