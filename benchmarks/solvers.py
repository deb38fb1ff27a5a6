"""Integrators side by side: steps, wall time per orbit, accuracy, batched and Monte Carlo
throughput.

Run from the repository root: ``python -m benchmarks solvers [--quick] [--no-workers]``. Writes
``benchmarks/results/solvers.json``. For the built-in default satellite and a stiff dumbbell
(EJ = 60 N m^2 booms on a 100 kg hub, J = [20, 25, 15] kg m^2, L = 15 m, 1.5 kg booms, 4 kg
tips), n = 1..4 modes per plane, one orbit from the default initial attitude, the default
settings (the exponential integrator at rtol 1e-8 / atol 1e-9) and Dopri8 at rtol 1e-8 / atol
1e-10 (the explicit reference, the previous default), all in one run:

- ``steps``: accepted plus rejected steps of one orbit;
- ``orbit_wall_ms``: warm wall time of one orbit (median), compilation apart (``compile_s``);
- ``angle_error_rad``: largest pitch, yaw or roll error over 201 saves against Dopri8 at
  rtol 1e-11 / atol 1e-14; ``tip_error_rel``: largest tip-deflection error over the run
  relative to the largest tip deflection;
- ``batch32_samples_per_s``: one orbit of 32 samples (initial angles differ, the satellite is
  shared) in one vmapped program (``flexsat._studies._montecarlo_kernel.solve_batch``), warm, adaptive
  steps;
- ``mc_samples_per_s`` / ``mc2_samples_per_s``: ``flexsat.monte_carlo`` end to end (chunks of
  32, store writes included) of a one-orbit study of the satellite with its tip mass (5%),
  log decrement, initial angles (0.02 rad) and rates dispersed, in this process and on a local
  pool of two worker processes, warm (a first identical run compiles and chooses the step
  plan); ``mc_fixed_steps``: the study's fixed step count (0: adaptive), ``mc_redone``: samples
  integrated again adaptively, ``mc_plan_s``: the cost of choosing the plan (a warm call).
"""

from __future__ import annotations

import argparse
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import flexsat as fs  # noqa: E402
from flexsat._studies._montecarlo_kernel import solve_batch, stack  # noqa: E402

from ._common import machine, median_time, write  # noqa: E402

SATELLITES = {
    "default": {},
    "stiff_ej60": {
        "hub": fs.Hub(100.0, [20.0, 25.0, 15.0]),
        "booms": dict(length=15.0, mass=1.5, tip_mass=4.0, bending_stiffness=60.0),
    },
}
# (solver, rtol, atol)
SOLVERS = (
    ("exprk4", 1e-8, 1e-9),  # the default settings
    ("dopri8", 1e-8, 1e-10),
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


def _study_toml(sat, orbit, solver, rtol, atol, samples, seed=0) -> str:
    from flexsat.config import config_from_models

    text = config_from_models(
        sat, orbit, None, orbits=1.0, saves=201, rtol=rtol, atol=atol, solver=solver
    ).to_toml()
    tip = float(sat.booms.tip_mass)
    return (
        text
        + f"""
[montecarlo]
samples = {samples}
seed = {seed}
chunk_size = 32
series_saves = 51

[montecarlo.dispersions]
"booms.tip_mass" = {{ distribution = "truncated_normal", mean = {tip}, std = {0.05 * tip}, low = 0.0 }}
"booms.log_decrement" = {{ distribution = "lognormal", median = 0.03, sigma = 0.3 }}
"attitude.angles" = {{ distribution = "normal", mean = [0.1, 0.02, 0.05], std = 0.02 }}
"attitude.rates" = {{ distribution = "normal", mean = 0.0, std = 2e-5 }}
"""
    )


def monte_carlo_rates(sat, orbit, solver, rtol, atol, workers: bool) -> dict:
    import tempfile
    from pathlib import Path

    from flexsat._interface import _montecarlo

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        probe = _study_toml(sat, orbit, solver, rtol, atol, 64)
        t0 = time.perf_counter()
        fs.monte_carlo(probe, tmp / "first.zarr")
        first = time.perf_counter() - t0
        t0 = time.perf_counter()
        fs.monte_carlo(probe, tmp / "warm.zarr")
        rate = 64 / (time.perf_counter() - t0)
        samples = int(min(2048, max(64, 32 * round(rate * 8 / 32))))
        text = _study_toml(sat, orbit, solver, rtol, atol, samples)
        fs.monte_carlo(text, tmp / "compile.zarr")  # the plan of this study, cached
        _montecarlo.step_plan.cache_clear()
        t0 = time.perf_counter()
        plan = _montecarlo.step_plan(text)
        out["mc_plan_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        ds = fs.monte_carlo(text, tmp / "run.zarr")
        wall = time.perf_counter() - t0
        steps = ds["num_steps"].values
        out.update(
            mc_samples=samples,
            mc_samples_per_s=samples / wall,
            mc_first_run_s=first,
            mc_failed=int((ds["result"].values != 0).sum()),
            mc_fixed_steps=plan.fixed_steps,
            mc_redone=int((steps != plan.fixed_steps).sum()) if plan.fixed_steps else 0,
            mc_median_steps=float(np.median(steps)),
            mc_plan=plan.as_attrs(),
        )
        if workers:
            from distributed import Client, LocalCluster

            with (
                LocalCluster(n_workers=2, threads_per_worker=1, processes=True) as cluster,
                Client(cluster) as client,
            ):
                big = _study_toml(sat, orbit, solver, rtol, atol, 2 * samples)
                # Warm both workers: each compiles the chunk programs, and the step plan is
                # chosen (and its programs compiled) by whichever worker takes it.
                fs.monte_carlo(big, tmp / "pool_warm.zarr", client=client)
                fs.monte_carlo(big, tmp / "pool_warm2.zarr", client=client)
                t0 = time.perf_counter()
                fs.monte_carlo(big, tmp / "pool.zarr", client=client)
                out["mc2_samples_per_s"] = 2 * samples / (time.perf_counter() - t0)
    return out


def measure(
    name: str, n: int, solver: str, rtol: float, atol: float, repeats: int, workers: bool = True
) -> dict:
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
    row.update(monte_carlo_rates(sat, orbit, solver, rtol, atol, workers))
    print(
        f"{name:<11} n={n} {solver:<9} {rtol:.0e} {row['steps']:>7} steps {row['orbit_wall_ms']:8.1f} ms"
        f"  angle err {angle_err:.1e} rad  tip err {tip_err:.1e}"
        f"  batch32 {row['batch32_samples_per_s']:7.1f}/s  MC {row['mc_samples_per_s']:7.1f}/s"
        f"  MC 2 workers {row.get('mc2_samples_per_s', float('nan')):7.1f}/s"
        f" (fixed steps {row['mc_fixed_steps']}, redone {row['mc_redone']})",
        flush=True,
    )
    return row


def speedups(rows) -> list[dict]:
    """The default settings over Dopri8, per satellite and n, for each throughput figure."""
    out = []
    for r in rows:
        if r["solver"] != "exprk4":
            continue
        base = next(
            b
            for b in rows
            if b["solver"] == "dopri8"
            and b["satellite"] == r["satellite"]
            and b["n_modes"] == r["n_modes"]
        )
        entry = {"satellite": r["satellite"], "n_modes": r["n_modes"]}
        entry["orbit"] = base["orbit_wall_ms"] / r["orbit_wall_ms"]
        for key in ("batch32_samples_per_s", "mc_samples_per_s", "mc2_samples_per_s"):
            if key in r and key in base:
                entry[key.replace("_samples_per_s", "")] = r[key] / base[key]
        out.append(entry)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks solvers", description=__doc__)
    ap.add_argument("--quick", action="store_true", help="n = 2 and 4 only, fewer repeats")
    ap.add_argument("--no-workers", action="store_true", help="skip the two-worker pool runs")
    args = ap.parse_args(argv)
    repeats = 3 if args.quick else 5
    modes = (2, 4) if args.quick else (1, 2, 3, 4)
    rows = [
        measure(name, n, solver, rtol, atol, repeats, not args.no_workers)
        for name in SATELLITES
        for n in modes
        for solver, rtol, atol in SOLVERS
    ]
    path = write(
        "solvers",
        {"machine": machine(), "quick": args.quick, "rows": rows, "speedups": speedups(rows)},
    )
    print(f"wrote {path}")
    return 0
