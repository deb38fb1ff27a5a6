"""Monte Carlo step plans (``montecarlo.step``): fixed steps chosen from the first chunk, checked
sample by sample, against the same study integrated with adaptive steps.

One small study (default-like satellite, n = 1, a fifth of an orbit, 24 samples in chunks of 8,
the exponential integrator at the default tolerance): three compiled chunk programs (fixed,
adaptive, and the re-integration batch).
"""

import dataclasses
import math

import numpy as np
import pytest

import flexsat as fs
from flexsat._interface._montecarlo import _plan as mc

STUDY = """\
[booms]
modes = 1

[simulation]
orbits = 0.2
saves = 41

[montecarlo]
samples = 24
seed = 3
chunk_size = 8
series_saves = 5
step = "{step}"

[montecarlo.dispersions]
"booms.tip_mass" = {{ distribution = "truncated_normal", mean = 5.0, std = 0.25, low = 0.0 }}
"attitude.angles" = {{ distribution = "normal", mean = [0.1, 0.02, 0.05], std = 0.05 }}
"attitude.rates" = {{ distribution = "normal", mean = 0.0, std = 2e-5 }}
"""
SUMMARIES = ("max_pointing_error", "rms_pointing_error", "final_libration_amplitude")


@pytest.fixture(scope="module")
def studies(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("steps")
    out = {}
    for step in ("fixed", "adaptive"):
        out[step] = fs.monte_carlo(STUDY.format(step=step), tmp / f"{step}.zarr").load()
    return out


@pytest.mark.verify
def test_fixed_steps_reproduce_the_adaptive_study(studies):
    fixed, adaptive = studies["fixed"], studies["adaptive"]
    n_fixed = fixed.attrs["step_plan_fixed_steps"]
    assert n_fixed > 0 and adaptive.attrs["step_plan_fixed_steps"] == 0
    # Fewer steps than the adaptive controller takes (the point of the plan) ...
    assert n_fixed <= np.median(adaptive["num_steps"].values)
    assert np.all(fixed["result"].values == 0)
    # ... and the same answers within the probe tolerances (1e-6 rad, 1% of the tip deflection).
    for name in SUMMARIES:
        np.testing.assert_allclose(
            fixed[name].values, adaptive[name].values, rtol=0, atol=1e-6, err_msg=name
        )
    tips = adaptive["max_tip_deflection"].values
    assert np.all(np.abs(fixed["max_tip_deflection"].values - tips) <= 0.01 * tips)
    np.testing.assert_allclose(fixed["pitch"].values, adaptive["pitch"].values, atol=1e-6)


def test_the_plan_is_recorded_and_consistent(studies):
    attrs = studies["fixed"].attrs
    plan = mc.StepPlan.from_attrs(attrs)
    assert plan == mc.step_plan(STUDY.format(step="fixed"))
    angle_tol, tip_tol = mc.probe_tolerances(1e-8)
    assert plan.probe_angle_difference_rad <= angle_tol
    assert plan.probe_tip_difference <= tip_tol
    assert plan.error_ratio_limit == pytest.approx(2.0 * max(plan.probe_error_ratio, 1.0))
    steps = studies["fixed"]["num_steps"].values
    # A sample not re-integrated took exactly the plan's steps.
    assert np.mean(steps == plan.fixed_steps) >= 0.5
    adaptive = mc.StepPlan.from_attrs(studies["adaptive"].attrs)
    assert adaptive.fixed_steps == 0 and math.isinf(adaptive.error_ratio_limit)


@pytest.mark.verify
def test_samples_harder_than_the_probe_are_integrated_adaptively(studies, monkeypatch):
    # A plan whose error-ratio limit no sample meets: every sample is integrated again with
    # adaptive steps (in batches of REDO_BATCH), so the study equals the adaptive one.
    text = STUDY.format(step="fixed")
    plan = dataclasses.replace(mc.step_plan(text), error_ratio_limit=1e-30)
    chunk = mc.run_chunk(text, 1, plan)
    adaptive = studies["adaptive"].isel(sample=slice(8, 16))
    np.testing.assert_array_equal(chunk["num_steps"], adaptive["num_steps"].values)
    for name in SUMMARIES:
        np.testing.assert_allclose(chunk[name], adaptive[name].values, rtol=1e-9, atol=1e-13)


def test_rung_ladder():
    values = [mc._rung(n) for n in range(1, 5000, 7)]
    assert all(v >= n for v, n in zip(values, range(1, 5000, 7)))
    assert all(v % 8 == 0 for v in values)
    assert all(b >= a for a, b in zip(values, values[1:]))
    # Few distinct step counts: a ratio of 2^(1/4) between rungs.
    assert len(set(values)) < 30
    assert mc._rung(1000) < 1000 * 2**0.25 + 8


def test_step_mode_errors(tmp_path):
    with pytest.raises(ValueError, match=r"montecarlo.step = 'sometimes': must be one of"):
        fs.monte_carlo(STUDY.format(step="sometimes"), tmp_path / "a.zarr")
    text = STUDY.format(step="fixed").replace("saves = 41", 'saves = 41\nsolver = "dopri8"')
    with pytest.raises(ValueError, match=r"montecarlo.step = 'fixed': fixed steps need"):
        fs.monte_carlo(text, tmp_path / "b.zarr")
    # "auto" with an explicit solver is adaptive.
    plan = mc.step_plan(
        STUDY.format(step="auto").replace("saves = 41", 'saves = 41\nsolver = "dopri8"')
    )
    assert plan.fixed_steps == 0


def test_summaries_only_study(tmp_path):
    """``series_saves = 0`` keeps the summaries and no time series."""
    text = STUDY.format(step="fixed").replace("series_saves = 5", "series_saves = 0")
    ds = fs.monte_carlo(text, tmp_path / "s.zarr")
    assert "pitch" not in ds.variables and "time" not in ds.dims
    assert np.all(ds["result"].values == 0)
    assert np.all(np.isfinite(ds["max_pointing_error"].values))


def test_fallback_to_adaptive_steps_measures_the_explicit_solver(monkeypatch, tmp_path):
    # No fixed step count is accepted (a zero tolerance): the plan falls back to adaptive steps
    # and its note gives the explicit reference's step count on the same chunk. The note is
    # information (what was chosen and why), printed beside the progress, not a warning.
    import re
    import warnings

    monkeypatch.setattr(mc, "probe_tolerances", lambda rtol: (0.0, 0.0))
    text = STUDY.format(step="fixed").replace("seed = 3", "seed = 4")
    text = text.replace("samples = 24", "samples = 8")  # the first chunk only
    mc.step_plan.cache_clear()
    lines = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ds = fs.monte_carlo(text, tmp_path / "f.zarr", progress=lines.append)
    mc.step_plan.cache_clear()
    plan = mc.StepPlan.from_attrs(ds.attrs)
    assert plan.fixed_steps == 0 and math.isinf(plan.error_ratio_limit)
    assert plan.probe_adaptive_steps > 0
    assert re.fullmatch(
        rf"step plan: adaptive steps, a median {plan.probe_adaptive_steps} per run \(fixed steps "
        r"at fewer did not reproduce the first chunk to tolerance\); solver = 'dopri8' would "
        r"take \d+",
        plan.note,
    ), plan.note
    assert f"flexsat: monte carlo: {plan.note}" in lines, lines
    assert not any("step plan" in str(w.message) for w in caught)
