"""Start-up benchmark: how long the command line takes before and after its cache is warm.

Run from the repository root: ``python -m benchmarks startup [--repeats N]``. Writes
``benchmarks/results/startup.json``. Every figure is the wall time of a fresh ``flexsat``
process (``python -m flexsat``), measured in one run on one machine:

- ``help_s``, ``version_s``, ``config_default_s``: ``flexsat --help``, ``--version`` and
  ``config --default`` (median of `repeats`; none imports JAX);
- ``simulate_cold_s``: ``flexsat simulate --no-plot`` (the built-in default satellite, two
  orbits) with an empty compilation cache (``FLEXSAT_CACHE_DIR`` a new folder);
- ``simulate_warm_s``: the same command again, the cache warm (median of `repeats`);
- ``warm_over_cold``: their ratio (target: at most 0.5).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ._common import machine, write

ROOT = Path(__file__).resolve().parents[1]


def _wall(args, env, cwd) -> float:
    start = time.perf_counter()
    proc = subprocess.run(  # noqa: S603
        [sys.executable, "-m", "flexsat", *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=cwd,
        check=False,
    )
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise RuntimeError(f"flexsat {' '.join(args)} failed: {proc.stderr.strip()}")
    return wall


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks startup")
    parser.add_argument("--repeats", type=int, default=3, help="runs of each warm figure")
    opts = parser.parse_args(argv)
    import jax

    jax.config.update("jax_enable_x64", True)
    with tempfile.TemporaryDirectory() as tmp:
        env = {k: v for k, v in os.environ.items() if not k.startswith(("FLEXSAT_", "EQX_"))}
        env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
        env["FLEXSAT_CACHE_DIR"] = str(Path(tmp) / "cache")
        quick = {}
        for key, args in (
            ("help_s", ["--help"]),
            ("version_s", ["--version"]),
            ("config_default_s", ["config", "--default"]),
        ):
            quick[key] = statistics.median(_wall(args, env, tmp) for _ in range(opts.repeats))
            print(f"{key:18s} {quick[key]:.2f} s", flush=True)
        sim = ["simulate", "--no-plot", "--out", "r.nc"]
        cold = _wall(sim, env, tmp)
        print(f"{'simulate_cold_s':18s} {cold:.2f} s", flush=True)
        warm_runs = [_wall(sim, env, tmp) for _ in range(opts.repeats)]
        warm = statistics.median(warm_runs)
        print(
            f"{'simulate_warm_s':18s} {warm:.2f} s  (runs {', '.join(f'{w:.2f}' for w in warm_runs)})"
        )
    data = {
        **quick,
        "simulate_cold_s": cold,
        "simulate_warm_s": warm,
        "simulate_warm_runs_s": warm_runs,
        "warm_over_cold": warm / cold,
        "repeats": opts.repeats,
        "command": "flexsat simulate --no-plot (built-in default satellite, 2 orbits, 1001 saves)",
        "load_average_1min": os.getloadavg()[0],
        "machine": machine(),
    }
    print(f"warm / cold        {data['warm_over_cold']:.2f}")
    print(f"wrote {write('startup', data)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
