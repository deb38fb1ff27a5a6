"""Peak memory of a long ``flexsat simulate`` against the size of the results file it writes.

``python -m benchmarks.simulate_memory [--quick] [--out PATH]`` runs ``flexsat simulate`` of the
built-in default satellite (n = 2) for 5 orbits with 20,001 saves and for 50 orbits with 200,001
saves (``--quick``: 0.5 and 5 orbits), each in a fresh process, without the compilation cache
and without a figure, and records each one's peak resident memory (``ru_maxrss`` of the
finished process, ``os.wait4``), the size of the results file, their ratio and the wall time;
then the peak as a constant plus a multiple of the file size (the line through the two runs). The command is run with the
environment's ``PYTHONPATH``, so another checkout is measured by pointing it there.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks._common import machine, write


def measure(orbits: int, saves: int) -> dict:
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        (folder / "c.toml").write_text(f"[simulation]\norbits = {orbits}\nsaves = {saves}\n")
        env = dict(os.environ, FLEXSAT_CACHE="0")
        start = time.perf_counter()
        proc = subprocess.Popen(  # noqa: S603
            [sys.executable, "-m", "flexsat", "simulate", "c.toml", "--out", "r.nc", "--no-plot"],
            cwd=folder,
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - start
        err = proc.stderr.read().decode()
        proc.stderr.close()
        if os.waitstatus_to_exitcode(status) != 0:
            raise RuntimeError(f"flexsat simulate failed: {err}")
        size = (folder / "r.nc").stat().st_size
    peak = usage.ru_maxrss * 1024  # kilobytes on Linux
    return {
        "orbits": orbits,
        "saves": saves,
        "peak_rss_mb": round(peak / 1e6, 1),
        "file_mb": round(size / 1e6, 1),
        "peak_over_file": round(peak / size, 2),
        "wall_s": round(wall, 2),
    }


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="0.5 and 5 orbits")
    parser.add_argument("--out", help="the JSON file (default benchmarks/results/...)")
    args = parser.parse_args(argv)
    sizes = [(0.5, 2001), (5, 20001)] if args.quick else [(5, 20001), (50, 200001)]
    runs = []
    for orbits, saves in sizes:
        r = measure(orbits, saves)
        runs.append(r)
        print(
            f"simulate {orbits} orbits, {saves} saves: peak {r['peak_rss_mb']} MB resident, "
            f"file {r['file_mb']} MB ({r['peak_over_file']} x), {r['wall_s']} s"
        )
    small, large = runs
    # Peak = constant + slope x file: the slope is what grows with the output.
    slope = (large["peak_rss_mb"] - small["peak_rss_mb"]) / (large["file_mb"] - small["file_mb"])
    constant = large["peak_rss_mb"] - slope * large["file_mb"]
    print(f"peak ~ {constant:.0f} MB + {slope:.2f} x the file")
    data = {
        "machine": dict(machine(), dtype="float64"),  # the measured command's (flexsat enables x64)
        "runs": runs,
        "peak_per_file_mb": round(slope, 2),
        "peak_constant_mb": round(constant, 1),
    }
    if args.out:
        import json

        from flexsat._interface._files import write_text

        path = write_text(args.out, json.dumps(data, indent=2) + "\n")
    else:
        path = write("simulate_memory", data)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
