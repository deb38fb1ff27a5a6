"""Peak memory of a long ``flexsat simulate`` against the size of the results file it writes.

``python -m benchmarks.simulate_memory [--quick] [--out PATH]`` runs ``flexsat simulate`` of the
built-in default satellite (n = 2) for 20 orbits with 2,001, 200,001 and 400,001 saves
(``--quick``: 2 orbits, a tenth of the saves), each in a fresh process, without the
compilation cache and without a figure, and records each one's peak resident memory
(``ru_maxrss`` of the finished process, ``os.wait4``), the size of the results file and the
wall time. The same steps, programs and imports in all three: the run with the fewest saves
gives the constant, and the two long runs what each further byte of output costs (the slope
between them, in bytes of memory per byte of file). The command is run with the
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
    parser.add_argument("--quick", action="store_true", help="2 orbits, a tenth of the saves")
    parser.add_argument("--out", help="the JSON file (default benchmarks/results/...)")
    args = parser.parse_args(argv)
    orbits = 2 if args.quick else 20
    saves = [201, 20001, 40001] if args.quick else [2001, 200001, 400001]
    runs = []
    for n in saves:
        r = measure(orbits, n)
        runs.append(r)
        print(
            f"simulate {orbits} orbits, {n} saves: peak {r['peak_rss_mb']} MB resident, "
            f"file {r['file_mb']} MB, {r['wall_s']} s"
        )
    base, mid, large = runs
    # What each byte of output costs: the slope between the two long runs.
    slope = (large["peak_rss_mb"] - mid["peak_rss_mb"]) / (large["file_mb"] - mid["file_mb"])
    print(f"peak ~ {base['peak_rss_mb']:.0f} MB + {slope:.2f} x the file")
    data = {
        "machine": dict(machine(), dtype="float64"),  # the measured command's (flexsat enables x64)
        "runs": runs,
        "peak_per_file_mb": round(slope, 2),
        "peak_constant_mb": base["peak_rss_mb"],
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
