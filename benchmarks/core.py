"""Core benchmark: force evaluation, compile time, wall time per orbit, and a scipy baseline.

Run from the repository root: ``python -m benchmarks [--quick]``. Writes
``benchmarks/results/core.json``. Figures are medians of repeated runs; compile time is reported
apart from run time. The satellite is the built-in default (``flexsat config --default``).

- ``force_eval_us``: one evaluation of the vector field inside a compiled loop (what the
  integrator pays per stage), for one state.
- ``force_eval_dispatch_us``: one call of the jitted vector field from Python (dispatch included).
- ``force_eval_vmap1024_us``: one vmapped evaluation over 1024 states (whole batch).
- ``compile_s``: first ``flexsat.solve`` call of a fresh process minus a warm call.
- ``orbit_wall_s``: warm wall time per simulated orbit at rtol 1e-8, atol 1e-10 (Dopri8).
- ``scipy_orbit_wall_s``: the same trajectory by ``scipy.integrate.solve_ivp`` (DOP853, same
  tolerances) calling the jitted right-hand side, as a user without diffrax would.
"""

from __future__ import annotations

import argparse
import time

import diffrax
import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp
import numpy as np

import flexsat as fs
from flexsat.config import load_config

from ._common import machine, median_time, write


def _loop_eval_us(vf, y0, params, k=20000, repeats=5):
    @jax.jit
    def loop(y, p):
        def body(_, y):
            return y + 1e-12 * vf(0.0, y, p)

        return jax.lax.fori_loop(0, k, body, y)

    loop(y0, params).block_until_ready()
    med, _ = median_time(lambda: loop(y0, params).block_until_ready(), repeats)
    return med / k * 1e6


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats (finishes in ~2 minutes)")
    args = ap.parse_args(argv)
    repeats = 3 if args.quick else 7

    cfg = load_config(None)
    sat, orbit, ic = cfg.satellite, cfg.orbit, cfg.initial
    period = float(orbit.period)
    rtol, atol = 1e-8, 1e-10
    ts = np.linspace(0.0, period, 101)

    # Compile time of the first solve (fresh process) and warm time per orbit.
    t0 = time.perf_counter()
    ys, result, steps = fs.solve(sat, orbit, ic, ts, rtol=rtol, atol=atol, solver="dopri8")
    ys.block_until_ready()
    first = time.perf_counter() - t0
    if result != diffrax.RESULTS.successful:
        raise RuntimeError(f"the benchmark trajectory failed: {result}")
    orbit_wall, orbit_all = median_time(
        lambda: fs.solve(sat, orbit, ic, ts, rtol=rtol, atol=atol, solver="dopri8")[
            0
        ].block_until_ready(),
        repeats,
    )
    compile_s = first - orbit_wall
    steps = int(steps)
    print(f"solve: first call {first:.2f} s, warm {orbit_wall:.4f} s/orbit, {steps} steps")

    # Force evaluation.
    coeffs = fs.coefficients(sat)
    params = fs.Params(coeffs, orbit, fs.NoTorque())
    y0 = fs.initial_state(sat, orbit, ic)
    eval_us = _loop_eval_us(fs.vector_field, y0, params)
    vf_jit = jax.jit(fs.vector_field)
    vf_jit(0.0, y0, params).block_until_ready()
    n_calls = 2000
    disp, _ = median_time(
        lambda: [vf_jit(0.0, y0, params) for _ in range(n_calls)][-1].block_until_ready(), repeats
    )
    batch = y0 + 1e-3 * jax.random.normal(jax.random.PRNGKey(0), (1024, y0.shape[0]))
    vf_vmap = jax.jit(jax.vmap(fs.vector_field, in_axes=(None, 0, None)))
    vf_vmap(0.0, batch, params).block_until_ready()
    vmap_s, _ = median_time(
        lambda: [vf_vmap(0.0, batch, params) for _ in range(20)][-1].block_until_ready(), repeats
    )
    print(
        f"force eval: {eval_us:.2f} us in-loop, {disp / n_calls * 1e6:.1f} us per Python call, "
        f"{vmap_s / 20 * 1e6:.0f} us per vmapped batch of 1024"
    )

    # scipy solve_ivp on the jitted right-hand side (parameters closed over: the fastest call).
    from scipy.integrate import solve_ivp

    rhs = jax.jit(lambda t, y: fs.vector_field(t, y, params))
    rhs(0.0, y0).block_until_ready()

    def scipy_run():
        return solve_ivp(
            lambda t, y: np.asarray(rhs(t, y)),
            (0.0, period),
            np.asarray(y0),
            method="DOP853",
            rtol=rtol,
            atol=atol,
            t_eval=ts,
        )

    sc = scipy_run()
    scipy_wall, _ = median_time(scipy_run, max(1, repeats // 2))
    pitch_diff = None
    if sc.success:
        from flexsat._physics._attitude import angles_from_dcm, dcm_from_quat

        p_sc = np.array(
            [float(angles_from_dcm(dcm_from_quat(jnp.asarray(y[:4])))[0]) for y in sc.y.T]
        )
        p_fx = np.array([float(angles_from_dcm(dcm_from_quat(y[:4]))[0]) for y in ys])
        pitch_diff = float(np.max(np.abs(p_sc - p_fx)))
    print(
        f"scipy DOP853: {scipy_wall:.3f} s/orbit ({sc.nfev} evaluations), "
        f"max pitch difference {pitch_diff}"
    )

    data = {
        "benchmark": "core",
        "satellite": "built-in default (flexsat config --default)",
        "n_modes": sat.n_modes,
        "rtol": rtol,
        "atol": atol,
        "solver": "dopri8",
        "force_eval_us": eval_us,
        "force_eval_dispatch_us": disp / n_calls * 1e6,
        "force_eval_vmap1024_us": vmap_s / 20 * 1e6,
        "force_eval_vmap1024_per_state_us": vmap_s / 20 * 1e6 / 1024,
        "compile_s": compile_s,
        "first_solve_s": first,
        "orbit_wall_s": orbit_wall,
        "orbit_wall_all_s": orbit_all,
        "steps_per_orbit": steps,
        "scipy_orbit_wall_s": scipy_wall,
        "scipy_nfev": int(sc.nfev),
        "scipy_pitch_max_abs_diff_rad": pitch_diff,
        "speedup_vs_scipy": scipy_wall / orbit_wall,
        "quick": bool(args.quick),
        "repeats": repeats,
        "machine": machine(),
    }
    path = write("core", data)
    print(f"speedup vs scipy: {data['speedup_vs_scipy']:.1f}x; compile {compile_s:.1f} s -> {path}")
    return 0
