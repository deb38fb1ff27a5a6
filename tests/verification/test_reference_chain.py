"""flexsat against the independent chain model (``reference/``, cached in tests/data/reference).

The reference model (each boom a chain of K rigid links, exact kinematics, equations by
automatic differentiation of its own Lagrangian, Richardson-extrapolated in K) is run by
``python -m reference`` outside CI; these tests read its JSON and compute flexsat's side live.
See docs/verification.md.
"""

from __future__ import annotations

import ast
import copy
import json
from pathlib import Path

import equinox as eqx
import numpy as np
import pytest

import flexsat
from flexsat.config import load_config, parse_config

DATA = Path(__file__).resolve().parents[1] / "data" / "reference"

# The test's own satellites: flexsat's default configuration with the booms undamped, n = 4 (n = 2
# for trajectories) and each case's changes. The cache must have been made from these.
MODE_CASES = {
    "default": ("along_track", {}),
    "root_spring_soft": ("along_track", {"root_stiffness": 1.0}),
    "root_spring_stiff": ("along_track", {"root_stiffness": 100.0}),
    "radial": ("radial", {}),
    "swept": ("along_track", {"mount_angle": 0.3}),
    "swept_stiff": ("along_track", {"mount_angle": 0.3, "bending_stiffness": 50.0}),
    "swept_weak_gravity": ("along_track", {"mount_angle": 0.3, "mu_factor": 1e-4}),
}
STATIC_CASES = {
    "swept_bow_1pct": {"mount_angle": 0.3, "bending_stiffness": 0.5},
    "swept_bow_3pct": {"mount_angle": 0.3, "bending_stiffness": 0.16},
    "swept_bow_6pct": {"mount_angle": 0.3, "bending_stiffness": 0.075},
}


def _config(orientation="along_track", n=4, eccentricity=0.0, mu_factor=1.0, **booms):
    raw = copy.deepcopy(load_config(None).raw)
    raw["booms"].update({"log_decrement": 0.0, "modes": n, **booms})
    raw["orbit"]["eccentricity"] = eccentricity
    raw["orbit"]["mu"] *= mu_factor
    raw["attitude"]["orientation"] = orientation
    return parse_config(raw)


def _load(name):
    path = DATA / f"{name}.json"
    if not path.exists():
        pytest.fail(f"{path} is missing: run `python -m reference {name}`")
    return json.loads(path.read_text(encoding="utf-8"))


def _same_parameters(cached: dict, cfg) -> list[str]:
    """The cached satellite's entries that differ from the configuration's."""
    diffs = []
    for table, entries in cached["satellite"].items():
        for key, value in entries.items():
            mine = cfg.raw[table].get(key)
            if mine is None or not np.allclose(
                np.asarray(value, float), np.asarray(mine, float), rtol=1e-15, atol=0.0
            ):
                diffs.append(f"{table}.{key}: cache {value!r}, test {mine!r}")
    if cached["orientation"] != cfg.orientation:
        diffs.append(f"orientation: cache {cached['orientation']}, test {cfg.orientation}")
    return diffs


def test_reference_is_independent_of_flexsat():
    # The reference may use flexsat only to write files atomically (flexsat._interface._files).
    root = Path(__file__).resolve().parents[2] / "reference"
    found = set()
    for path in root.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                found |= {a.name for a in node.names if a.name.split(".")[0] == "flexsat"}
            elif isinstance(node, ast.ImportFrom) and not node.level:
                if (node.module or "").split(".")[0] == "flexsat":
                    found.add(node.module)
    assert found <= {"flexsat._interface._files"}, found


def test_cache_matches_the_satellites_of_these_tests():
    modes = _load("modes")["cases"]
    assert set(modes) == set(MODE_CASES)
    for name, (orientation, booms) in MODE_CASES.items():
        assert _same_parameters(modes[name], _config(orientation, **booms)) == [], name
    static = _load("static")["cases"]
    assert set(static) == set(STATIC_CASES)
    for name, booms in STATIC_CASES.items():
        assert _same_parameters(static[name], _config(**booms)) == [], name


def test_reference_converges_at_second_order():
    # The chain's discretisation error is O(1/K^2) (midpoint rule on the bending energy, exact
    # rod inertia): the observed order of every compared bending mode lies near 2, and the
    # estimated error of the extrapolation is under a fifth of the 0.1% the comparison allows.
    for name, case in _load("modes")["cases"].items():
        order = np.array(case["observed_order"][:8])
        ext = np.array(case["extrapolated_frequencies_rad_s"][:8])
        err = np.array(case["error_estimate_rad_s"][:8])
        bending = ext > 10 * ext[0]  # the attitude modes are converged to round-off already
        assert np.all(np.abs(order[bending] - 2.0) < 0.3), (name, order)
        assert np.all(err / ext < 2e-4), (name, err / ext)


# Swept booms bow at the relative equilibrium (tip 1.1e-3 L on the default booms at g = 0.3), and
# flexsat, whose energies are of second order in the modal coordinates, linearises about that bow
# without the third-order terms (rates times deflections) the exact chain has: an error linear
# in the bow, which the near-cancellation of the light hub's inertia against the booms' amplifies
# in the in-plane antisymmetric mode (0.52% on the default satellite). The swept cases separate it
# from the geometry of the sweep; docs/verification.md.
AT_BOWED_EQUILIBRIUM = {"swept"}


@pytest.mark.parametrize("name", [n for n in MODE_CASES if n not in AT_BOWED_EQUILIBRIUM])
@pytest.mark.slow  # compiles flexsat.modes for three model structures (default, root springs,
# radial), ~30 s each on 2 cores; the rest of each case takes under a second
@pytest.mark.filterwarnings("ignore:modes. the relative equilibrium is unstable")  # radial
def test_frequencies_against_reference(name):
    orientation, booms = MODE_CASES[name]
    cfg = _config(orientation, **booms)
    case = _load("modes")["cases"][name]
    ref = np.array(case["extrapolated_frequencies_rad_s"][:8])
    got = flexsat.modes(cfg.satellite, cfg.orbit, orientation).frequencies_rad_s[:8]
    # 0.1%: the brief's bar for n = 4 assumed modes; the reference's own error is < 1e-5.
    np.testing.assert_allclose(got, ref, rtol=1e-3)


def _relative_errors(name):
    orientation, booms = MODE_CASES[name]
    cfg = _config(orientation, **booms)
    ref = np.array(_load("modes")["cases"][name]["extrapolated_frequencies_rad_s"][:8])
    got = np.asarray(flexsat.modes(cfg.satellite, cfg.orbit, orientation).frequencies_rad_s[:8])
    return (got - ref) / ref


@pytest.mark.slow  # three modes calls of one model structure (~30 s to compile on 2 cores)
def test_swept_booms_error_is_linear_in_the_static_bow():
    # Without the bow (gravity 1e4 times weaker) the swept geometry agrees as closely as the
    # straight booms do; with it, the error of each mode is proportional to the bow: ten times
    # stiffer booms bow ten times less and err ten times less.
    weak = _relative_errors("swept_weak_gravity")
    assert np.max(np.abs(weak)) < 1e-5, weak
    default, stiff = _relative_errors("swept"), _relative_errors("swept_stiff")
    worst = int(np.argmax(np.abs(default)))
    assert abs(default[worst]) > 1e-3  # the in-plane antisymmetric mode: 5.2e-3
    ratio = default[worst] / stiff[worst]
    assert 8.0 < ratio < 12.0, (default, stiff)
    assert np.max(np.abs(default)) < 1e-2


# One compiled program for the three static cases (EJ is traced, not static).
_equilibrium = eqx.filter_jit(flexsat.equilibrium)


@pytest.mark.slow  # compiles flexsat's equilibrium solve (~20 s on 2 cores), then ~0.1 s a case
@pytest.mark.parametrize("name", list(STATIC_CASES))
def test_static_tip_deflection_against_reference(name):
    # Soft swept booms bowed by the gravity-gradient and centrifugal load to 1%, 3%, 6% of L.
    # flexsat keeps the energies to second order in the modal coordinates: the neglected terms
    # are of fourth order, so its static deflection has a relative error of order (d / L)^2
    # (measured: 2.7 (d / L)^2 at 1% and 3%, docs/verification.md). Bound: 5 (d / L)^2. The
    # reference's own error estimate is under 1e-3 of that bound.
    cfg = _config(**STATIC_CASES[name])
    case = _load("static")["cases"][name]
    ref = np.array(case["extrapolated_tip_deflection_m"])
    bound = 5.0 * case["deflection_over_length"] ** 2
    assert max(case["error_estimate_m"]) < 1e-3 * bound * np.linalg.norm(ref)
    got = np.asarray(_equilibrium(cfg.satellite, cfg.orbit).tip_deflection[0])
    rel = np.linalg.norm(got - ref) / np.linalg.norm(ref)
    assert rel < bound, (rel, bound)


# Whole 2-orbit runs from flexsat's default start (pitch 0.1, yaw 0.02, roll 0.05 rad, booms
# straight at rest), circular and e = 0.05. The reference is the chain restricted to its booms'
# lowest cantilever mode per plane (reference/reduced.py; the full chain's joint modes, up to
# 2800 rad/s at K = 64, cannot be integrated for two orbits), with exact kinematics on that
# subspace, so the comparison is of flexsat's equations, of second order in the deflection, on
# the same modes (n = 1). One mode, because the chain's second cantilever mode (1.09 rad/s)
# converges in K too slowly for its phase over two orbits (13,000 rad) to converge at K <= 64:
# with it the runs at K = 16, 32, 64 differ by 5e-8 rad throughout and never extrapolate.
TRAJECTORY_CASES = {"circular": 0.0, "elliptic": 0.05}
# flexsat's neglected terms are of third order: relative to the booms' imprint on the attitude
# they are of the order of the deflection over the length (here ~4e-4 at the tips, amplified a
# few times by the light hub, as in the swept modes above). Bound: 1% of the imprint.
TRAJECTORY_TOLERANCE = 1e-2


@pytest.mark.slow  # two orbits at rtol 1e-11, n = 1, after a compile (~30 s a case on 2 cores)
@pytest.mark.parametrize("name", list(TRAJECTORY_CASES))
def test_two_orbit_trajectory_against_reference(name):
    case = _load("trajectory")["cases"][name]
    cfg = _config(n=case["modes_per_plane"], eccentricity=TRAJECTORY_CASES[name])
    assert _same_parameters(case, cfg) == []
    assert np.allclose(np.asarray(cfg.initial.angles), case["angles_at_start"], rtol=0, atol=0)
    ts = np.asarray(case["times_s"])
    ys, result, _ = flexsat.solve(
        cfg.satellite, cfg.orbit, cfg.initial, ts, rtol=1e-11, atol=1e-13, max_steps=10**6
    )
    obs = flexsat.observables(flexsat.coefficients(cfg.satellite), ys)
    got = np.stack([np.asarray(obs[k]) for k in ("pitch", "yaw", "roll")], axis=1)
    ref = np.asarray(case["extrapolated_angles_rad"])
    rigid = np.asarray(case["rigid_angles_rad"])
    effect = np.abs(ref - rigid).max()  # what the flexible booms change in the attitude
    assert effect > 1e-6  # the comparison is of something: 2.9e-6 rad on the default satellite
    # The chain at K links converges to flexsat's run at second order: the difference falls
    # four-fold per doubling of K (measured 3.97 to 3.99), flexsat sitting where the chain goes.
    per_k = np.asarray(case["per_k"]["angles_rad"])
    diffs = [np.abs(got - a).max() for a in per_k]
    ratios = np.array(diffs[:-1]) / np.array(diffs[1:])
    assert np.all((ratios > 3.0) & (ratios < 5.0)), diffs
    # The extrapolation's error is at most 1/7 of the estimate (reference/cases.py), a fraction
    # of the bound; flexsat against it: measured 0.26% of the imprint (circular), 0.23% (e = 0.05).
    assert max(case["max_error_estimate_rad"]) / 7.0 < TRAJECTORY_TOLERANCE * effect
    err = np.abs(got - ref).max()
    assert err < TRAJECTORY_TOLERANCE * effect, (err, effect)
