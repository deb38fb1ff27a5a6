"""The integrators' accuracy on the panel of ``tests/solver_panel.py``: one orbit of each case
against its tight reference (Dopri8 at rtol 1e-11, cached in ``tests/data/solver_panel.npz`` with
its own error estimate), at the default settings (the exponential integrator ``"exprk4"`` at
rtol 1e-8, atol 1e-9) on every case, and with Dopri8 at rtol 1e-8, atol 1e-10 (the explicit
reference option) on the cases of the default model's structure.

Bounds (what a user of the default settings may rely on): pitch, yaw and roll within 1e-6 rad at
every save; the tip-deflection time series within 1% of its largest value; the run's maximum and
RMS tip deflection within 1%.
"""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

import flexsat as fs

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from solver_panel import (  # noqa: E402
    CASES,
    REGENERATE,
    case_config,
    model_fingerprint,
    sources_sha256,
)

REFERENCE = Path(__file__).resolve().parents[1] / "data" / "solver_panel.npz"


@pytest.fixture(scope="module")
def reference():
    with np.load(REFERENCE) as data:
        return {k: data[k] for k in data.files}


def _wrapped(a):
    """Angle differences folded into (-pi, pi] (a tumbling run's pitch wraps at +-pi)."""
    return np.arctan2(np.sin(a), np.cos(a))


def test_reference_panel_was_made_by_these_sources(reference):
    # The sha256 of the panel's driver and case definitions (tests/solver_panel.py says what the
    # file depends on and why the rest is checked by the model fingerprint).
    if "provenance" not in reference:
        pytest.fail(f"{REFERENCE.name} records no provenance: regenerate with `{REGENERATE}`")
    recorded = json.loads(str(reference["provenance"]))["sources"]
    changed = [p for p, h in sources_sha256().items() if recorded.get(p) != h]
    assert not changed, (
        f"{REFERENCE.name} was made by other code ({', '.join(changed)} changed): "
        f"regenerate with `{REGENERATE}`"
    )


@pytest.mark.verify
def test_reference_panel_is_of_this_model(reference):
    # flexsat's model as the panel's runs saw it: each case's start, and the vector field and
    # observables at a perturbation of it. Rounding moves them ~1e-16 relative, a change of the
    # model (a coefficient, a default, a load's formula) by far more than 1e-10.
    stale = []
    for name in CASES:
        key = f"{name}/model_fingerprint"
        now = model_fingerprint(name)
        if key not in reference or not np.allclose(
            now, reference[key], rtol=1e-10, atol=1e-13 * np.abs(now).max()
        ):
            stale.append(name)
    assert not stale, (
        f"{REFERENCE.name} is of another model ({', '.join(stale)}): "
        f"regenerate with `{REGENERATE}`"
    )


def test_reference_is_converged(reference):
    """The cached references agree with a tenfold tighter run far below the bounds tested."""
    for name in CASES:
        # measured: 1.1e-14 to 5.3e-13 rad; the bounds tested are 1e-6 rad
        assert reference[f"{name}/angle_error"] < 2e-12, name
        tips = np.abs(reference[f"{name}/tip_deflection"]).max()
        assert reference[f"{name}/tip_error"] < 1e-6 * tips, name  # measured: 1.8e-7 at most


SETTINGS = {
    "default": None,
    "dopri8": fs.SolverSettings(rtol=1e-8, atol=1e-10, solver="dopri8"),
}
# Dopri8 on the cases of the default model's structure (n = 2, no loads): one compiled program
# covers the regimes it is documented for (a soft boom, a tumble, a deflected boom, stiff booms;
# docs/integrators.md). On the other structures (n = 1, 3, 4, the thermal, aero and control
# models) it would integrate vector fields the default column already checks with another
# solver, one compilation each: diffrax's Dopri8, not flexsat, would be what they test.
DOPRI8_CASES = [
    "default_n2",
    "stiff_ej60",
    "soft_100m",
    "eccentric_e01",
    "modal_1cm",
    "libration_rate_1e-3",
    "tumbling_0.01",
    "undamped",
]
PAIRS = [(name, "default") for name in CASES] + [(name, "dopri8") for name in DOPRI8_CASES]


@pytest.mark.verify
@pytest.mark.parametrize("name, solver", PAIRS)
def test_settings_meet_the_accuracy_bounds(reference, name, solver):
    cfg = case_config(name)
    kw = cfg.simulate_kwargs()
    kw.update(config_toml="")
    if SETTINGS[solver] is not None:
        kw.update(settings=SETTINGS[solver])
    run = fs.simulate(cfg.satellite, cfg.orbit, cfg.initial, **kw)
    np.testing.assert_allclose(run.time, reference[f"{name}/time"], rtol=1e-14)
    angles = np.stack([run.pitch, run.yaw, run.roll], axis=1)
    err = np.abs(_wrapped(angles - reference[f"{name}/angles"]))
    assert err.max() < 1e-6, f"{name}: angle error {err.max():.2e} rad"
    ref_tip = np.linalg.norm(reference[f"{name}/tip_deflection"], axis=-1)  # (T, 2)
    tip = np.linalg.norm(run.tip_deflection, axis=-1)
    scale = ref_tip.max()
    assert np.abs(run.tip_deflection - reference[f"{name}/tip_deflection"]).max() < 0.01 * scale
    assert abs(tip.max() - scale) < 0.01 * scale
    rms, ref_rms = np.sqrt(np.mean(tip**2)), np.sqrt(np.mean(ref_tip**2))
    assert abs(rms - ref_rms) < 0.01 * ref_rms
