"""Integrators side by side: steps, wall time per orbit, accuracy and batched throughput.

Run from the repository root: ``python -m benchmarks solvers [--quick]``. Writes
``benchmarks/results/solvers.json``. For the built-in default satellite and a stiff dumbbell
(EJ = 60 N m^2 booms on a 100 kg hub, J = [20, 25, 15] kg m^2, L = 15 m, 1.5 kg booms, 4 kg
tips), n = 1..4 modes per plane, one orbit from the default initial attitude, and Dopri8,
Kvaerno5 and the exponential integrator at rtol 1e-6 / atol 1e-9 (the Monte Carlo benchmark's
tolerance), the exponential integrator also at rtol 1e-7 (its recommended tolerance):

- ``steps``: accepted plus rejected steps of one orbit;
- ``orbit_wall_ms``: warm wall time of one orbit (median), compilation apart (``compile_s``);
- ``angle_error_rad``: largest pitch, yaw or roll error over 201 saves against Dopri8 at
  rtol 1e-11 / atol 1e-14; ``tip_error_rel``: largest tip-deflection error over the run
  relative to the largest tip deflection;
- ``batch32_samples_per_s``: one orbit of 32 samples (initial angles differ, the satellite is
  shared) in one vmapped program (``flexsat._studies._montecarlo.solve_batch``), warm.
"""

from __future__ import annotations

import argparse
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import flexsat as fs  # noqa: E402
from flexsat._studies._montecarlo import solve_batch, stack  # noqa: E402

from ._common import machine, median_time, write  # noqa: E402

SATELLITES = {
    "default": {},
    "stiff_ej60": {
        "hub": fs.Hub(100.0, [20.0, 25.0, 15.0]),
        "booms": dict(length=15.0, mass=1.5, tip_mass=4.0, bending_stiffness=60.0),
    },
}
# (solver, rtol, atol): each at the Monte Carlo benchmark's tolerance; the exponential
# integrator also at its recommended one.
SOLVERS = (
    ("dopri8", 1e-6, 1e-9),
    ("kvaerno5", 1e-6, 1e-9),
    ("exprk4", 1e-6, 1e-9),
    ("exprk4", 1e-7, 1e-9),
)
REFERENCE = fs.SolverSettings(rtol=1e-11, atol=1e-14, max_steps=5_000_000)
BATCH = 32


def _satellite(name: str, n: int) -> fs.Satellite:
    from flexsat.config import load_config

    base = load_config(None).satellite
    spec = SATELLITES[name]
    hub = spec.get("hub", base.hub)
    b = base.booms
    kw = dict(
        length=b.length,
        mass=b.mass,
        tip_mass=b.tip_mass,
        bending_stiffness=b.bending_stiffness,
        root_offset=b.root_offset,
        log_decrement=b.log_decrement,
    )
    kw.update(spec.get("booms", {}))
    return fs.Satellite(hub, fs.Booms(**kw, n_modes=n))


def _observables(sat, ys, orientation="along_track"):
    obs = fs.observables(fs.coefficients(sat), ys, orientation)
    angles = np.stack([np.asarray(obs[k]) for k in ("pitch", "yaw", "roll")], axis=1)
    return angles, np.asarray(obs["tip_deflection"])


def measure(name: str, n: int, solver: str, rtol: float, atol: float, repeats: int) -> dict:
    from flexsat.config import load_config

    cfg = load_config(None)
    sat, orbit, ic = _satellite(name, n), cfg.orbit, cfg.initial
    ts = jnp.linspace(0.0, float(orbit.period), 201)
    settings = fs.SolverSettings(rtol=rtol, atol=atol, solver=solver, max_steps=2_000_000)
    ref_ys, _, _ = fs.solve(sat, orbit, ic, ts, settings=REFERENCE)
    ref_angles, ref_tips = _observables(sat, ref_ys)

    t0 = time.perf_counter()
    ys, result, steps = fs.solve(sat, orbit, ic, ts, settings=settings)
    ys.block_until_ready()
    first = time.perf_counter() - t0
    wall, _ = median_time(
        lambda: fs.solve(sat, orbit, ic, ts, settings=settings)[0].block_until_ready(), repeats
    )
    angles, tips = _observables(sat, ys)
    d = angles - ref_angles
    angle_err = float(np.max(np.abs(np.arctan2(np.sin(d), np.cos(d)))))
    tip_err = float(np.max(np.abs(tips - ref_tips)) / np.max(np.abs(ref_tips)))

    rng = np.random.default_rng(0)
    ics = [
        fs.InitialConditions(angles=np.asarray(ic.angles) + rng.normal(0.0, 0.02, 3))
        for _ in range(BATCH)
    ]
    ics = stack(ics)

    def batch():
        return solve_batch(sat, orbit, ics, ts, settings, (True, True))[0].block_until_ready()

    t0 = time.perf_counter()
    batch()
    batch_first = time.perf_counter() - t0
    batch_wall, _ = median_time(batch, max(1, repeats // 2))
    row = {
        "satellite": name,
        "n_modes": n,
        "solver": solver,
        "rtol": rtol,
        "atol": atol,
        "result": str(result),
        "steps": int(steps),
        "orbit_wall_ms": wall * 1e3,
        "compile_s": first - wall,
        "angle_error_rad": angle_err,
        "tip_error_rel": tip_err,
        "batch32_samples_per_s": BATCH / batch_wall,
        "batch32_compile_s": batch_first - batch_wall,
    }
    print(
        f"{name:<11} n={n} {solver:<9} {rtol:.0e} {row['steps']:>7} steps {row['orbit_wall_ms']:8.1f} ms"
        f"  angle err {angle_err:.1e} rad  tip err {tip_err:.1e}"
        f"  batch32 {row['batch32_samples_per_s']:7.1f} samples/s",
        flush=True,
    )
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks solvers", description=__doc__)
    ap.add_argument("--quick", action="store_true", help="n = 2 and 4 only, fewer repeats")
    args = ap.parse_args(argv)
    repeats = 3 if args.quick else 5
    modes = (2, 4) if args.quick else (1, 2, 3, 4)
    rows = [
        measure(name, n, solver, rtol, atol, repeats)
        for name in SATELLITES
        for n in modes
        for solver, rtol, atol in SOLVERS
    ]
    path = write("solvers", {"machine": machine(), "quick": args.quick, "rows": rows})
    print(f"wrote {path}")
    return 0
