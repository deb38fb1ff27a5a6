"""Output files users combine: the results NetCDF's CF attributes, UTC epoch, inertial state and
attitude; the comparison plot of several runs; the figures' units, residuals and unwrapping.

No integration runs here: the trajectories are synthetic (``fs.Trajectory`` built from arrays),
so every test takes about a second.
"""

import tomllib

import h5netcdf
import numpy as np
import pytest
import xarray as xr
from helpers import default_like

import flexsat as fs
from flexsat._physics._attitude import quat_from_dcm
from flexsat.cli import main
from flexsat.config import DEFAULT_TOML, parse_config
from flexsat.io import load_results, save_results, trajectory_to_dataset

MU = 3.986004418e14


def _rotation(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def _trajectory(orbit, n_t=7, duration=600.0, config_toml="", pitch=None, seed=0):
    """A synthetic trajectory: attitude C(t) = a tumbling rotation, the rest zero."""
    rng = np.random.default_rng(seed)
    time = np.linspace(0.0, duration, n_t)
    axis = rng.normal(size=3)
    dcm = np.stack([_rotation(axis, 0.3 + 0.01 * t) for t in time])
    quat = np.array([quat_from_dcm(c) for c in dcm])
    n = float(orbit.mean_motion)
    nu = float(orbit.true_anomaly) + n * time  # any increasing anomaly will do
    tips = np.zeros((n_t, 2, 3))
    return fs.Trajectory(
        time=time,
        quaternion=quat,
        dcm=dcm,
        pitch=np.zeros(n_t) if pitch is None else pitch,
        yaw=np.zeros(n_t),
        roll=np.zeros(n_t),
        omega=np.zeros((n_t, 3)),
        modal_q=np.zeros((n_t, 4)),
        modal_qdot=np.zeros((n_t, 4)),
        tip_position=tips,
        tip_deflection=tips,
        jacobi=np.full(n_t, np.nan),
        true_anomaly=nu,
        aux=np.zeros((n_t, 0)),
        num_steps=3,
        rtol=1e-8,
        atol=1e-9,
        solver="tsit5",
        max_steps=1000,
        satellite=default_like(n_modes=1),
        orbit=orbit,
        initial=fs.InitialConditions(),
        config_toml=config_toml,
    )


ORBIT = fs.Orbit(
    semi_major_axis=7.6e6,
    eccentricity=0.12,
    true_anomaly=0.4,
    inclination=1.1,
    raan=0.7,
    arg_perigee=2.0,
)


def test_inertial_position_velocity_obey_kepler():
    """position_eci, velocity_eci against facts of the Kepler orbit: the radius p / (1 + e cos
    nu), vis-viva |v|^2 = mu (2 / r - 1 / a), the angular momentum r x v = sqrt(mu p) times the
    orbit normal of (i, RAAN), and the perigee direction of (RAAN, i, argp)."""
    ds = trajectory_to_dataset(_trajectory(ORBIT))
    r = ds["position_eci"].values
    v = ds["velocity_eci"].values
    nu = ds["true_anomaly"].values
    a, e, i, raan, argp = 7.6e6, 0.12, 1.1, 0.7, 2.0
    p = a * (1 - e**2)
    rn = np.linalg.norm(r, axis=1)
    # Closed forms of the orbit, independent of the code: tolerances are float64 rounding.
    np.testing.assert_allclose(rn, p / (1 + e * np.cos(nu)), rtol=1e-12)
    np.testing.assert_allclose(np.sum(v**2, axis=1), MU * (2 / rn - 1 / a), rtol=1e-12)
    h = np.cross(r, v)
    normal = np.array([np.sin(i) * np.sin(raan), -np.sin(i) * np.cos(raan), np.cos(i)])
    np.testing.assert_allclose(h, np.sqrt(MU * p) * np.broadcast_to(normal, h.shape), rtol=1e-10)
    # the argument of latitude u = argp + nu: r / |r| = (cos u cos O - sin u sin O cos i, ...)
    u = argp + nu
    direction = np.stack(
        [
            np.cos(u) * np.cos(raan) - np.sin(u) * np.sin(raan) * np.cos(i),
            np.cos(u) * np.sin(raan) + np.sin(u) * np.cos(raan) * np.cos(i),
            np.sin(u) * np.sin(i),
        ],
        axis=1,
    )
    np.testing.assert_allclose(r / rn[:, None], direction, atol=1e-12)
    assert "perifocal" in ds.attrs["inertial_frame"] and ds["position_eci"].attrs["units"] == "m"


def _rotate(q, v):
    """The active rotation of v by the unit quaternion q (scalar first): q (0, v) q*."""
    q0, qv = q[0], np.asarray(q[1:])
    return v + 2 * q0 * np.cross(qv, v) + 2 * np.cross(qv, np.cross(qv, v))


def test_inertial_quaternion_is_body_relative_to_eci():
    """Rotating a body axis by quaternion_eci gives that axis in ECI components, which is also
    the orbital frame's axes (z1 along track, z2 normal, z3 radial in ECI, from r and v) applied
    to the body axis's orbital components (row i of C)."""
    ds = trajectory_to_dataset(_trajectory(ORBIT))
    q = ds["quaternion_eci"].values
    dcm = ds["dcm"].values  # C[i, j] = x_i . z_j
    r, v = ds["position_eci"].values, ds["velocity_eci"].values
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    for k in range(len(q)):
        z3 = r[k] / np.linalg.norm(r[k])
        z2 = np.cross(r[k], v[k])
        z2 /= np.linalg.norm(z2)
        z1 = np.cross(z2, z3)
        z = np.stack([z1, z2, z3], axis=1)  # columns: orbital axes in ECI
        for axis in range(3):
            e_body = np.eye(3)[axis]
            expected = z @ dcm[k][axis]  # x_axis in ECI components
            np.testing.assert_allclose(_rotate(q[k], e_body), expected, atol=1e-12)
    # scalar first, continuous in sign along the run
    assert list(ds["quaternion_component"].values) == ["q0", "q1", "q2", "q3"]
    assert np.all(np.sum(q[1:] * q[:-1], axis=1) > 0)


def test_quaternions_of_a_stack_of_matrices_are_each_matrix_s():
    """``quat_from_dcm`` of a stack (T, 3, 3) is, bit for bit, the quaternion of each matrix
    alone, in all four of Shepperd's branches (the largest of q0..q3 taken from the diagonal:
    half-turns about each axis and random rotations), and each rotates vectors as its matrix."""
    rng = np.random.default_rng(3)
    mats = [_rotation(rng.normal(size=3), a) for a in rng.uniform(0, 2 * np.pi, 40)]
    mats += [np.eye(3)] + [_rotation(np.eye(3)[k], np.pi - 1e-3) for k in range(3)]
    stack = np.stack(mats)
    quats = quat_from_dcm(stack)
    assert quats.shape == (len(mats), 4)
    assert quat_from_dcm(stack.reshape(2, -1, 3, 3)).shape == (2, len(mats) // 2, 4)
    branches = set()
    for c, q in zip(stack, quats, strict=True):
        np.testing.assert_array_equal(q, quat_from_dcm(c))
        branches.add(int(np.argmax(np.abs(q))))
        assert q[0] >= 0 and abs(np.linalg.norm(q) - 1) < 1e-14
        for axis in range(3):  # C[i, j] = x_i . z_j: q turns the body axis e_i into row i
            np.testing.assert_allclose(_rotate(q, np.eye(3)[axis]), c[axis], atol=1e-13)
    assert branches == {0, 1, 2, 3}


def test_the_dataset_adds_little_to_the_trajectory_and_the_file_at_most_its_size():
    """Memory proportional to the output: building the results dataset of a 20,000-save
    trajectory allocates (numpy, ``tracemalloc``) under 3/4 of the file's size beyond the
    trajectory (its inertial variables; no per-save objects), and rendering the file adds the
    file's own size and little more."""
    import tracemalloc

    from flexsat._interface._io import _netcdf_bytes

    traj = _trajectory(ORBIT, n_t=20_000)
    size = len(_netcdf_bytes(trajectory_to_dataset(traj)))
    tracemalloc.start()
    try:
        ds = trajectory_to_dataset(traj)
        building = tracemalloc.get_traced_memory()[1]
        tracemalloc.reset_peak()
        held = tracemalloc.get_traced_memory()[0]
        data = _netcdf_bytes(ds)
        rendering = tracemalloc.get_traced_memory()[1] - held
    finally:
        tracemalloc.stop()
    assert len(data) == size
    assert building < 0.75 * size, (building, size)
    assert rendering < 1.15 * size, (rendering, size)


def test_cf_attributes_and_utc_epoch(tmp_path):
    """CF-1.10: Conventions, long_name on every variable, units on every numeric one; with
    [orbit] epoch, time_utc written as CF time 'seconds since EPOCH' and read back as UTC."""
    raw = tomllib.loads(DEFAULT_TOML)
    raw["orbit"]["epoch"] = "2026-03-20T12:00:00Z"
    cfg = parse_config(raw)
    assert str(cfg.epoch) == "2026-03-20 12:00:00+00:00"
    ds = trajectory_to_dataset(_trajectory(ORBIT, config_toml=cfg.to_toml()))
    path = tmp_path / "r.nc"
    save_results(ds, path)
    back = load_results(path)
    assert back.attrs["Conventions"] == "CF-1.10" and back.attrs["epoch"] == "2026-03-20T12:00:00Z"
    for name, var in back.variables.items():
        assert var.attrs.get("long_name"), name
        if var.dtype.kind in "iuf":
            assert "units" in var.attrs, name
    # time_utc = epoch + time, to the nanosecond
    expected = np.datetime64("2026-03-20T12:00:00", "ns") + (
        back["time"].values * 1e9
    ).round().astype("timedelta64[ns]")
    np.testing.assert_array_equal(back["time_utc"].values, expected)
    assert back["time_utc"].attrs["standard_name"] == "time"
    with h5netcdf.File(path, "r") as f:  # the file itself holds CF time
        assert (
            f.variables["time_utc"].attrs["units"].startswith("seconds since 2026-03-20T12:00:00")
        )
        np.testing.assert_allclose(f.variables["time_utc"][:], back["time"].values, rtol=1e-15)
        assert f.attrs["Conventions"] == "CF-1.10"
    xr.testing.assert_identical(back, load_results(path))
    # no epoch, no time_utc
    plain = trajectory_to_dataset(_trajectory(ORBIT))
    assert "time_utc" not in plain.variables and "epoch" not in plain.attrs


@pytest.mark.parametrize(
    "epoch, text",
    [
        ("tomorrow", "not an ISO 8601"),
        ("2026-03-20T12:00:00+02:00", "must be in UTC"),
        ("2026-03-20T12:00:00", "must be in UTC"),
        (20260320, "must be a string"),
    ],
)
def test_bad_epoch_is_one_line_naming_the_field(epoch, text):
    raw = tomllib.loads(DEFAULT_TOML)
    raw["orbit"]["epoch"] = epoch
    with pytest.raises(ValueError, match="orbit.epoch") as err:
        parse_config(raw)
    assert text in str(err.value) and "\n" not in str(err.value)


def _write_run(path, duration=600.0, n_t=7, pitch=None, seed=0):
    ds = trajectory_to_dataset(
        _trajectory(fs.Orbit(), n_t=n_t, duration=duration, pitch=pitch, seed=seed)
    )
    save_results(ds, path)
    return ds


def test_plot_compares_runs_on_a_common_grid(tmp_path, capsys):
    """`flexsat plot a.nc b.nc`: one figure; the difference panel holds b - a (deg); runs saved
    at other times are refused unless --interpolate."""
    from flexsat.plots import runs_figure

    t = np.linspace(0.0, 600.0, 7)
    a = _write_run(tmp_path / "a.nc", pitch=0.01 * np.sin(t / 100))
    b = _write_run(tmp_path / "b.nc", pitch=0.02 * np.sin(t / 100) + 0.003)
    out = tmp_path / "cmp.png"
    assert main(["plot", str(tmp_path / "a.nc"), str(tmp_path / "b.nc"), "--out", str(out)]) == 0
    assert out.read_bytes()[:4] == b"\x89PNG" and str(out) in capsys.readouterr().out
    fig = runs_figure({"a": load_results(tmp_path / "a.nc"), "b": load_results(tmp_path / "b.nc")})
    diff = fig.axes[1]  # row 0, right column: pitch of b - a
    assert diff.get_ylabel() == "pitch - a (deg)"
    (line,) = diff.get_lines()
    expected = np.degrees(b["pitch"].values - a["pitch"].values)
    np.testing.assert_allclose(line.get_ydata(), expected, rtol=1e-12, atol=1e-15)
    assert [x.get_label() for x in fig.axes[0].get_lines()] == ["a", "b"]

    _write_run(tmp_path / "c.nc", duration=500.0, n_t=11)
    argv = ["plot", str(tmp_path / "a.nc"), str(tmp_path / "c.nc"), "--out", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("flexsat: error: time grids differ") and "--interpolate" in err
    assert main([*argv, "--interpolate"]) == 0


def test_trajectory_plot_unwraps_a_tumbling_pitch():
    """A pitch that runs through +-180 deg is drawn continuous (np.unwrap), and says so."""
    from flexsat.plots import trajectory_figure

    t = np.linspace(0.0, 600.0, 61)
    wrapped = np.angle(np.exp(1j * (0.02 * t)))  # 0 .. 12 rad, wrapped to (-pi, pi]
    ds = trajectory_to_dataset(_trajectory(fs.Orbit(), n_t=61, pitch=wrapped))
    fig = trajectory_figure(ds)
    ax = fig.axes[0]
    pitch = next(line for line in ax.get_lines() if line.get_label() == "pitch")
    y = np.asarray(pitch.get_ydata())
    np.testing.assert_allclose(y, np.degrees(0.02 * t), atol=1e-9)
    assert np.max(np.abs(np.diff(y))) < 90.0
    assert "unwrapped" in ax.get_ylabel()


def test_fit_figure_has_residuals_units_and_distinct_curves():
    """plot_fit: a residual panel (data - fit) under each variable, units on every y axis, the
    guess and the fit drawn differently, the data as markers."""
    from flexsat._studies._fit import Observations
    from flexsat.plots import fit_figure

    t = np.linspace(0.0, 100.0, 11)
    data = 0.01 * np.sin(t / 10)
    obs = Observations(t, {"pitch": data}, {"pitch": np.ones_like(t)})
    times = np.linspace(0.0, 100.0, 51)
    curves = {"initial guess": {"pitch": 0.012 * np.sin(times / 10)}, "fit": {"pitch": 0.0 * times}}
    fig = fit_figure(obs, curves, times, fit_at_data={"pitch": 0.0 * t})
    top, bottom = fig.axes
    assert top.get_ylabel() == "pitch (deg)" and bottom.get_ylabel() == "data - fit (deg)"
    assert bottom.get_xlabel() == "time (s)"
    styles = {x.get_label(): (x.get_linestyle(), x.get_color()) for x in top.get_lines()}
    assert styles["initial guess"] != styles["fit"] and styles["data"][0] == "None"
    (resid,) = [x for x in bottom.get_lines() if len(x.get_xdata()) == len(t)]
    np.testing.assert_allclose(resid.get_ydata(), np.degrees(data), rtol=1e-12)
