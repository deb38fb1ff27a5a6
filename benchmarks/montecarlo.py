"""Monte Carlo benchmark: batched chunks vs a loop of single solves vs a loop of scipy solves.

Run from the repository root: ``python -m benchmarks.montecarlo [--quick]``. Writes
``benchmarks/results/montecarlo.json``. The study is the built-in default satellite (n = 2), one
orbit, Dopri8 at rtol 1e-6 and atol 1e-9, 201 saves for the summaries and a 51-point series,
with the tip mass, the decrement, the initial angles and rates dispersed. Rates are samples per
second of warm runs (compilation reported apart), medians of repeated runs.

- ``batched``: ``flexsat.monte_carlo`` in this process (one core's worth of work), chunks of 32,
  store writes included, over 1,000 samples (median of 3 runs).
- ``pool_2_workers``: the 10,000-sample run on a local pool of two worker processes (Dask
  ``LocalCluster``, both cores).
- ``loop``: a Python loop of single ``flexsat.solve`` calls (one compiled program, parameters
  changed per call), summaries not included (the strictest baseline); ``simulate_loop`` a loop of
  ``flexsat.simulate`` calls (the issue's baseline: what a user without ``monte_carlo`` writes).
- ``scipy``: a loop of ``scipy.integrate.solve_ivp`` (DOP853, same tolerances) on
  the jitted right-hand side.
- ``peak_rss_mb``: peak resident memory of a fresh process running N samples at chunk size 32,
  for two N ten times apart (flat: memory bounded by the chunk, not the sample count).
- ``chunk_scaling``, ``n_scaling``: batched samples/s against the chunk size and against n.
- ``deployment``: the same rows for a study of deployment errors only (initial angles, rates and
  boom deflections dispersed, the satellite fixed): a chunk then passes one satellite to all its
  samples, so the force evaluation's matrix products act on the whole chunk at once.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np

import flexsat as fs

from ._common import machine, median_time, write

RTOL, ATOL = 1e-6, 1e-9
CHUNK = 32  # flexsat's default chunk size


_DISPERSIONS = {
    # Uncertain boom properties and initial state: every sample has its own coefficient matrices.
    "parameters": """\
"booms.tip_mass" = { distribution = "truncated_normal", mean = 5.0, std = 0.25, low = 0.0 }
"booms.log_decrement" = { distribution = "lognormal", median = 0.03, sigma = 0.3 }
"attitude.angles" = { distribution = "normal", mean = [0.1, 0.02, 0.05], std = 0.02 }
"attitude.rates" = { distribution = "normal", mean = 0.0, std = 2e-5 }
""",
    # Deployment errors only (attitude, rates, boom deflections): one satellite for all samples.
    "deployment": """\
"attitude.angles" = { distribution = "normal", mean = [0.1, 0.02, 0.05], std = 0.02 }
"attitude.rates" = { distribution = "normal", mean = 0.0, std = 2e-5 }
"attitude.modal_q" = { distribution = "normal", mean = 0.0, std = 0.01 }
""",
}


def study_toml(
    samples: int, chunk: int, n_modes: int = 2, seed: int = 0, study: str = "parameters"
) -> str:
    return f"""\
[booms]
modes = {n_modes}

[simulation]
orbits = 1.0
saves = 201
rtol = {RTOL}
atol = {ATOL}
solver = "dopri8"

[montecarlo]
samples = {samples}
seed = {seed}
chunk_size = {chunk}
series_saves = 51

[montecarlo.dispersions]
{_DISPERSIONS[study]}"""


def batched_rate(
    samples: int, chunk: int, n_modes: int = 2, repeats: int = 1, study: str = "parameters"
) -> dict:
    """Warm samples/s of ``monte_carlo`` in this process (a first small run compiles)."""
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        warm = study_toml(chunk, chunk, n_modes, seed=99, study=study)
        fs.monte_carlo(warm, Path(tmp) / "warm.zarr")
        first = time.perf_counter() - t0
        walls = []
        for r in range(repeats):
            store = Path(tmp) / f"run{r}.zarr"
            t0 = time.perf_counter()
            ds = fs.monte_carlo(study_toml(samples, chunk, n_modes, seed=r, study=study), store)
            walls.append(time.perf_counter() - t0)
        failed = int((ds["result"].values != 0).sum())
    wall = statistics.median(walls)
    return {
        "study": study,
        "samples": samples,
        "chunk_size": chunk,
        "n_modes": n_modes,
        "samples_per_s": samples / wall,
        "wall_s": wall,
        "wall_all_s": walls,
        "first_chunk_s": first,
        "failed": failed,
    }


def pool_rate(samples: int, chunk: int, workers: int, study: str = "parameters") -> dict:
    """Warm samples/s of ``monte_carlo`` on a local pool of `workers` processes (Dask)."""
    from distributed import Client, LocalCluster

    with (
        tempfile.TemporaryDirectory() as tmp,
        LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
    ):
        t0 = time.perf_counter()
        warm = study_toml(chunk * workers, chunk, seed=99, study=study)
        fs.monte_carlo(warm, Path(tmp) / "warm.zarr", client=client)
        first = time.perf_counter() - t0
        t0 = time.perf_counter()
        text = study_toml(samples, chunk, study=study)
        fs.monte_carlo(text, Path(tmp) / "run.zarr", client=client)
        wall = time.perf_counter() - t0
    return {
        "study": study,
        "samples": samples,
        "chunk_size": chunk,
        "workers": workers,
        "samples_per_s": samples / wall,
        "wall_s": wall,
        "warm_up_s": first,
    }


def _models(samples: int, n_modes: int = 2, study: str = "parameters"):
    from flexsat._interface._montecarlo import dispersed_models, prepare

    run = prepare(study_toml(samples, CHUNK, n_modes, study=study))
    values = run.settings.draw(run.nominal, np.arange(samples))
    return run, [
        dispersed_models(run, {p: v[k] for p, v in values.items()}) for k in range(samples)
    ]


def _loop_of_calls(samples: int, repeats: int, call, study: str = "parameters") -> dict:
    """Warm samples/s of a Python loop of ``call(model, run)``, one call per sample (the first
    call, which compiles, is timed apart)."""
    run, models = _models(samples, study=study)
    t0 = time.perf_counter()
    call(models[0], run)
    compile_s = time.perf_counter() - t0

    def loop():
        for m in models:
            call(m, run)

    wall, walls = median_time(loop, repeats)
    return {
        "study": study,
        "samples": samples,
        "samples_per_s": samples / wall,
        "wall_all_s": walls,
        "first_call_s": compile_s,
    }


def loop_rate(samples: int, repeats: int) -> dict:
    """A Python loop of single ``flexsat.solve`` calls (summaries not included)."""

    def call(model, run):
        kw = {"rtol": RTOL, "atol": ATOL, "solver": run.config.solver}
        fs.solve(*model, run.ts, max_steps=run.config.max_steps, **kw)[0].block_until_ready()

    return _loop_of_calls(samples, repeats, call)


def scipy_rate(samples: int) -> dict:
    from scipy.integrate import solve_ivp

    run, models = _models(samples)
    ts = run.ts
    walls = []
    for sat, orbit, ic in models:
        params = fs.Params(fs.coefficients(sat), orbit, fs.NoTorque())
        y0 = np.asarray(fs.initial_state(sat, orbit, ic))
        rhs = jax.jit(fs.vector_field)
        rhs(0.0, y0, params).block_until_ready()  # compiled once (same shapes), warm
        t0 = time.perf_counter()
        sol = solve_ivp(
            lambda t, y, rhs=rhs, params=params: np.asarray(rhs(t, y, params)),
            (0.0, float(ts[-1])),
            y0,
            method="DOP853",
            rtol=RTOL,
            atol=ATOL,
            t_eval=ts,
        )
        walls.append(time.perf_counter() - t0)
        assert sol.success, sol.message
    wall = statistics.median(walls)
    return {"samples": samples, "samples_per_s": 1.0 / wall, "wall_per_sample_all_s": walls}


def peak_rss(samples: int, chunk: int) -> dict:
    """Peak RSS (MB) of a fresh process running `samples` at `chunk` (and its wall time)."""
    code = (
        "import jax, json, resource, sys, tempfile, time; "
        "jax.config.update('jax_enable_x64', True); "
        "import flexsat as fs; from benchmarks.montecarlo import study_toml; "
        "d = tempfile.mkdtemp(); t = time.perf_counter(); "
        f"fs.monte_carlo(study_toml({samples}, {chunk}), d + '/s.zarr'); "
        "print(json.dumps({'wall_s': time.perf_counter() - t, "
        "'peak_rss_mb': resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        cwd=Path(__file__).parent.parent,
    )
    return {"samples": samples, "chunk_size": chunk, **json.loads(out.stdout.splitlines()[-1])}


def simulate_loop_rate(samples: int, repeats: int, study: str = "parameters") -> dict:
    """A Python loop of ``flexsat.simulate`` calls (what a user without ``monte_carlo`` writes)."""

    def call(model, run):
        fs.simulate(
            *model,
            duration_s=float(run.ts[-1]),
            saves=len(run.ts),
            rtol=RTOL,
            atol=ATOL,
            solver=run.config.solver,
            max_steps=run.config.max_steps,
        )

    return _loop_of_calls(samples, repeats, call, study)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m benchmarks.montecarlo", description=__doc__.splitlines()[0]
    )
    ap.add_argument(
        "--quick", action="store_true", help="smaller runs (~5 minutes; the full one ~20)"
    )
    args = ap.parse_args(argv)
    q = args.quick
    n_main = 256 if q else 10_000  # the pool run, and the larger memory run
    n_inproc = 256 if q else 1000  # in-process rate, median of `repeats`
    repeats = 1 if q else 3
    memory_ns = (64, 640) if q else (1000, 10_000)
    chunks = (16, 64) if q else (8, 16, 32, 64, 128)
    n_scale = {1: 64, 2: 64, 3: 16, 4: 8} if q else {1: 128, 2: 128, 3: 32, 4: 16}

    print(f"jax {jax.__version__}, backend {jax.default_backend()}, float64", flush=True)
    batched = batched_rate(n_inproc, CHUNK, repeats=repeats)
    print(
        f"batched in-process (chunks of {CHUNK}): {batched['samples_per_s']:.2f} samples/s",
        flush=True,
    )
    pool = pool_rate(n_main, CHUNK, 2)
    print(f"batched on 2 local worker processes, {n_main} samples: {pool['samples_per_s']:.2f}/s")
    loop = loop_rate(16 if q else 64, repeats=3)
    print(f"loop of single solves: {loop['samples_per_s']:.2f} samples/s", flush=True)
    sim_loop = simulate_loop_rate(8 if q else 32, repeats=3)
    print(f"loop of single simulate calls: {sim_loop['samples_per_s']:.2f} samples/s", flush=True)
    scipy = scipy_rate(2 if q else 5)
    print(f"loop of scipy solve_ivp: {scipy['samples_per_s']:.3f} samples/s", flush=True)
    memory = [peak_rss(n, CHUNK) for n in memory_ns]
    for m in memory:
        print(
            f"peak RSS for {m['samples']} samples in-process: {m['peak_rss_mb']:.0f} MB "
            f"({m['wall_s']:.0f} s, {m['samples'] / m['wall_s']:.1f} samples/s incl. compile)",
            flush=True,
        )
    chunk_scaling = [batched_rate(128 if not q else 4 * c, c) for c in chunks]
    for c in chunk_scaling:
        print(f"chunk {c['chunk_size']}: {c['samples_per_s']:.2f} samples/s", flush=True)
    n_scaling = [batched_rate(ns, min(ns, CHUNK), n_modes=n) for n, ns in n_scale.items()]
    for c in n_scaling:
        print(f"n = {c['n_modes']}: {c['samples_per_s']:.2f} samples/s", flush=True)
    # The deployment study: one satellite shared by every sample of a chunk.
    dep = "deployment"
    dep_batched = batched_rate(n_inproc, CHUNK, repeats=repeats, study=dep)
    print(f"deployment, in-process: {dep_batched['samples_per_s']:.2f} samples/s", flush=True)
    dep_pool = pool_rate(n_main, CHUNK, 2, study=dep)
    print(f"deployment, 2 workers: {dep_pool['samples_per_s']:.2f} samples/s", flush=True)
    dep_loop = simulate_loop_rate(8 if q else 32, repeats=3, study=dep)
    print(f"deployment, simulate loop: {dep_loop['samples_per_s']:.2f} samples/s", flush=True)
    dep_chunks = [batched_rate(128 if not q else 4 * c, c, study=dep) for c in chunks]
    for c in dep_chunks:
        print(f"deployment, chunk {c['chunk_size']}: {c['samples_per_s']:.2f}/s", flush=True)

    data = {
        "benchmark": "montecarlo",
        "study": tomllib.loads(study_toml(n_main, CHUNK)),
        "batched": batched,
        "pool_2_workers": pool,
        "loop": loop,
        "simulate_loop": sim_loop,
        "scipy": scipy,
        "speedup_vs_loop": batched["samples_per_s"] / loop["samples_per_s"],
        "speedup_vs_simulate_loop": batched["samples_per_s"] / sim_loop["samples_per_s"],
        "speedup_vs_scipy": batched["samples_per_s"] / scipy["samples_per_s"],
        "pool_speedup_vs_loop": pool["samples_per_s"] / loop["samples_per_s"],
        "pool_speedup_vs_simulate_loop": pool["samples_per_s"] / sim_loop["samples_per_s"],
        "pool_speedup_vs_scipy": pool["samples_per_s"] / scipy["samples_per_s"],
        "peak_rss_mb": memory,
        "peak_rss_ratio": memory[-1]["peak_rss_mb"] / memory[0]["peak_rss_mb"],
        "chunk_scaling": chunk_scaling,
        "n_scaling": n_scaling,
        "deployment": {
            "study": tomllib.loads(study_toml(n_main, CHUNK, study=dep)),
            "batched": dep_batched,
            "pool_2_workers": dep_pool,
            "simulate_loop": dep_loop,
            "speedup_vs_simulate_loop": dep_batched["samples_per_s"] / dep_loop["samples_per_s"],
            "pool_speedup_vs_simulate_loop": dep_pool["samples_per_s"] / dep_loop["samples_per_s"],
            "chunk_scaling": dep_chunks,
        },
        "quick": bool(q),
        "machine": machine(),
    }
    path = write("montecarlo", data)
    print(
        f"speedup vs solve loop {data['speedup_vs_loop']:.2f}x in-process, "
        f"{data['pool_speedup_vs_loop']:.2f}x on 2 workers; vs simulate loop "
        f"{data['speedup_vs_simulate_loop']:.2f}x / {data['pool_speedup_vs_simulate_loop']:.2f}x; "
        f"vs scipy {data['speedup_vs_scipy']:.1f}x; peak RSS ratio {data['peak_rss_ratio']:.3f}; "
        f"deployment study vs its simulate loop "
        f"{data['deployment']['speedup_vs_simulate_loop']:.2f}x / "
        f"{data['deployment']['pool_speedup_vs_simulate_loop']:.2f}x -> {path}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
