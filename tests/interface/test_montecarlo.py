"""Monte Carlo: sampling, chunked vmapped runs, the crash-safe store, Dask, the report.

Every run here is tiny (n = 1, 0.05 orbits, Tsit5 at rtol 1e-5, a few samples) and the chunk
shapes are few (1, 7 and 64), because each new chunk shape costs one compilation (~15 s on two
cores) per process: in this process, in each of the two Dask workers and in the CLI subprocesses.
"""

import json
import os
import signal
import subprocess
import sys
import time
import tomllib

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import MONTE_CARLO_PARAMS, MONTE_CARLO_TOML

import flexsat as fs
from flexsat.cli import main
from flexsat.config import load_config, parse_config

BASE = MONTE_CARLO_TOML
N = 12
CHUNKS = (1, 7, 64)
SUMMARY_FLOATS = (
    "max_pointing_error",
    "rms_pointing_error",
    "max_tip_deflection",
    "final_libration_amplitude",
    "t_reached",
)
EXACT = ("result", "captured", "failure", "num_steps", "sample")
PARAMS = MONTE_CARLO_PARAMS
SERIES = ("pointing_error", "pitch", "yaw", "roll", "tip_deflection")


def _toml(samples=N, chunk=7):
    return BASE.format(samples=samples, chunk=chunk)


def _cfg(samples=N, chunk=7):
    return parse_config(tomllib.loads(_toml(samples, chunk)))


def _same(a, b, names):
    for name in names:
        # Chunks of another size are other compiled programs (batched reductions may round
        # differently); the adaptive solves agree to a few ulps of the solution.
        np.testing.assert_allclose(
            a[name].values, b[name].values, rtol=1e-10, atol=1e-13, err_msg=name
        )


def _bitwise(a, b, names):
    for name in names:
        x, y = np.asarray(a[name].values), np.asarray(b[name].values)
        if x.dtype.kind == "f":
            assert np.array_equal(x, y, equal_nan=True), name
        else:
            assert np.array_equal(x, y), name


@pytest.fixture(scope="module")
def inprocess(tmp_path_factory):
    """The same study in chunks of 1, 7 and 64, in this process."""
    root = tmp_path_factory.mktemp("mc")
    out = {}
    for chunk in CHUNKS:
        out[chunk] = fs.monte_carlo(_cfg(chunk=chunk), root / f"c{chunk}.zarr").load()
    return root, out


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as c,
        distributed.Client(c) as client,
    ):
        yield client


def test_store_layout(inprocess):
    _, runs = inprocess
    ds = runs[7]
    assert ds.attrs["complete"] == 1 and ds.attrs["chunks_done"] == 2
    assert ds.sizes["sample"] == N and ds.sizes["time"] == 6
    assert ds["pointing_error"].dims == ("sample", "time")
    assert ds["attitude.rates"].dims == ("sample", "attitude.rates_component")
    np.testing.assert_array_equal(ds["sample"].values, np.arange(N))
    # Coarse series are a subset of the save grid: 0 and the end included.
    period = float(load_config(None).orbit.period)
    np.testing.assert_allclose(ds["time"].values[[0, -1]], [0.0, 0.05 * period], rtol=1e-12)
    # The series is the time history the summaries were taken from.
    ok = ds["result"].values == 0
    pe = ds["pointing_error"].values[ok]
    assert (pe.max(axis=1) <= ds["max_pointing_error"].values[ok] + 1e-15).all()
    # At t = 0 every sample starts at the configured (undispersed) angles: the tilt of x3 from
    # the local vertical, closed form of C* = R1(roll) R3(yaw) R2(pitch):
    # cos(err) = C*[2, 2] = cos(roll) cos(pitch) - sin(roll) sin(yaw) sin(pitch).
    pitch, yaw, roll = np.asarray(_cfg().initial.angles)
    err0 = np.arccos(np.cos(roll) * np.cos(pitch) - np.sin(roll) * np.sin(yaw) * np.sin(pitch))
    assert err0 > 0.05
    np.testing.assert_allclose(pe[:, 0], err0, rtol=1e-12)
    assert parse_config(tomllib.loads(ds.attrs["config_toml"])).montecarlo == _cfg().montecarlo


def test_failed_samples_are_recorded_and_the_run_goes_on(inprocess):
    _, runs = inprocess
    ds = runs[7]
    result, failure = ds["result"].values, ds["failure"].values
    names = {int(k): v for k, v in ds["result"].attrs["codes"].items()}
    # The drawn values decide: negative tip masses are invalid, large initial deflections leave
    # the small-deformation model (event); every valid sample whose mass matrix is not positive
    # definite at the start (the eigenvalues of M(q0), an independent test of the model-range
    # event) stops at once.
    tip = ds["booms.tip_mass"].values
    np.testing.assert_array_equal(result == 100, tip < 0)
    assert {names[c] for c in result[result != 0]} >= {"invalid_parameters", "event_occurred"}
    cfg, outside = _cfg(), 0
    for i in np.flatnonzero(tip >= 0):
        sat = eqx.tree_at(lambda s: s.booms.tip_mass, cfg.satellite, jnp.asarray(tip[i]))
        q0 = jnp.asarray(ds["attitude.modal_q"].values[i])
        if np.linalg.eigvalsh(np.asarray(fs.mass_matrix(fs.coefficients(sat), q0)))[0] <= 0:
            assert names[int(result[i])] == "event_occurred"
            assert failure[i].endswith("(stopped before the first save)"), failure[i]
            outside += 1
    assert outside >= 1  # the study draws such a start
    for code, text in zip(result, failure):
        assert (text == "") == (code == 0)
        if code:
            assert text.startswith(names[code] + ":")
    assert "booms.tip_mass" in failure[np.argmax(tip < 0)]
    assert (result == 0).sum() >= N // 2
    ok = result == 0
    assert np.isfinite(ds["max_pointing_error"].values[ok]).all()
    assert not ds["captured"].values[~ok].any()
    # Captured iff the final libration stays under the threshold.
    amp = ds["final_libration_amplitude"].values[ok]
    np.testing.assert_array_equal(ds["captured"].values[ok], amp < 0.5)


def test_reproducible_in_any_chunking_in_process(inprocess):
    _, runs = inprocess
    ref = runs[7]
    for chunk in CHUNKS:
        _bitwise(runs[chunk], ref, PARAMS + ("result", "captured", "failure"))
        _same(runs[chunk], ref, SUMMARY_FLOATS + SERIES)


def test_reproducible_on_a_cluster_of_threads(inprocess, tmp_path):
    """A study through Dask's client and scheduler, on two worker threads of this process (the
    compiled chunk is this process's): the very same bits as in process."""
    distributed = pytest.importorskip("distributed")
    _, runs = inprocess
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None
        ) as c,
        distributed.Client(c) as client,
    ):
        ds = fs.monte_carlo(_cfg(chunk=7), tmp_path / "t7.zarr", client=client).load()
    assert ds.attrs["complete"] == 1
    _bitwise(ds, runs[7], PARAMS + EXACT + SUMMARY_FLOATS + SERIES)


@pytest.mark.verify
def test_reproducible_on_a_two_worker_cluster(inprocess, cluster, tmp_path):
    """The same chunk program compiled in two other processes: the very same bits. One chunk
    shape shows it (two chunks of 7 over 12 samples, the second padded); the chunkings are
    compared in process (``test_reproducible_in_any_chunking_in_process``)."""
    _, runs = inprocess
    assert len(cluster.scheduler_info()["workers"]) == 2
    ds = fs.monte_carlo(_cfg(chunk=7), tmp_path / "d7.zarr", client=cluster).load()
    assert ds.attrs["complete"] == 1
    _bitwise(ds, runs[7], PARAMS + EXACT + SUMMARY_FLOATS + SERIES)


SHARED = """\
[booms]
modes = 1

[simulation]
orbits = 0.05
saves = 21
rtol = 1e-5
atol = 1e-7
solver = "tsit5"

[montecarlo]
samples = 5
seed = 3
chunk_size = 5
series_saves = 6

[montecarlo.dispersions]
"attitude.rates" = {{ distribution = "normal", mean = 0.0, std = 5e-4 }}
"attitude.modal_q" = {{ distribution = "uniform", low = 0.0, high = [0.5, 0.0, 0.2, 0.0] }}
{orbit}"""


@pytest.mark.parametrize(
    "orbit", ["", '"orbit.true_anomaly" = { distribution = "uniform", low = 0.0, high = 1.0 }\n']
)
def test_models_no_dispersion_touches_are_shared_and_give_the_stacked_results(orbit):
    """A study that disperses only the initial state (and the orbit) passes the satellite (and
    the orbit) to the chunk once instead of stacked per sample; the solutions are those of the
    stacked, per-sample program."""
    from flexsat._interface import _montecarlo as mc
    from flexsat._studies import _montecarlo_kernel as kernel

    text = SHARED.format(orbit=orbit)
    run = mc.prepare(text)
    assert run.shared_models == (True, not orbit)
    assert mc.prepare(_toml()).shared_models == (False, True)
    values = run.settings.draw(run.nominal, np.arange(5))
    models = [mc.dispersed_models(run, {p: v[k] for p, v in values.items()}) for k in range(5)]
    sats, orbits, ics = (kernel.stack(m) for m in zip(*models))
    cfg = run.config
    kw = fs.SolverSettings(cfg.rtol, cfg.atol, cfg.solver, 3000)
    ts = jnp.asarray(run.ts)
    ys, code, steps, _ = kernel.solve_batch(sats, orbits, ics, ts, kw, (False, False))
    assert (np.asarray(code) == 0).all()
    out = mc.run_chunk(text, 0)
    np.testing.assert_array_equal(out["num_steps"], np.asarray(steps))
    err = np.asarray(jnp.arccos(jnp.clip(1.0 - 2.0 * (ys[..., 1] ** 2 + ys[..., 2] ** 2), -1, 1)))
    assert np.ptp(err[:, -1]) > 1e-3  # the samples differ
    # The stacked program's pointing error (the local vertical's tilt, from the quaternion) at
    # the series times, against the shared program's stored series. The two programs round
    # their matrix products differently (one product per sample against one for the chunk),
    # which the adaptive steps carry to ~1e-9 of the solution, far inside the solver's rtol.
    np.testing.assert_allclose(
        out["pointing_error"], err[:, run.series_index], rtol=1e-7, atol=1e-12
    )


MODELS = """\
[booms]
modes = 1
mount_angle = 0.3

[simulation]
orbits = 0.05
saves = 21
rtol = 1e-8
atol = 1e-10
solver = "tsit5"

[thermal]

[control]
rate_gain = 2.0
rate_sensor = "tip"

[montecarlo]
samples = 3
seed = 1
chunk_size = 3
series_saves = 21

[montecarlo.dispersions]
"booms.tip_mass" = { distribution = "uniform", low = 1.0, high = 9.0 }
"orbit.semi_major_axis" = { distribution = "uniform", low = 6.8e6, high = 7.4e6 }
"""


def test_environment_and_control_models_follow_each_samples_satellite_and_orbit():
    """With a dispersed tip mass and orbit, each sample's thermal load (mode slopes from the
    tip-mass ratio) and tip-sensed rate damper (tip slopes, orbital rate) act with its own
    satellite's mode shapes and its own orbit: each sample equals ``simulate`` of that sample
    with the public constructors, and the loads matter (without them the answer differs)."""
    from flexsat._interface import _montecarlo as mc

    run = mc.prepare(MODELS)
    cfg = run.config
    out = mc.run_chunk(MODELS, 0)
    assert (out["result"] == 0).all()
    values = run.settings.draw(run.nominal, np.arange(3))
    duration = float(run.ts[-1])
    differs = []
    for k in range(3):
        sat, orbit, ic = mc.dispersed_models(run, {p: v[k] for p, v in values.items()})
        kw = {"duration_s": duration, "saves": len(run.ts), "rtol": 1e-8, "atol": 1e-10}
        own = fs.simulate(
            sat,
            orbit,
            ic,
            loads=(fs.thermal_bending(sat),),
            torque_law=fs.rate_damping(sat, orbit, 2.0, "tip"),
            solver="tsit5",
            **kw,
        )
        tips = np.linalg.norm(own.tip_deflection, axis=-1).max(axis=-1)
        # Two programs (vmapped chunk and single call) of one tolerance-1e-8 solution.
        np.testing.assert_allclose(out["tip_deflection"][k], tips, rtol=1e-6, atol=1e-9)
        # The configuration's own models (one set for every sample) are the same models.
        configured = fs.simulate(
            sat, orbit, ic, loads=cfg.loads, torque_law=cfg.torque_law, solver="tsit5", **kw
        )
        np.testing.assert_allclose(configured.tip_deflection, own.tip_deflection, rtol=1e-12)
        bare = fs.simulate(sat, orbit, ic, solver="tsit5", **kw)
        tips_bare = np.linalg.norm(bare.tip_deflection, axis=-1).max(axis=-1)
        differs.append(np.max(np.abs(tips_bare - tips)) / np.max(tips))
    assert min(differs) > 1e-3  # the loads and the control law matter in every sample


SPRINGS = """\
[booms]
modes = 1
root_stiffness = [40.0, 60.0]

[simulation]
orbits = 0.05
saves = 21
rtol = 1e-8
atol = 1e-10
solver = "tsit5"

[attitude]
angles = [0.05, 0.0, 0.02]

[montecarlo]
samples = 3
seed = 1
chunk_size = 3
series_saves = 21

[montecarlo.dispersions]
"booms.root_stiffness" = { distribution = "lognormal", median = [40.0, 60.0], sigma = 0.5 }
"booms.root_damping" = { distribution = "uniform", low = 0.0, high = 2.0 }
"""


@pytest.mark.verify
def test_root_springs_can_be_dispersed():
    """Dispersed root springs and dashpots: each sample is the simulation of booms built with
    its drawn k_r and c_r; clamped booms refuse the dispersion."""
    from flexsat._interface import _montecarlo as mc

    out = mc.run_chunk(SPRINGS, 0)
    assert (out["result"] == 0).all()
    cfg = mc.prepare(SPRINGS).config
    kr, cr = out["booms.root_stiffness"], out["booms.root_damping"]
    assert kr.shape == (3, 2) and cr.shape == (3,)
    tips = []
    for k in range(3):
        springs = (jnp.asarray(kr[k]), jnp.asarray(cr[k]))
        sat = eqx.tree_at(
            lambda s: (s.booms.root_stiffness, s.booms.root_damping), cfg.satellite, springs
        )
        kw = {"orbits": 0.05, "saves": 21, "rtol": 1e-8, "atol": 1e-10, "solver": "tsit5"}
        traj = fs.simulate(sat, cfg.orbit, cfg.initial, **kw)
        tips.append(np.linalg.norm(traj.tip_deflection, axis=-1).max(axis=-1))
    # Two programs (vmapped chunk and single call) of one tolerance-1e-8 solution.
    np.testing.assert_allclose(out["tip_deflection"], np.array(tips), rtol=1e-6, atol=1e-12)
    assert np.ptp(out["max_tip_deflection"]) > 0.02 * out["max_tip_deflection"].mean()  # 8%
    clamped = SPRINGS.replace("root_stiffness = [40.0, 60.0]\n", "")
    with pytest.raises(ValueError, match="clamped; give booms.root_stiffness"):
        mc.prepare(clamped)


def test_shape_mismatch_is_reported(tmp_path):
    cfg = parse_config(
        {
            "montecarlo": {
                "dispersions": {
                    "attitude.rates": {"distribution": "normal", "mean": [0.0, 0.0], "std": 1.0}
                }
            }
        }
    )
    with pytest.raises(ValueError, match="attitude.rates.mean"):
        fs.monte_carlo(cfg, tmp_path / "x.zarr")


def test_crash_between_data_and_mark_is_recomputed(inprocess, tmp_path):
    """A chunk whose data were (partly) written but not marked done is recomputed."""
    _, runs = inprocess
    store = tmp_path / "s.zarr"
    fs.monte_carlo(_cfg(chunk=7), store)
    os.remove(store / "_progress" / "chunk_000001")
    import zarr

    g = zarr.open_group(store, mode="r+")
    g["max_pointing_error"][7:] = 123.0  # a half-written chunk
    g["pointing_error"][7:9] = -1.0
    assert fs.open_monte_carlo(store).attrs["complete"] == 0
    ds = fs.monte_carlo(_cfg(chunk=7), store).load()
    _bitwise(ds, runs[7], PARAMS + EXACT + SUMMARY_FLOATS + SERIES)
    with pytest.raises(ValueError, match="different configuration"):
        fs.monte_carlo(_cfg(chunk=1), store)


def _cli(*args, **kw):
    return subprocess.Popen(
        [sys.executable, "-m", "flexsat", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kw,
    )


@pytest.mark.verify
def test_kill_9_then_resume_equals_an_uninterrupted_run(inprocess, tmp_path):
    """SIGKILL a CLI run mid-way; the same command resumes; the store equals a clean run's."""
    samples = 40
    path = tmp_path / "k.toml"
    path.write_text(_toml(samples=samples, chunk=1))
    store = tmp_path / "k.zarr"
    args = ("montecarlo", str(path), "--out", str(store), "--no-progress")
    proc = _cli(*args)
    progress = store / "_progress"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if progress.is_dir() and len(list(progress.glob("chunk_*"))) >= 3:
            break
        time.sleep(0.002)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL, proc.stderr.read()
    done = len(list(progress.glob("chunk_*")))
    assert 3 <= done < samples, done
    assert fs.open_monte_carlo(store).attrs["complete"] == 0

    proc = _cli(*args)
    out, err = proc.communicate(timeout=180)
    assert proc.returncode == 0, err
    assert f"{samples} of {samples} done" in out
    resumed = fs.open_monte_carlo(store).load()
    assert resumed.attrs["complete"] == 1

    clean = fs.monte_carlo(_cfg(samples=samples, chunk=1), tmp_path / "clean.zarr").load()
    _bitwise(resumed, clean, PARAMS + EXACT + SUMMARY_FLOATS + SERIES)
    # and the first 12 samples are those of the 12-sample study
    first = resumed.isel(sample=slice(0, N))
    _bitwise(first, inprocess[1][1], PARAMS + EXACT[:-1] + SUMMARY_FLOATS + SERIES)


def test_report_cli(inprocess, tmp_path, capsys):
    root, runs = inprocess
    store = root / "c7.zarr"
    plot = tmp_path / "r.png"
    assert main(["report", str(store), "--plot", str(plot)]) == 0
    out = capsys.readouterr().out
    ds = runs[7]
    n_cap = int(ds["captured"].values.sum())
    assert f"captured     {n_cap} of {N}" in out
    assert "max_tip_deflection" in out and "p95" in out
    assert plot.stat().st_size > 10_000
    assert main(["report", str(store), "--json", "--no-plot"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["failed"] == int((ds["result"].values != 0).sum())
    ok = ds["result"].values == 0
    mpe = np.degrees(ds["max_pointing_error"].values[ok])
    np.testing.assert_allclose(
        summary["statistics"]["max_pointing_error"]["p50"], np.median(mpe), rtol=1e-12
    )
    assert main(["report", str(tmp_path / "none.zarr")]) == 2
    assert "not found" in capsys.readouterr().err


def test_cli_errors(tmp_path, capsys):
    path = tmp_path / "c.toml"
    path.write_text("[booms]\nmodes = 1\n")
    assert main(["montecarlo", str(path), "--out", str(tmp_path / "s.zarr")]) == 2
    assert "[montecarlo] table" in capsys.readouterr().err
    path.write_text(_toml())
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "file").write_text("x")
    assert main(["montecarlo", str(path), "--out", str(tmp_path / "junk")]) == 2
    assert "not a flexsat Monte Carlo store" in capsys.readouterr().err


OPTIONS = """\
[booms]
modes = 1
mount_angle = 0.3

[simulation]
orbits = 0.05
saves = 21
rtol = 1e-8
atol = 1e-10
solver = "tsit5"

{option}

[montecarlo]
samples = 2
seed = 4
chunk_size = 2
series_saves = 21

[montecarlo.dispersions]
"booms.tip_mass" = {{ distribution = "uniform", low = 1.0, high = 9.0 }}
"orbit.semi_major_axis" = {{ distribution = "uniform", low = 6.8e6, high = 7.4e6 }}
"attitude.rates" = {{ distribution = "normal", mean = 0.0, std = 5e-4 }}
"""

# Each option as a [table] and as the public constructor of the same model. The drag density
# is that of ~400 km (1e-11 kg/m^3 rather than the default 800 km band's 1e-14) and the B-dot
# gain large, so that 0.05 orbits show each far above the two programs' ~1e-7 disagreement.
OPTION_CASES = {
    "aero": (
        "[aero]\nreference_density = 1e-11\ndrag_coefficient = 2.4",
        lambda: {
            "loads": (
                fs.aero_load(
                    atmosphere=fs.ExponentialAtmosphere(1e-11, 800e3, 124.64e3),
                    drag_coefficient=2.4,
                ),
            )
        },
    ),
    "magnetic_damper": (
        "[control]\nbdot_gain = 1e9\nmax_dipole = 20.0",
        lambda: {"torque_law": fs.MagneticDamper(1e9, field=fs.TiltedDipole(), max_dipole=20.0)},
    ),
    "bias_wheel": (
        "[control]\nwheel_momentum = 5.0",
        lambda: {"torque_law": fs.BiasWheel(5.0)},
    ),
}


def _summaries_of(traj):
    """The study's summaries from a trajectory, by their definitions (along-track: the x3 axis's
    tilt from the local vertical; the largest tip displacement of either boom)."""
    c = np.asarray(traj.dcm)
    err = np.arctan2(np.hypot(c[:, 2, 0], c[:, 2, 1]), c[:, 2, 2])
    defl = np.linalg.norm(np.asarray(traj.tip_deflection), axis=-1).max(axis=-1)
    return {
        "pointing_error": err,
        "tip_deflection": defl,
        "max_pointing_error": err.max(),
        "rms_pointing_error": np.sqrt(np.mean(err**2)),
        "max_tip_deflection": defl.max(),
    }


@pytest.mark.verify
@pytest.mark.parametrize("case", list(OPTION_CASES))
def test_environment_and_control_options_inside_a_study(case, tmp_path):
    """A study with [aero], the magnetic B-dot damper or the bias wheel: each sample (its drawn
    tip mass, orbit and rates from ``draw_samples``) equals ``simulate`` of that sample with the
    model built by its public constructor, and the option changes the result (the same samples
    without it differ)."""
    table, build = OPTION_CASES[case]
    text = OPTIONS.format(option=table)
    ds = fs.monte_carlo(parse_config(tomllib.loads(text)), tmp_path / "o.zarr").load()
    assert ds.attrs["complete"] == 1 and (ds["result"].values == 0).all()
    drawn = fs.draw_samples(text, np.arange(2))
    np.testing.assert_array_equal(drawn["booms.tip_mass"], ds["booms.tip_mass"].values)
    cfg = parse_config(tomllib.loads(text))  # the nominal models (n = 1, g = 0.3)
    kw = {"duration_s": float(ds["time"][-1]), "saves": 21, "rtol": 1e-8, "atol": 1e-10}
    changed = []
    for k in range(2):
        sat = eqx.tree_at(
            lambda s: s.booms.tip_mass, cfg.satellite, jnp.asarray(drawn["booms.tip_mass"][k])
        )
        orbit = eqx.tree_at(
            lambda o: o.semi_major_axis, cfg.orbit, jnp.asarray(drawn["orbit.semi_major_axis"][k])
        )
        ic = eqx.tree_at(lambda i: i.rates, cfg.initial, jnp.asarray(drawn["attitude.rates"][k]))
        own = _summaries_of(fs.simulate(sat, orbit, ic, solver="tsit5", **build(), **kw))
        for name, value in own.items():
            # Two programs (vmapped chunk and single call) of one tolerance-1e-8 solution.
            np.testing.assert_allclose(
                ds[name].values[k], value, rtol=1e-6, atol=1e-10, err_msg=f"{name}[{k}]"
            )
        bare = _summaries_of(fs.simulate(sat, orbit, ic, solver="tsit5", **kw))
        changed.append(np.max(np.abs(bare["pointing_error"] - own["pointing_error"])))
    assert min(changed) > 1e-5  # rad: the option acts, 100 x the programs' disagreement


@pytest.mark.verify
def test_killed_worker_and_client_then_resume_on_the_cluster(cluster, tmp_path):
    """A Dask run (the CLI as the client of the two-worker cluster) loses a worker process to
    SIGKILL mid-run, goes on on the other, and is then itself SIGKILLed; the study resumed on the
    cluster ends with the very bits of an uninterrupted in-process run."""
    samples = 40
    path = tmp_path / "w.toml"
    path.write_text(_toml(samples=samples, chunk=1))
    store = tmp_path / "w.zarr"
    progress = store / "_progress"

    def done():
        return len(list(progress.glob("chunk_*"))) if progress.is_dir() else 0

    def wait_for(n, proc):
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline and proc.poll() is None and done() < n:
            time.sleep(0.002)
        return done()

    pids = cluster.run(os.getpid)  # {worker address: process id}
    address = cluster.scheduler.address
    proc = _cli(
        "montecarlo", str(path), "--out", str(store), "--no-progress", "--scheduler", address
    )
    at_kill = wait_for(3, proc)
    victim = sorted(pids.values())[0]
    os.kill(victim, signal.SIGKILL)  # a worker of this test's own cluster
    after = wait_for(at_kill + 2, proc)  # the run goes on without it
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL, proc.stderr.read()
    interrupted = done()
    assert 3 <= at_kill < after <= interrupted < samples, (at_kill, after, interrupted)
    assert fs.open_monte_carlo(store).attrs["complete"] == 0

    # The nanny restarts the killed worker; wait for both, then resume on the cluster.
    cluster.wait_for_workers(2, timeout=120)
    assert victim not in cluster.run(os.getpid).values()
    resumed = fs.monte_carlo(_cfg(samples=samples, chunk=1), store, client=cluster).load()
    assert resumed.attrs["complete"] == 1
    clean = fs.monte_carlo(_cfg(samples=samples, chunk=1), tmp_path / "clean.zarr").load()
    _bitwise(resumed, clean, PARAMS + EXACT + SUMMARY_FLOATS + SERIES)


def test_progress_lines_count_samples_and_a_resumed_run_starts_from_its_done_chunks(
    inprocess, tmp_path
):
    """``progress=callable``: one line per chunk with the samples done and failed (the common
    progress mechanism, ``_numerics/_progress``); a resumed run starts from what is done."""
    _, runs = inprocess
    store, n = tmp_path / "p.zarr", int(runs[7].sizes["sample"])
    lines: list[str] = []
    fs.monte_carlo(_cfg(chunk=7), store, progress=lines.append)
    done = [line for line in lines if " of " in line and "samples" in line]
    assert len(done) == -(-n // 7), lines  # one per chunk
    failed = int(np.count_nonzero(runs[7]["result"].values != 0))
    assert done[-1].startswith(f"flexsat: monte carlo {n} of {n} samples, {failed} failed"), lines
    os.remove(store / "_progress" / "chunk_000001")
    lines.clear()
    fs.monte_carlo(_cfg(chunk=7), store, progress=lines.append)
    assert any(f"of {n} samples done before" in line for line in lines), lines
    assert lines[-1].startswith(f"flexsat: monte carlo {n} of {n} samples"), lines


def _pointing_error_from_angles(pitch, yaw, roll):
    """The tilt of body x3 from the local vertical (along-track nominal), from the 2-3-1 angles
    as docs/model.md defines them: C = R1(roll) R3(yaw) R2(pitch), passive rotations."""

    def r(axis, a):
        c, s = np.cos(a), np.sin(a)
        i, j = (axis + 1) % 3, (axis + 2) % 3  # cyclic: R_i v = (v_i, c v_j + s v_k, ...)
        m = np.zeros((a.size, 3, 3))
        m[:, axis, axis] = 1.0
        m[:, i, i] = m[:, j, j] = c
        m[:, i, j], m[:, j, i] = s, -s
        return m

    dcm = r(0, roll) @ r(2, yaw) @ r(1, pitch)
    row = dcm[:, 2, :]  # body x3 in orbital axes
    return np.arctan2(np.hypot(row[:, 0], row[:, 1]), row[:, 2])


def test_final_amplitude_and_capture_recomputed_from_each_samples_angles(inprocess, tmp_path):
    """``final_libration_amplitude`` is the largest pointing error over the last quarter of the
    run (``final_window`` 0.25) and ``captured`` = success and that amplitude below
    ``capture_threshold``: both recomputed here with numpy from the pitch, yaw and roll saved by
    ``simulate`` of each successful sample's own model (its drawn values, read from the store).
    The threshold is then set between the samples' amplitudes, so that the flag has both values."""
    _, runs = inprocess
    ds = runs[7]
    ok = np.flatnonzero(ds["result"].values == 0)
    base = tomllib.loads(_toml().split("[montecarlo]")[0])
    cfg0 = _cfg()
    amplitudes = {}
    for i in ok:
        table = {k: dict(v) for k, v in base.items()}
        for name in PARAMS:
            section, key = name.split(".")
            table.setdefault(section, {})[key] = np.asarray(ds[name].values[i]).tolist()
        cfg = parse_config(table)
        run = fs.simulate(cfg.satellite, cfg.orbit, cfg.initial, orbits=cfg.orbits,
                          saves=cfg.saves, settings=cfg.settings)  # fmt: skip
        t = np.asarray(run.time)
        err = _pointing_error_from_angles(np.asarray(run.pitch), np.asarray(run.yaw),
                                          np.asarray(run.roll))  # fmt: skip
        window = t >= 0.75 * t[-1] * (1 - 1e-12)
        assert window.sum() == 6  # saves 15..20 of 21
        amplitudes[i] = err[window].max()
    amp = np.array([amplitudes[i] for i in ok])
    # The same solver and tolerances, a chunk of seven against one run: roundoff apart.
    np.testing.assert_allclose(ds["final_libration_amplitude"].values[ok], amp, rtol=1e-8)
    assert cfg0.montecarlo.capture_threshold == 0.5
    np.testing.assert_array_equal(ds["captured"].values[ok], amp < 0.5)
    # A threshold between the amplitudes: the same chunks, now captured or not.
    # (Midway between two of them, far from either: no roundoff decides a sample's flag.)
    threshold = float(np.mean(np.sort(amp)[len(amp) // 2 - 1 : len(amp) // 2 + 1]))
    text = _toml().replace("series_saves = 6", f"series_saves = 6\ncapture_threshold = {threshold}")
    again = fs.monte_carlo(parse_config(tomllib.loads(text)), tmp_path / "t.zarr").load()
    captured = again["captured"].values
    np.testing.assert_array_equal(captured[ok], amp < threshold)
    assert captured[ok].any() and not captured[ok].all()
    assert not captured[ds["result"].values != 0].any()


@pytest.mark.verify
def test_cli_samples_chunk_size_and_workers_reach_the_store(inprocess, tmp_path, monkeypatch,
                                                            capsys):  # fmt: skip
    """``--samples 12 --chunk-size 7 --workers 2`` over a configuration of 3000 samples in chunks
    of 64: the store holds 12 samples in Zarr chunks of 7 (two chunks), computed on a local
    cluster of two worker processes (``monte_carlo(workers=2)``), with the values of the
    in-process run of that study."""
    import contextlib

    from flexsat._interface._montecarlo import _run

    seen = []
    real = _run.dask_client

    @contextlib.contextmanager
    def spy(scheduler=None, workers=None):
        with real(scheduler, workers) as client:
            seen.append((workers, len(client.scheduler_info()["workers"])))
            yield client

    monkeypatch.setattr(_run, "dask_client", spy)
    path, store = tmp_path / "mc.toml", tmp_path / "s.zarr"
    path.write_text(_toml(samples=3000, chunk=64))
    argv = ["--quiet", "montecarlo", str(path), "--out", str(store), "--no-progress",
            "--samples", "12", "--chunk-size", "7", "--workers", "2"]  # fmt: skip
    assert main(argv) == 0
    assert seen == [(2, 2)]
    ds = fs.open_monte_carlo(store)
    assert ds.sizes["sample"] == N and ds.attrs["samples"] == N
    assert ds.attrs["n_chunks"] == 2 and ds.attrs["chunks_done"] == 2
    zarr = pytest.importorskip("zarr")
    group = zarr.open_group(str(store), mode="r")
    assert group["max_pointing_error"].chunks == (7,)
    assert group["pointing_error"].chunks[0] == 7
    ref = inprocess[1][7]
    _bitwise(ds, ref, PARAMS + ("result", "captured", "failure"))
    _same(ds, ref, SUMMARY_FLOATS)
