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
import re
import sys
from pathlib import Path

import equinox as eqx
import numpy as np
import pytest

import flexsat
from flexsat.config import load_config, parse_config

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "tests" / "data" / "reference"
DOC = ROOT / "docs" / "verification.md"
sys.path.insert(0, str(ROOT))
from reference.cases import trajectory_convergence  # noqa: E402
from reference.provenance import COMMANDS, SOURCES, stale_sources  # noqa: E402
from reference.tables import quoted_table, table_text  # noqa: E402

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


@pytest.mark.parametrize("part", list(SOURCES))
def test_cache_was_made_by_these_sources(part):
    # Each JSON records the sha256 of the sources that made its numbers (reference/provenance.py).
    recorded = _load(part).get("provenance")
    if recorded is None:
        pytest.fail(
            f"tests/data/reference/{part}.json records no provenance: regenerate with "
            f"`{COMMANDS[part]}`"
        )
    changed = stale_sources(recorded, SOURCES[part])
    assert not changed, (
        f"tests/data/reference/{part}.json was made by other code ({', '.join(changed)} "
        f"changed): regenerate with `{COMMANDS[part]}`"
    )


def test_cached_trajectory_summaries_are_those_of_its_runs():
    # What the trajectory cache derives (extrapolation, orders, error estimate, imprint) is what
    # the code derives from the cached runs: no summary left from another analysis.
    for name, case in _load("trajectory")["cases"].items():
        again = trajectory_convergence(
            _load("trajectory")["k_links"], case["per_k"]["angles_rad"], case["rigid_angles_rad"]
        )
        for key, value in again.items():
            np.testing.assert_array_equal(case[key], value, err_msg=f"{name}: {key}")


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
    # estimated error of the extrapolation is under 2e-5 relative (measured: 7.1e-6 at most).
    for name, case in _load("modes")["cases"].items():
        order = np.array(case["observed_order"][:8])
        ext = np.array(case["extrapolated_frequencies_rad_s"][:8])
        err = np.array(case["error_estimate_rad_s"][:8])
        bending = ext > 10 * ext[0]  # the attitude modes are converged to round-off already
        assert np.all(np.abs(order[bending] - 2.0) < 0.3), (name, order)
        assert np.all(err / ext < 2e-5), (name, err / ext)


# Swept booms bow at the relative equilibrium (tip 1.1e-3 L on the default booms at g = 0.3), and
# flexsat, whose energies are of second order in the modal coordinates, linearises about that bow
# without the third-order terms (rates times deflections) the exact chain has: an error linear
# in the bow, which the near-cancellation of the light hub's inertia against the booms' amplifies
# in the in-plane antisymmetric mode (0.52% on the default satellite). The swept cases separate it
# from the geometry of the sweep; docs/verification.md.
AT_BOWED_EQUILIBRIUM = {"swept"}


# flexsat's relative error on the lowest eight frequencies, a few times what is measured
# (docs/verification.md): the n = 4 truncation of the bending modes (1.6e-6 at clamped roots,
# 2.0e-7 with soft root springs), and the second-order model at a tenth of the default bow.
FREQUENCY_TOLERANCE = {
    "default": 5e-6,
    "root_spring_soft": 6e-7,
    "root_spring_stiff": 5e-6,
    "radial": 5e-6,
    "swept_stiff": 1.5e-3,  # 5.2e-4, linear in the bow (below)
    "swept_weak_gravity": 5e-6,
}


@pytest.mark.parametrize("name", [n for n in MODE_CASES if n not in AT_BOWED_EQUILIBRIUM])
@pytest.mark.verify  # compiles flexsat.modes for three model structures (default, root springs,
# radial), ~30 s each on 2 cores; the rest of each case takes under a second
@pytest.mark.filterwarnings("ignore:modes. the relative equilibrium is unstable")  # radial
def test_frequencies_against_reference(name):
    orientation, booms = MODE_CASES[name]
    cfg = _config(orientation, **booms)
    case = _load("modes")["cases"][name]
    ref = np.array(case["extrapolated_frequencies_rad_s"][:8])
    got = flexsat.modes(cfg.satellite, cfg.orbit, orientation).frequencies_rad_s[:8]
    # flexsat's bound plus the reference's own error estimate, mode by mode (up to 7e-6 relative
    # on mode 8: there the reference does not resolve flexsat's error).
    err = np.array(case["error_estimate_rad_s"][:8])
    assert np.all(np.abs(got - ref) <= FREQUENCY_TOLERANCE[name] * ref + err), (got - ref) / ref


def _relative_errors(name):
    orientation, booms = MODE_CASES[name]
    cfg = _config(orientation, **booms)
    ref = np.array(_load("modes")["cases"][name]["extrapolated_frequencies_rad_s"][:8])
    got = np.asarray(flexsat.modes(cfg.satellite, cfg.orbit, orientation).frequencies_rad_s[:8])
    return (got - ref) / ref


@pytest.mark.verify  # three modes calls of one model structure (~30 s to compile on 2 cores)
def test_swept_booms_error_is_linear_in_the_static_bow():
    # Without the bow (gravity 1e4 times weaker) the swept geometry agrees as closely as the
    # straight booms do; with it, the error of each mode is proportional to the bow: ten times
    # stiffer booms bow ten times less and err ten times less.
    weak = _relative_errors("swept_weak_gravity")
    case = _load("modes")["cases"]["swept_weak_gravity"]
    resolved = np.divide(
        case["error_estimate_rad_s"][:8], case["extrapolated_frequencies_rad_s"][:8]
    )
    assert np.all(np.abs(weak) < FREQUENCY_TOLERANCE["swept_weak_gravity"] + resolved), weak
    default, stiff = _relative_errors("swept"), _relative_errors("swept_stiff")
    worst = int(np.argmax(np.abs(default)))
    assert abs(default[worst]) > 1e-3  # the in-plane antisymmetric mode: 5.2e-3
    ratio = default[worst] / stiff[worst]
    assert 8.0 < ratio < 12.0, (default, stiff)
    assert np.max(np.abs(default)) < 1e-2


# One compiled program for the three static cases (EJ is traced, not static).
_equilibrium = eqx.filter_jit(flexsat.equilibrium)


@pytest.mark.verify  # compiles flexsat's equilibrium solve (~20 s on 2 cores), then ~0.1 s a case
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
ANGLES = ("pitch", "yaw", "roll")
# flexsat's neglected terms are of third order: relative to the booms' imprint on an angle they are
# of the order of the deflection over the length (here ~4e-4 at the tips). Bound: 0.1% of each
# angle's own imprint, plus the reference's error estimate; measured, flexsat's difference from
# the reference is below that estimate on every angle (under 0.05% of the imprint).
TRAJECTORY_TOLERANCE = 1e-3


def test_trajectory_reference_resolves_the_bound():
    # The reference's error estimate (from the observed order of its extrapolations in K,
    # reference/cases.py) is below the bound on every angle, so the comparison below can fail;
    # the runs converge at second order and the extrapolations faster.
    for name, case in _load("trajectory")["cases"].items():
        imprint = np.asarray(case["imprint_rad"])
        err = np.asarray(case["error_estimate_rad"])
        assert np.all(err < TRAJECTORY_TOLERANCE * imprint), (name, err / imprint)
        assert np.all(np.abs(np.asarray(case["observed_order"]) - 2.0) < 0.15), name
        assert np.all(np.asarray(case["extrapolation_order"]) > 3.0), name


@pytest.mark.verify  # two orbits at rtol 1e-11, n = 1, after a compile (~30 s a case on 2 cores)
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
    got = np.stack([np.asarray(obs[k]) for k in ANGLES], axis=1)
    ref = np.asarray(case["extrapolated_angles_rad"])
    imprint = np.asarray(case["imprint_rad"])  # what the flexible booms change in each angle
    assert np.all(imprint > 5e-7)  # the comparison is of something
    # Each angle against its own imprint: flexsat's bound plus the reference's own error.
    err = np.abs(got - ref).max(axis=0)
    bound = TRAJECTORY_TOLERANCE * imprint + np.asarray(case["error_estimate_rad"])
    assert np.all(err < bound), dict(zip(ANGLES, err / imprint))


def _table(text: str, header: str) -> list[list[str]]:
    """The rows (cells stripped) of the Markdown table of `text` whose header line starts with
    `header`, below its rule."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(header))
    rows = []
    for line in lines[start + 2 :]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip().strip("|").split("|")])
    return rows


def _agrees(printed: str, value: float) -> bool:
    """`value` rounds to `printed` ("2.9e-06", "1.04%", "0.5") at the precision it is printed."""
    text = printed.replace("*", "").strip()
    scale = 100.0 if text.endswith("%") else 1.0
    text = text.rstrip("%")
    mantissa, _, exponent = text.lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    ulp = 10.0 ** (int(exponent or 0) - decimals)
    return abs(scale * value - float(text)) <= 0.5 * ulp * (1 + 1e-9)


def test_docs_tables_match_the_cache():
    # The generated tables are the cache's at their printed precision (rendered again and
    # compared), and so is every number the hand-written tables take from it.
    text = DOC.read_text(encoding="utf-8")
    assert quoted_table(text) == table_text(DATA), (
        "docs/verification.md's tables are not the cache's: run `python -m reference tables`"
    )
    static = {c["satellite"]["booms"]["bending_stiffness"]: c for c in _load("static")["cases"].values()}
    rows = _table(text, "| EJ (N m^2) | tip deflection / L |")
    assert len(rows) == len(static)
    for ej, over_length, _ in rows:
        assert _agrees(over_length, static[float(ej)]["deflection_over_length"]), (ej, over_length)
    traj = _load("trajectory")["cases"]
    rows = _table(text, "| case | angle | booms' imprint (rad) |")
    assert len(rows) == 3 * len(traj)
    for name, angle, imprint, estimate, share in rows:
        i = ANGLES.index(angle)
        imp, est = traj[name]["imprint_rad"][i], traj[name]["error_estimate_rad"][i]
        assert _agrees(imprint, imp), (name, angle, imprint)
        assert _agrees(estimate, est), (name, angle, estimate)
        assert _agrees(share, est / imp), (name, angle, share)
    # and the orders the prose quotes
    found = re.search(
        r"the runs converge at order (\S+) to (\S+) in 1/K, their order-2 extrapolations at "
        r"order (\S+) to (\S+)\)",
        " ".join(text.split()),
    )
    assert found, "docs/verification.md no longer quotes the trajectories' orders"
    runs = np.concatenate([np.ravel(c["observed_order"]) for c in traj.values()])
    extrapolations = np.concatenate([c["extrapolation_order"] for c in traj.values()])
    quoted = (runs.min(), runs.max(), extrapolations.min(), extrapolations.max())
    for printed, value in zip(found.groups(), quoted):
        assert _agrees(printed, value), (printed, value)
