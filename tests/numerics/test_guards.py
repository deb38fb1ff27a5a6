"""What ``simulate`` refuses or reports before and during a run: a start outside the model's
range, a step budget that cannot be met, an unstable equilibrium, Ctrl-C inside XLA.

Each is checked against an independent fact: the eigenvalues of M(q) for the model's range, the
linearised modes for stability, a stopwatch and the step counter for the budget and the signal.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
import tomllib
import warnings

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import no_integration

import flexsat as fs
from flexsat import config
from flexsat._numerics._problem import _leading_minors, _model_margin
from flexsat._physics._dynamics import schur_complement


def _cfg(**tables):
    raw = tomllib.loads(config.DEFAULT_TOML)
    for table, values in tables.items():
        raw.setdefault(table, {}).update(values)
    return config.parse_config(raw)


def _q(first: float, n_coordinates: int) -> list[float]:
    return [first] + [0.0] * (n_coordinates - 1)


def test_the_model_margin_has_the_sign_of_the_smallest_eigenvalue_of_m():
    # Sylvester's criterion on the Schur complement against the eigenvalues of M(q) itself.
    cfg = _cfg()
    coeffs = fs.coefficients(cfg.satellite)
    big_n = coeffs.n_coordinates
    minors0 = _leading_minors(schur_complement(coeffs, jnp.zeros(big_n)))
    rng = np.random.default_rng(3)
    signs = set()
    for scale in (0.01, 0.1, 0.3, 1.0, 3.0):
        for _ in range(10):
            q = jnp.asarray(rng.normal(0.0, scale, big_n))
            margin = float(_model_margin(coeffs, q, minors0))
            eig_min = np.linalg.eigvalsh(np.asarray(fs.mass_matrix(coeffs, q)))[0]
            assert (margin > 0) == (eig_min > 0), (scale, margin, eig_min)
            signs.add(eig_min > 0)
    assert signs == {True, False}  # both sides were sampled


def test_a_start_the_determinant_test_missed_is_refused_before_compiling():
    # At q1 = 5 m the Schur determinant is positive (two negative eigenvalues): the old test
    # let the run take 500,000 steps. Now the start is refused at once, naming the field.
    cfg = _cfg(attitude={"modal_q": _q(5.0, 4 * 2)})
    coeffs = fs.coefficients(cfg.satellite)
    q = jnp.asarray(cfg.initial.q)
    s = np.asarray(schur_complement(coeffs, q))
    s0 = np.asarray(schur_complement(coeffs, jnp.zeros_like(q)))
    assert np.linalg.det(s) / np.linalg.det(s0) > 1.0  # the determinant alone says "fine"
    assert np.linalg.eigvalsh(np.asarray(fs.mass_matrix(coeffs, q)))[0] < 0
    with pytest.raises(ValueError, match=r"^attitude\.modal_q = \[5\..*outside the range"):
        with no_integration():
            fs.simulate(cfg.satellite, cfg.orbit, cfg.initial)


def test_a_start_inside_the_range_runs():
    cfg = _cfg(attitude={"modal_q": _q(0.5, 4 * 2)})
    traj = fs.simulate(cfg.satellite, cfg.orbit, cfg.initial, orbits=0.02, saves=3)
    assert np.isfinite(traj.pitch).all()


def test_a_run_that_leaves_the_range_stops_with_an_error_that_says_so():
    # Inside the range at the start (q1 = 0.5 m) but thrown out of it: the first mode (~0.03
    # rad/s) swings the tips by ~0.3 / 0.03 = 10 m, past the point where M(q) stops being
    # positive definite (< 5 m, the test above), within a quarter period (~50 s).
    cfg = _cfg(attitude={"modal_q": _q(0.5, 4 * 2), "modal_qdot": _q(0.3, 4 * 2)})
    with pytest.raises(fs.IntegrationError, match="left the range of the small-deformation"):
        fs.simulate(cfg.satellite, cfg.orbit, cfg.initial, orbits=0.02, saves=3)


def test_an_explicit_solver_that_cannot_finish_is_refused_before_compiling():
    # n = 4 on Dopri8: its stability bounds the step to ~6 / omega_max; measured, the adaptive
    # run takes ~12,400 steps per orbit, so 2,000 cannot do.
    cfg = _cfg(booms={"modes": 4})
    with pytest.raises(ValueError, match=r"^simulation\.max_steps = 2000: solver 'dopri8'"):
        with no_integration():
            fs.simulate(cfg.satellite, cfg.orbit, cfg.initial, solver="dopri8", max_steps=2000)
    # The bound is a lower bound: the real count exceeds it (0.1 orbit, Dopri8, n = 4).
    steps = fs.simulate(
        cfg.satellite, cfg.orbit, cfg.initial, orbits=0.1, saves=3, solver="dopri8", rtol=1e-6
    ).num_steps
    coeffs = fs.coefficients(cfg.satellite)
    omega = np.sqrt(np.max(np.linalg.eigvals(np.asarray(coeffs.a_inv @ coeffs.k)).real))
    assert steps > 0.1 * float(cfg.orbit.period) * omega / 6.0


def test_a_run_that_cannot_finish_within_max_steps_stops_early():
    # 100 orbits take ~37,500 steps; with a budget of 10,000 the run is stopped by the
    # projection after ~5% of the budget used, long before max_steps would be reached.
    cfg = _cfg()
    with pytest.raises(fs.IntegrationError, match="cannot finish within simulation.max_steps") as e:
        fs.simulate(cfg.satellite, cfg.orbit, cfg.initial, orbits=100, saves=11, max_steps=10_000)
    steps = int(str(e.value).split("max_steps = 10000: ")[1].split(" steps")[0])
    assert 2000 <= steps < 5000


def test_a_run_that_fits_its_budget_is_not_stopped():
    # 8 orbits need ~3,000 steps: a budget of 3,600 is tight but enough.
    cfg = _cfg()
    traj = fs.simulate(cfg.satellite, cfg.orbit, cfg.initial, orbits=8, saves=11, max_steps=3600)
    assert traj.num_steps <= 3600


@pytest.mark.verify
@pytest.mark.parametrize("orientation", ["along_track", "radial"])
def test_an_unstable_equilibrium_is_a_warning_as_the_modes_say(orientation):
    cfg = _cfg(attitude={"orientation": orientation})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fs.simulate(cfg.satellite, cfg.orbit, cfg.initial, orbits=0.01, saves=3)
        stable = fs.modes(cfg.satellite, cfg.orbit, orientation).stable
    unstable_warned = any("unstable equilibrium" in str(w.message) for w in caught)
    assert unstable_warned == (not stable)
    assert stable == (orientation == "along_track")


def test_the_rigid_conditions_agree_with_the_modes_over_hub_inertias():
    # The closed-form check against the linearised flexible model, across the k1-k3 plane.
    from flexsat._numerics._simulate import _warn_if_unstable

    agree, outcomes = [], set()
    for inertia in ([1200.0, 1000.0, 400.0], [400.0, 1000.0, 900.0], [900.0, 500.0, 800.0]):
        cfg = _cfg(hub={"inertia": inertia})
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            _warn_if_unstable(fs.coefficients(cfg.satellite), cfg.orbit, cfg.initial, None)
            stable = fs.modes(cfg.satellite, cfg.orbit, "along_track").stable
        agree.append((bool(caught) and "unstable" in str(caught[0].message)) == (not stable))
        outcomes.add(stable)
    assert all(agree) and outcomes == {True, False}


_INTERRUPTED = textwrap.dedent(
    """
    import os, signal, threading
    # Python's own Ctrl-C handler, as in any shell or notebook: a child inherits an ignored
    # SIGINT from its parent (a test runner may ignore it), and Python then installs none.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    import jax
    jax.config.update("jax_enable_x64", True)
    import flexsat as fs
    from flexsat import config
    from flexsat._numerics import _monitor
    cfg = config.load_config(None)
    fs.simulate(cfg.satellite, cfg.orbit, cfg.initial, orbits=1, saves=11)  # compiles
    segments = {"done": 0}
    check = _monitor.HostMonitor.check

    def counting(self, progress, steps):
        # The host's call after each segment: at the second, another thread sends Ctrl-C as
        # the next segment starts in XLA (where Python's handlers cannot run).
        segments["done"] += 1
        if segments["done"] == 2:
            threading.Thread(target=os.kill, args=(os.getpid(), signal.SIGINT)).start()
        return check(self, progress, steps)

    _monitor.HostMonitor.check = counting
    try:
        fs.simulate(cfg.satellite, cfg.orbit, cfg.initial, orbits=1000, saves=11)
        print("finished", segments["done"], flush=True)
    except KeyboardInterrupt:
        print("interrupted", segments["done"], flush=True)
    """
)


@pytest.mark.verify
def test_ctrl_c_inside_the_integration_stops_it_within_a_segment():
    # 1000 orbits are hundreds of segments; a Ctrl-C sent at the end of the second must end
    # simulate with KeyboardInterrupt after at most the one segment running when it landed
    # (the host monitor between segments lets Python's handler run). Counted, not timed.
    proc = subprocess.run(  # noqa: S603
        [sys.executable, "-c", _INTERRUPTED], capture_output=True, text=True, timeout=600
    )
    word, done = proc.stdout.split()
    assert word == "interrupted", proc.stdout + proc.stderr
    assert 2 <= int(done) <= 3, done


def test_a_nearly_parabolic_orbit_is_stopped_early_not_at_max_steps():
    # e = 0.999: after the perigee pass the satellite tumbles and every step stays short; the
    # run used to take a minute to exhaust max_steps = 500,000. Now the projection stops it
    # after a few percent of that.
    cfg = _cfg(orbit={"eccentricity": 0.999, "semi_major_axis": 7.0e9})
    with pytest.raises(fs.IntegrationError, match="cannot finish within") as e:
        fs.simulate(cfg.satellite, cfg.orbit, cfg.initial, orbits=1, saves=11)
    steps = int(str(e.value).split("max_steps = 500000: ")[1].split(" steps")[0])
    assert steps < 0.2 * 500_000


def test_ctrl_c_stops_the_other_long_commands_too(tmp_path):
    # fit, design, sensitivity and stability run in the same worker thread as simulate; one of
    # them, interrupted before it compiles and differentiates (the stop point, an event: its
    # worker then waits there forever, so only the main thread's handler can end it), ends the
    # same way.
    from flexsat._numerics._stop_points import STOP_POINTS
    from flexsat._studies._sensitivity import STARTING

    assert STARTING in STOP_POINTS
    stop = tmp_path / "stopped"
    env = {**os.environ, "FLEXSAT_STOP_AT": STARTING, "FLEXSAT_STOP_FILE": str(stop)}
    proc = subprocess.Popen(  # noqa: S603
        [sys.executable, "-m", "flexsat", "sensitivity", "--no-plot"],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    while not stop.exists() and proc.poll() is None:
        time.sleep(0.02)  # polling for the event (the file), not a timed stop
    assert stop.exists() and stop.read_text() == STARTING, proc.communicate()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert err.strip().splitlines() == [
        "flexsat: interrupted (Ctrl-C): sensitivity stopped; nothing was written"
    ]
