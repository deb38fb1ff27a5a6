"""Gradient benchmark: cost of one trajectory-loss gradient over the forward solve, and memory.

Run from the repository root: ``python -m benchmarks gradients [--quick] [--orbits K]`` (or
``python -m benchmarks.gradients``). Writes ``benchmarks/results/gradients.json``.

The loss is a fit-style misfit, the mean square of pitch, yaw and roll at 2001 saves over a
20-orbit run of the built-in default satellite (n = 2, damping on), differentiated with respect
to EJ, the tip mass and the log decrement through the whole diffrax solve, with the default
solver settings (the exponential integrator at rtol 1e-8, atol 1e-9) and with Dopri8 at rtol
1e-8, atol 1e-10 in the same run. Figures per solver (medians of warm runs, compile time
apart):

- ``forward_s``: one ``flexsat.solve``;
- ``gradient_s`` / ``ratio``: one ``jax.value_and_grad`` of the loss, per adjoint:
  ``RecursiveCheckpointAdjoint`` with diffrax's default checkpoint count (derived from
  ``max_steps``) and with one checkpoint per step (``checkpoints = steps``: no recomputation);
- ``peak_rss_mb``: the process's peak resident memory after each stage (CPU; the gradient's
  working memory is the increase over the forward stage), and the device's peak bytes where the
  backend reports them.
"""

from __future__ import annotations

import argparse
import resource
import time

import diffrax
import jax

jax.config.update("jax_enable_x64", True)

import equinox as eqx
import jax.numpy as jnp
import numpy as np

import flexsat as fs
from flexsat.config import load_config

from ._common import machine, median_time, write


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _device_peak():
    try:
        stats = jax.devices()[0].memory_stats()
    except Exception:  # noqa: BLE001 - not every backend reports
        return None
    return None if not stats else stats.get("peak_bytes_in_use")


SOLVERS = {
    "exprk4": fs.SolverSettings(),  # the default: exponential integrator, rtol 1e-8, atol 1e-9
    "dopri8": fs.SolverSettings(rtol=1e-8, atol=1e-10, solver="dopri8"),
}


def _measure(settings, sat, orbit, ic, ts, x0, repeats) -> dict:
    def model(x):
        return eqx.tree_at(
            lambda s: (s.booms.bending_stiffness, s.booms.tip_mass, s.booms.log_decrement),
            sat,
            (x[0], x[1], x[2]),
        )

    def loss(x, adjoint):
        s = model(x)
        ys, _, _ = fs.solve(s, orbit, ic, ts, settings=settings, adjoint=adjoint)
        ang = fs.observables(fs.coefficients(s), ys)
        return jnp.mean(ang["pitch"] ** 2 + ang["yaw"] ** 2 + ang["roll"] ** 2)

    t0 = time.perf_counter()
    ys, result, steps = fs.solve(sat, orbit, ic, ts, settings=settings)
    ys.block_until_ready()
    fwd_first = time.perf_counter() - t0
    if result != diffrax.RESULTS.successful:
        raise RuntimeError(f"the benchmark trajectory failed: {result}")
    steps = int(steps)
    fwd, _ = median_time(
        lambda: fs.solve(sat, orbit, ic, ts, settings=settings)[0].block_until_ready(), repeats
    )
    rss_fwd = _rss_mb()
    label = f"{settings.solver} rtol {settings.rtol:g}"
    print(f"{label} forward: {fwd:.3f} s warm ({fwd_first:.1f} s first), {steps} steps")
    adjoints = {
        "checkpoint_default": diffrax.RecursiveCheckpointAdjoint(),
        "checkpoint_per_step": diffrax.RecursiveCheckpointAdjoint(checkpoints=steps + 100),
    }
    out = {}
    gradient = None
    for name, adj in adjoints.items():
        vg = eqx.filter_jit(jax.value_and_grad(lambda x, adj=adj: loss(x, adj)))
        t0 = time.perf_counter()
        _val, g = vg(x0)
        g.block_until_ready()
        first = time.perf_counter() - t0
        med, _ = median_time(lambda vg=vg: vg(x0)[1].block_until_ready(), repeats)
        rss = _rss_mb()
        gradient = [float(v) for v in np.asarray(g)]
        out[name] = {
            "gradient_s": med,
            "first_call_s": first,
            "ratio": med / fwd,
            "peak_rss_mb": rss,
            "gradient": gradient,
        }
        print(
            f"{label} {name}: gradient {med:.3f} s warm ({first:.1f} s first), "
            f"ratio {med / fwd:.2f}, peak RSS {rss:.0f} MB"
        )
    return {
        **settings.as_dict(),
        "steps": steps,
        "forward_s": fwd,
        "forward_first_call_s": fwd_first,
        "rss_after_forward_mb": rss_fwd,
        "adjoints": out,
        "gradient": gradient,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m benchmarks gradients", description=__doc__.splitlines()[0]
    )
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    ap.add_argument("--orbits", type=float, default=20.0, help="run length (orbits)")
    args = ap.parse_args(argv)
    repeats = 2 if args.quick else 5

    cfg = load_config(None)
    sat, orbit, ic = cfg.satellite, cfg.orbit, cfg.initial
    ts = jnp.linspace(0.0, args.orbits * float(orbit.period), 2001)
    x0 = jnp.array([5.0, 5.0, 0.03])
    rss0 = _rss_mb()
    solvers = {
        name: _measure(settings, sat, orbit, ic, ts, x0, repeats)
        for name, settings in SOLVERS.items()
    }
    default = solvers["exprk4"]
    data = {
        "benchmark": "gradients",
        "satellite": "built-in default (flexsat config --default), n = 2, log decrement 0.03",
        "orbits": args.orbits,
        "saves": int(ts.shape[0]),
        "parameters": ["bending_stiffness", "tip_mass", "log_decrement"],
        "rss_start_mb": rss0,
        "solvers": solvers,
        # The default solver's gradient against the explicit reference's (both converged
        # approximations of the same derivative).
        "gradient_difference_rel": float(
            np.max(np.abs(np.subtract(default["gradient"], solvers["dopri8"]["gradient"])))
            / np.max(np.abs(solvers["dopri8"]["gradient"]))
        ),
        "device_peak_bytes": _device_peak(),
        "quick": bool(args.quick),
        "repeats": repeats,
        "machine": machine(),
    }
    path = write("gradients", data)
    print(f"-> {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
