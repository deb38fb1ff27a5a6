"""``python -m reference [all|modes|static|trajectory|tables ...] [--quick] [--k 16,32,64]``.

Regenerates the cached reference results as JSON under ``tests/data/reference/`` and renders
their tables into ``docs/verification.md``. ``all`` (the default) is every part. Not part of
CI: modes and static take about 15 minutes on two cores (compiling the chain's Hessian at each K
dominates), the trajectories (the chain reduced to its lowest cantilever mode per plane, K = 16,
32, 64, 128) about 25 minutes a case; ``--quick`` uses coarser chains (to try the code, not for
the cache). Each JSON records the sha256 of the sources that made it (``provenance.py``).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import jax
import numpy as np

from flexsat._interface._files import write_text

from . import cases as C
from .analysis import natural_frequencies
from .chain import Chain, dcm_from_angles
from .provenance import SOURCES, provenance, stale_sources

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "tests" / "data" / "reference"
DOC = ROOT / "docs" / "verification.md"
N_FREQ = 12


def _meta(ks, seconds):
    return {
        "k_links": list(ks),
        "seconds": round(seconds, 1),
        "machine": f"{platform.processor() or platform.machine()}, jax {jax.__version__} "
        f"({jax.default_backend()}, float64), Python {platform.python_version()}",
    }


def _write(name, payload):
    """Write a part's JSON with its provenance: the sha256 of the sources that made it."""
    DATA.mkdir(parents=True, exist_ok=True)
    payload = {**payload, "provenance": provenance(SOURCES[name])}
    write_text(DATA / f"{name}.json", json.dumps(payload, indent=1) + "\n")
    print(f"wrote {DATA / (name + '.json')}", flush=True)


def run_modes(ks, only=None):
    """All mode cases, or with `only` those named, merged into the existing cache (which must
    have been made at the same K)."""
    t0 = time.perf_counter()
    out, before = {}, 0.0
    if only:
        old = json.loads((DATA / "modes.json").read_text(encoding="utf-8"))
        if tuple(old["k_links"]) != tuple(ks):
            sys.exit(f"modes.json was made at K = {old['k_links']}, not {list(ks)}: rerun all")
        changed = stale_sources(old.get("provenance"), SOURCES["modes"])
        if changed:
            sys.exit(f"modes.json was made by other code ({', '.join(changed)}): rerun all")
        out = {k: v for k, v in old["cases"].items() if k in C.MODE_CASES}
        before = old["seconds"]
    for name, case in C.MODE_CASES.items():
        if only and name not in only:
            continue
        per_k = []
        for k in ks:
            r = natural_frequencies(
                Chain.from_dict(case["satellite"], k), case["orientation"], N_FREQ
            )
            per_k.append(r)
            print(
                f"modes {name} K={k}: {np.array(r['frequencies_rad_s'][:8])} "
                f"({r['seconds']:.1f} s)",
                flush=True,
            )
        f = np.array([r["frequencies_rad_s"] for r in per_k])
        ext, order, err = C.richardson(ks, f)
        out[name] = {
            **case,
            "per_k": {
                "frequencies_rad_s": f.tolist(),
                "max_real_part_rad_s": [r["max_real_part_rad_s"] for r in per_k],
                "equilibrium_residual": [r["equilibrium_residual"] for r in per_k],
            },
            "extrapolated_frequencies_rad_s": ext.tolist(),
            "observed_order": order.tolist(),
            "error_estimate_rad_s": err.tolist(),
        }
    _write("modes", {**_meta(ks, before + time.perf_counter() - t0), "cases": out})


def run_static(ks):
    t0 = time.perf_counter()
    out = {}
    for name, case in C.STATIC_CASES.items():
        per_k = []
        for k in ks:
            r = natural_frequencies(Chain.from_dict(case["satellite"], k), case["orientation"], 4)
            per_k.append(r)
            print(
                f"static {name} K={k}: tip {r['tip_deflection_m'][0]} ({r['seconds']:.1f} s)",
                flush=True,
            )
        tips = np.array([r["tip_deflection_m"][0] for r in per_k])  # boom 1, body axes
        ext, order, err = C.richardson(ks, tips)
        length = case["satellite"]["booms"]["length"]
        out[name] = {
            **case,
            "per_k": {"tip_deflection_m": tips.tolist()},
            "extrapolated_tip_deflection_m": ext.tolist(),
            "deflection_over_length": float(np.linalg.norm(ext) / length),
            "observed_order": order.tolist(),
            "error_estimate_m": err.tolist(),
        }
    _write("static", {**_meta(ks, time.perf_counter() - t0), "cases": out})


def trajectory_run(case, k, modes, ts, rtol=1e-11, atol=1e-13, label=""):
    """One run of the chain at K = `k` reduced to its booms' lowest `modes` cantilever modes per
    plane (``reduced.py``; 0: the rigid satellite) from ``cases.ANGLES``: (the result of
    ``reduced.trajectory``, the cantilever frequencies or None)."""
    from .reduced import Reduced, cantilever_basis
    from .reduced import initial_state as reduced_start
    from .reduced import trajectory as reduced_trajectory

    dcm = dcm_from_angles(*C.ANGLES, orientation=case["orientation"])
    ch = Chain.from_dict(case["satellite"], k)
    phi, freqs = cantilever_basis(ch, modes) if modes else (np.zeros((4 * k, 0)), None)
    red = Reduced(ch, jax.numpy.asarray(phi))
    t_start = time.perf_counter()

    def progress(frac, steps):
        print(
            f"  {label}: {frac:4.0%}, {steps} steps, {time.perf_counter() - t_start:.0f} s",
            flush=True,
        )

    res = reduced_trajectory(
        red, reduced_start(red, dcm), ts, rtol=rtol, atol=atol, progress=progress
    )
    print(
        f"trajectory {label}: {res['steps']} steps, {res['seconds']:.1f} s, "
        f"final angles {res['angles'][-1]}",
        flush=True,
    )
    return res, freqs


def trajectory_times(case, saves=201, orbits=2.0):
    """The save times (s) of a trajectory case: `orbits` orbital periods, `saves` saves."""
    orb = case["satellite"]["orbit"]
    period = 2 * np.pi * np.sqrt(orb["semi_major_axis"] ** 3 / orb["mu"])
    return np.linspace(0.0, orbits * period, saves)


def run_trajectory(
    ks, cases=None, r=C.TRAJECTORY_MODES, saves=201, orbits=2.0, rtol=1e-11, atol=1e-13
):
    """2-orbit runs of the chain reduced to its booms' lowest r cantilever modes per plane
    (``reduced.py``), extrapolated in K; and of the rigid satellite (r = 0) once."""
    t0 = time.perf_counter()
    out = {}
    for name, case in C.TRAJECTORY_CASES.items():
        if cases and name not in cases:
            continue
        ts = trajectory_times(case, saves, orbits)

        def run(k, modes, label):
            return trajectory_run(case, k, modes, ts, rtol, atol, f"{name} {label}")

        rigid, _ = run(ks[0], 0, "rigid")
        per_k, freqs = [], []
        for k in ks:
            res, f = run(k, r, f"K={k}, r={r}")
            per_k.append(res)
            freqs.append(f[0].tolist())
        ang = np.array([res["angles"] for res in per_k])  # (K, T, 3)
        out[name] = {
            **case,
            "angles_at_start": list(C.ANGLES),
            "orbits": orbits,
            "modes_per_plane": r,
            "cantilever_frequencies_rad_s": freqs,
            "times_s": ts.tolist(),
            "solver": {"name": "dopri8", "rtol": rtol, "atol": atol},
            "steps": [res["steps"] for res in per_k],
            "seconds": [round(res["seconds"], 1) for res in per_k],
            "per_k": {"angles_rad": ang.tolist()},
            "rigid_angles_rad": rigid["angles"].tolist(),
            **C.trajectory_convergence(ks, ang, rigid["angles"]),
        }
    path, seconds = DATA / "trajectory.json", time.perf_counter() - t0
    if cases and path.exists():  # merge (read now: another process may have written meanwhile)
        old = json.loads(path.read_text(encoding="utf-8"))
        if tuple(old["k_links"]) == tuple(ks) and not stale_sources(
            old.get("provenance"), SOURCES["trajectory"]
        ):
            out = {**{k: v for k, v in old["cases"].items() if k in C.TRAJECTORY_CASES}, **out}
            seconds += old["seconds"]
    _write("trajectory", {**_meta(ks, seconds), "cases": out})


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m reference", description=__doc__)
    ap.add_argument(
        "what",
        nargs="*",
        default=["all"],
        help="any of: all, modes, static, trajectory, tables (default all)",
    )
    ap.add_argument("--quick", action="store_true", help="coarser chains (not for the cache)")
    ap.add_argument("--k", help="links per boom for modes and static, e.g. 16,32,64 (doubling)")
    ap.add_argument(
        "--cases", help="with modes or trajectory: only these cases (comma-separated), merged"
    )
    ap.add_argument(
        "--k-trajectory", help="links per boom for trajectories, e.g. 16,32,64,128 (four at least)"
    )
    args = ap.parse_args(argv)
    what = set(args.what)
    bad = what - {"all", "modes", "static", "trajectory", "tables"}
    if bad:
        ap.error(
            f"unknown part(s) {sorted(bad)}: choose from all, modes, static, trajectory, tables"
        )
    jax.config.update("jax_enable_x64", True)
    # Compiling the chain's Hessian dominates the run; keep the programs between runs.
    jax.config.update(
        "jax_compilation_cache_dir", str(Path.home() / ".cache" / "flexsat-reference")
    )
    ks = (8, 16, 32) if args.quick else (16, 32, 64)
    if args.k:
        ks = tuple(int(x) for x in args.k.split(","))
    kt = (4, 8, 16, 32) if args.quick else (16, 32, 64, 128)
    if args.k_trajectory:
        kt = tuple(int(x) for x in args.k_trajectory.split(","))
    if what & {"all", "modes"}:
        run_modes(ks, set(args.cases.split(",")) if args.cases else None)
    if what & {"all", "static"}:
        run_static(ks)
    if what & {"all", "trajectory"}:
        run_trajectory(kt, set(args.cases.split(",")) if args.cases else None)
    if what & {"all", "tables"}:
        from .tables import render

        render(DATA, DOC)
    return 0


if __name__ == "__main__":
    sys.exit(main())
