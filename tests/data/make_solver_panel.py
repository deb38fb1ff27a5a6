"""Regenerate ``tests/data/solver_panel.npz``: the tight reference runs of the solver accuracy
panel (``tests/solver_panel.py``), Dopri8 at rtol 1e-11 / atol 1e-14, with their own error
estimate (the difference from rtol 1e-12 / atol 1e-15).

Run from the repository root: ``python tests/data/make_solver_panel.py`` (a few minutes on two
cores). Not part of the test suite; the tests read the file it writes. The file records what its
numbers depend on (``tests/solver_panel.py``): the sha256 of this script and the case
definitions (``provenance``, JSON text) and each case's model fingerprint.
"""

from __future__ import annotations

import io
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import flexsat as fs  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from solver_panel import CASES, case_config, model_fingerprint, sources_sha256  # noqa: E402

TIGHT = fs.SolverSettings(rtol=1e-11, atol=1e-14, solver="dopri8", max_steps=5_000_000)
TIGHTER = TIGHT.replace(rtol=1e-12, atol=1e-15)


def _run(cfg, settings):
    kw = cfg.simulate_kwargs()
    kw.update(settings=settings, config_toml="")
    return fs.simulate(cfg.satellite, cfg.orbit, cfg.initial, **kw)


def main() -> int:
    out = {}
    for name in CASES:
        cfg = case_config(name)
        t0 = time.perf_counter()
        ref = _run(cfg, TIGHT)
        check = _run(cfg, TIGHTER)
        angles = np.stack([ref.pitch, ref.yaw, ref.roll], axis=1)
        angles_check = np.stack([check.pitch, check.yaw, check.roll], axis=1)
        out[f"{name}/time"] = ref.time
        out[f"{name}/angles"] = angles
        out[f"{name}/tip_deflection"] = ref.tip_deflection
        out[f"{name}/modal_q"] = ref.modal_q
        out[f"{name}/num_steps"] = np.asarray(ref.num_steps)
        out[f"{name}/angle_error"] = np.asarray(np.max(np.abs(angles - angles_check)))
        tip_err = np.max(np.abs(ref.tip_deflection - check.tip_deflection))
        out[f"{name}/tip_error"] = np.asarray(tip_err)
        out[f"{name}/model_fingerprint"] = model_fingerprint(name)
        print(
            f"{name:<22} {ref.num_steps:>8} steps  {time.perf_counter() - t0:6.1f} s  "
            f"angle error {out[f'{name}/angle_error']:.1e} rad  tip error {tip_err:.1e} m",
            flush=True,
        )
    out["provenance"] = np.asarray(json.dumps({"sources": sources_sha256()}))
    buf = io.BytesIO()
    np.savez_compressed(buf, **out)
    target = HERE / "solver_panel.npz"
    fd, tmp = tempfile.mkstemp(dir=HERE, suffix=".tmp")
    with os.fdopen(fd, "wb") as fh:
        fh.write(buf.getvalue())
        fh.flush()
        os.fsync(fh.fileno())
    os.chmod(tmp, 0o644)
    os.replace(tmp, target)
    print(f"wrote {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
