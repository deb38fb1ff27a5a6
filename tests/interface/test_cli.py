"""The command line, in process (``main([...])``) and as a program (``python -m flexsat``).

Also the ``flexsat`` console script. One short simulation (0.05 orbits, 21 saves, n = 1) runs
once per module, in a subprocess; the tests read its results file back. Each compile costs ~10 s,
so the in-process runs are few.
"""

import json
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import flexsat as fs
from flexsat.cli import main
from flexsat.config import DEFAULT_TOML, load_config, parse_config
from flexsat.io import load_results
from helpers import SHORT_TOML


# name: (dims, units)
VARIABLES = {
    "time": (("time",), "s"),
    "quaternion": (("time", "quaternion_component"), "1"),
    "dcm": (("time", "body_axis", "orbital_axis"), "1"),
    "pitch": (("time",), "rad"),
    "yaw": (("time",), "rad"),
    "roll": (("time",), "rad"),
    "omega": (("time", "body_axis"), "rad/s"),
    "modal_q": (("time", "modal"), "m"),
    "modal_qdot": (("time", "modal"), "m/s"),
    "tip_position": (("time", "boom", "body_axis"), "m"),
    "tip_deflection": (("time", "boom", "body_axis"), "m"),
    "jacobi": (("time",), "J"),
    "true_anomaly": (("time",), "rad"),
    "position_eci": (("time", "eci_axis"), "m"),
    "velocity_eci": (("time", "eci_axis"), "m/s"),
    "quaternion_eci": (("time", "quaternion_component"), "1"),
}


def _run(*args, cwd=None, exe=None):
    cmd = [exe] if exe else [sys.executable, "-m", "flexsat"]
    return subprocess.run(
        [*cmd, *map(str, args)], check=False, capture_output=True, text=True, cwd=cwd, timeout=600
    )


def _one_error_line(stderr: str) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("flexsat: error: "), stderr
    assert "Traceback" not in stderr
    return lines[0]


@pytest.fixture(scope="module")
def short_config(tmp_path_factory):
    path = tmp_path_factory.mktemp("config") / "short.toml"
    path.write_text(SHORT_TOML)
    return path


@pytest.fixture(scope="module")
def short_run(tmp_path_factory, short_config):
    """``python -m flexsat simulate short.toml`` with explicit outputs."""
    out = tmp_path_factory.mktemp("run")
    proc = _run(
        "simulate",
        short_config,
        "--out",
        out / "r.nc",
        "--plot",
        out / "r.png",
        "--no-progress",
        cwd=out,
    )
    return proc, out / "r.nc", out / "r.png"


@pytest.mark.verify
def test_simulate_subprocess(short_run):
    proc, nc, png = short_run
    assert proc.returncode == 0, proc.stderr
    for text in ("duration", "steps", "max |pitch|", "wall time", str(nc), str(png)):
        assert text in proc.stdout
    assert nc.stat().st_size > 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_results_file(short_run, short_config):
    _, nc, _ = short_run
    with xr.open_dataset(nc, engine="h5netcdf") as ds:
        ds = ds.load()
    n_t, big_n = 21, 4
    for name, (dims, units) in VARIABLES.items():
        assert name in ds.variables, name
        assert ds[name].dims == dims, name
        assert ds[name].attrs["units"] == units, name
        assert ds[name].attrs["long_name"], name
    assert ds["modal_q"].shape == (n_t, big_n)
    assert ds["tip_position"].shape == (n_t, 2, 3)
    assert ds["dcm"].shape == (n_t, 3, 3)

    # attributes: the configuration parses back to the one run
    assert ds.attrs["flexsat_version"] == fs.__version__
    assert ds.attrs["Conventions"] == "CF-1.10"
    assert ds.attrs["orientation"] == "along_track"
    assert ds.attrs["created"]
    cfg = parse_config(tomllib.loads(ds.attrs["config_toml"]))
    assert cfg.raw == load_config(short_config).raw
    assert cfg.satellite.n_modes == 1 and cfg.orbits == 0.05

    # a few facts about the contents
    period = float(cfg.orbit.period)
    np.testing.assert_allclose(ds["time"][-1], 0.05 * period, rtol=1e-14)
    # the saved initial attitude is the configured one (tolerance: quaternion round trip)
    np.testing.assert_allclose(
        [ds[k].values[0] for k in ("pitch", "yaw", "roll")], [0.1, 0.02, 0.05], atol=1e-12
    )
    dcm = ds["dcm"].values
    np.testing.assert_allclose(
        dcm @ dcm.transpose(0, 2, 1), np.broadcast_to(np.eye(3), dcm.shape), atol=1e-12
    )
    np.testing.assert_allclose(np.linalg.norm(ds["quaternion"].values, axis=1), 1.0, atol=1e-8)
    undeformed = ds["boom_root"] + float(cfg.satellite.booms.length) * ds["boom_axis"]
    np.testing.assert_allclose(ds["tip_position"] - undeformed, ds["tip_deflection"], atol=1e-12)
    np.testing.assert_array_equal(ds["tip_deflection"].values[0], 0.0)  # undeformed at t = 0
    assert np.all(np.isfinite(ds["jacobi"].values))  # circular orbit: defined

    # load_results gives the same dataset
    xr.testing.assert_identical(load_results(nc), ds)


def test_plot_in_process(short_run, tmp_path, capsys):
    _, nc, _ = short_run
    out = tmp_path / "again.png"
    assert main(["plot", str(nc), "--out", str(out)]) == 0
    assert out.read_bytes()[:4] == b"\x89PNG"
    assert str(out) in capsys.readouterr().out


def test_plot_of_a_results_file_with_no_finite_value_is_refused(short_run, tmp_path, capsys):
    """A results file whose series are all NaN is refused in one line (exit 2, nothing
    written) rather than plotted as a blank figure; one with some NaN still plots."""
    from flexsat.io import load_results, save_results

    _, nc, _ = short_run
    ds = load_results(nc)
    blank = ds.copy()
    for name in ("pitch", "yaw", "roll", "tip_deflection"):
        blank[name] = blank[name] * np.nan
    save_results(blank, tmp_path / "blank.nc")
    assert main(["plot", str(tmp_path / "blank.nc"), "--out", str(tmp_path / "b.png")]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert "blank.nc: pitch, yaw, roll, tip_deflection hold no finite value" in line, line
    assert not (tmp_path / "b.png").exists()
    gappy = ds.copy()
    gappy["pitch"] = gappy["pitch"].where(gappy["time"] > gappy["time"][3])
    save_results(gappy, tmp_path / "gappy.nc")
    assert main(["plot", str(tmp_path / "gappy.nc"), "--out", str(tmp_path / "g.png")]) == 0
    assert (tmp_path / "g.png").read_bytes()[:4] == b"\x89PNG"


def test_modes_json_in_process(short_config, tmp_path, capsys):
    png = tmp_path / "modes.png"
    assert main(["modes", str(short_config), "--json", "--plot", str(png)]) == 0
    captured = capsys.readouterr()
    result = json.loads(captured.out)  # exactly one JSON object
    for key in (
        "frequencies_rad_s",
        "damping_ratios",
        "labels",
        "stable",
        "equilibrium_tip_deflection_m",
    ):
        assert key in result, key
    freq = result["frequencies_rad_s"]
    assert len(freq) == len(result["damping_ratios"]) == len(result["labels"]) == 3 + 4 * 1
    assert freq == sorted(freq) and freq[0] > 0
    assert result["stable"] is True
    assert len(result["equilibrium_tip_deflection_m"]) == 3
    assert "warning" not in captured.err
    assert png.read_bytes()[:4] == b"\x89PNG"
    # the common header, units, and each mode numbered from 1 with its shape
    assert result["schema"] == "flexsat-modes-1" and result["flexsat_version"] == fs.__version__
    assert result["units"]["frequencies_rad_s"] == "rad/s"
    modes = result["modes"]
    assert [m["number"] for m in modes] == list(range(1, 8))
    assert [m["label"] for m in modes] == result["labels"]
    names = {"theta_x1", "theta_x2", "theta_x3", "q_boom1_in_plane_1", "q_boom2_out_of_plane_1"}
    assert names <= set(modes[0]["shape"])
    s = np.array(result["shape_s"])
    assert s[0] == 0.0 and s[-1] == 1.0 and np.all(np.diff(s) > 0)
    for m in modes:
        assert m["kind"] == "oscillatory" and m["frequency_rad_s"] > 0
        # the largest displacement component is scaled to 1 (a real number)
        amp = np.abs([complex(*v) for v in m["shape"].values()])
        np.testing.assert_allclose(amp.max(), 1.0, rtol=1e-12)
        shapes = m["boom_shapes"]
        assert set(shapes) == {f"boom{b}_{p}" for b in (1, 2) for p in ("in_plane", "out_of_plane")}
        assert all(v[0] == 0.0 and len(v) == len(s) for v in shapes.values())  # clamped roots
    # a bending mode moves the booms: its shape along s/L ends at the tip with |phi(1)| > 0
    bend = next(m for m in modes if "bending" in m["label"])
    assert max(abs(v[-1]) for v in bend["boom_shapes"].values()) > 0.1

    # the table form lists the same modes
    assert main(["modes", str(short_config)]) == 0
    table = capsys.readouterr().out
    assert "stable" in table and all(label in table for label in result["labels"])


def test_modes_unstable_warns(tmp_path, capsys):
    # Booms along the track (the radial nominal attitude of a vertical-boom design) are unstable.
    path = tmp_path / "radial.toml"
    path.write_text('[booms]\nmodes = 1\n\n[attitude]\norientation = "radial"\n')
    assert main(["modes", str(path), "--json"]) == 0
    captured = capsys.readouterr()
    result = json.loads(captured.out)
    assert result["stable"] is False
    warning = captured.err.strip().splitlines()
    assert len(warning) == 1 and warning[0].startswith("flexsat: warning: ")
    assert "unstable" in warning[0]
    # The unstable root is real: a growth rate (1/s), not a frequency with damping -1. Rotated
    # by 90 deg about the orbit normal, pitch's gravity-gradient stiffness 3 n^2 (I1 - I3) / I2
    # changes sign: the growth rate is the along-track attitude's pitch frequency (to the
    # booms' flexibility, which differs between the two by ~1e-6).
    (root,) = [m for m in result["modes"] if m["kind"] == "unstable"]
    assert root["frequency_rad_s"] is None and root["damping_ratio"] is None
    assert root["label"] == "pitch"
    np.testing.assert_allclose(root["growth_rate_1_s"], result["max_real_part_rad_s"], rtol=1e-12)
    path_at = tmp_path / "along.toml"
    path_at.write_text("[booms]\nmodes = 1\n")
    assert main(["modes", str(path_at), "--json"]) == 0
    along = json.loads(capsys.readouterr().out)
    pitch = next(m for m in along["modes"] if m["label"] == "pitch")
    np.testing.assert_allclose(root["growth_rate_1_s"], pitch["frequency_rad_s"], rtol=1e-4)
    assert main(["modes", str(path)]) == 0
    table = capsys.readouterr().out
    row = next(line for line in table.splitlines() if "pitch" in line)
    assert "unstable (growth" in row and "1/s" in row and "-1" not in row


def test_modes_closes_the_control_loop(tmp_path, capsys):
    # The [control] law enters the linear analysis: a collocated rate loop is stable, the same
    # gain with the rate sensed at the boom tips destabilizes the antisymmetric bending modes
    # (tests/physics/test_control.py checks the eigenvalues themselves).
    stable = {}
    for sensor in ("hub", "tip"):
        path = tmp_path / f"{sensor}.toml"
        path.write_text(
            f'[booms]\nmodes = 1\n\n[control]\nrate_gain = 2.0\nrate_sensor = "{sensor}"\n'
        )
        assert main(["modes", str(path), "--json"]) == 0
        captured = capsys.readouterr()
        stable[sensor] = json.loads(captured.out)["stable"]
        assert "closed loop" in captured.err
    assert stable == {"hub": True, "tip": False}
    path = tmp_path / "bdot.toml"
    path.write_text("[control]\nbdot_gain = 1.0\n")
    assert main(["modes", str(path)]) == 2
    assert "control.bdot_gain" in capsys.readouterr().err


def test_integration_failure_exit_1(tmp_path, capsys):
    path = tmp_path / "budget.toml"
    path.write_text(SHORT_TOML + "max_steps = 3\n")
    out = tmp_path / "never.nc"
    assert main(["simulate", str(path), "--out", str(out), "--no-plot", "--no-progress"]) == 1
    line = _one_error_line(capsys.readouterr().err)
    assert "simulation.max_steps" in line
    assert not out.exists()


def test_config_default_subprocess():
    proc = _run("config", "--default")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == DEFAULT_TOML
    assert parse_config(tomllib.loads(proc.stdout)).raw == load_config(None).raw


def test_config_of_file_in_process(short_config, capsys):
    assert main(["config", str(short_config)]) == 0
    assert tomllib.loads(capsys.readouterr().out) == load_config(short_config).raw


def test_bad_input_subprocess(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[booms]\nlength = -1.0\n")
    proc = _run("simulate", path, "--out", tmp_path / "x.nc", cwd=tmp_path)
    assert proc.returncode == 2
    line = _one_error_line(proc.stderr)
    assert "booms.length" in line and "> 0" in line
    assert proc.stdout == ""
    assert not (tmp_path / "x.nc").exists()


def test_missing_config_script(tmp_path):
    # The installed console script, where there is one (else python -m flexsat).
    script = shutil.which("flexsat", path=str(Path(sys.executable).parent))
    proc = _run("modes", tmp_path / "missing.toml", exe=script, cwd=tmp_path)
    assert proc.returncode == 2
    assert "missing.toml" in _one_error_line(proc.stderr)


BAD_CLI = {
    "unknown key": ("[booms]\nlenght = 15.0\n", ["booms.lenght", "allowed keys"]),
    "orbits and duration": (
        "[simulation]\norbits = 1.0\nduration = 10.0\n",
        ["simulation.orbits", "simulation.duration"],
    ),
    "perigee": ("[orbit]\neccentricity = 0.5\n", ["orbit.semi_major_axis"]),
    "modes": ("[booms]\nmodes = 0\n", ["booms.modes", ">= 1"]),
    "invalid toml": ("[booms\n", ["invalid TOML"]),
}


@pytest.mark.parametrize("command", ["simulate", "modes", "linearize", "config"])
@pytest.mark.parametrize("text, expected", BAD_CLI.values(), ids=BAD_CLI.keys())
def test_bad_input_in_process(tmp_path, capsys, command, text, expected):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert main([command, str(path)]) == 2
    captured = capsys.readouterr()
    line = _one_error_line(captured.err)
    for t in expected:
        assert t in line, (t, line)
    assert captured.out == ""


def test_missing_files_in_process(tmp_path, capsys):
    assert main(["simulate", str(tmp_path / "none.toml")]) == 2
    assert "none.toml" in _one_error_line(capsys.readouterr().err)
    assert main(["plot", str(tmp_path / "none.nc")]) == 2
    assert "none.nc" in _one_error_line(capsys.readouterr().err)
    # an output folder that does not exist is reported before the run
    assert main(["simulate", "--out", str(tmp_path / "no" / "r.nc")]) == 2
    assert "output folder not found" in _one_error_line(capsys.readouterr().err)
    garbage = tmp_path / "garbage.nc"
    garbage.write_text("not netCDF")
    assert main(["plot", str(garbage)]) == 2
    assert "garbage.nc" in _one_error_line(capsys.readouterr().err)


def test_no_command(capsys):
    assert main([]) == 2
    assert "usage" in capsys.readouterr().err
    assert main(["--version"]) == 0
    assert fs.__version__ in capsys.readouterr().out


def test_dataset_without_config_text(tmp_path):
    """A Trajectory from the library API (no config text): the dataset rebuilds one; an
    elliptic orbit's NaN Jacobi integral survives the file and the plot."""
    from helpers import default_like

    from flexsat.io import save_results, trajectory_to_dataset
    from flexsat.plots import plot_trajectory

    sat = default_like(n_modes=1)
    orbit = fs.Orbit(eccentricity=0.1)
    ic = fs.InitialConditions(angles=[0.1, 0.0, 0.0], q=np.full(4, 1e-3), orientation="radial")
    n_t = 5
    time = np.linspace(0.0, 40.0, n_t)
    tips = np.zeros((n_t, 2, 3))
    traj = fs.Trajectory(
        time=time,
        quaternion=np.tile([1.0, 0, 0, 0], (n_t, 1)),
        dcm=np.tile(np.eye(3), (n_t, 1, 1)),
        pitch=np.zeros(n_t),
        yaw=np.zeros(n_t),
        roll=np.zeros(n_t),
        omega=np.zeros((n_t, 3)),
        modal_q=np.zeros((n_t, 4)),
        modal_qdot=np.zeros((n_t, 4)),
        tip_position=tips,
        tip_deflection=tips,
        jacobi=np.full(n_t, np.nan),
        true_anomaly=np.zeros(n_t),
        aux=np.zeros((n_t, 0)),
        num_steps=7,
        rtol=1e-7,
        atol=1e-9,
        solver="tsit5",
        max_steps=1234,
        satellite=sat,
        orbit=orbit,
        initial=ic,
    )
    ds = trajectory_to_dataset(traj)
    cfg = parse_config(tomllib.loads(ds.attrs["config_toml"]))
    assert cfg.duration_s == 40.0 and cfg.saves == n_t and cfg.orbits is None
    assert (cfg.rtol, cfg.atol, cfg.solver, cfg.max_steps) == (1e-7, 1e-9, "tsit5", 1234)
    assert cfg.orientation == "radial" and float(cfg.orbit.eccentricity) == 0.1
    np.testing.assert_array_equal(cfg.initial.q, 1e-3)
    assert ds.attrs["orientation"] == "radial" and ds.attrs["num_steps"] == 7
    assert list(ds["modal_plane"].values) == ["in-plane", "out-of-plane"] * 2
    path = tmp_path / "api.nc"
    save_results(ds, path)
    back = load_results(path)
    xr.testing.assert_identical(back, ds)
    assert np.all(np.isnan(back["jacobi"].values))
    assert plot_trajectory(back, tmp_path / "api.png").read_bytes()[:4] == b"\x89PNG"


DESIGN_CLI_TOML = """\
[booms]
modes = 1

[orbit]
semi_major_axis = 7.4e6
eccentricity = 0.05

[attitude]
angles = [0.05, 0.02, 0.03]

[simulation]
rtol = 1e-8
atol = 1e-10
solver = "tsit5"

[design]
variables = ["tip_mass"]
objective = "rms_pointing"
orbits = 0.05
saves = 11
mass_budget = 111.0
bounds = { tip_mass = [1.0, 8.0] }
inner_steps = 4
outer_steps = 2
"""


def _png_size(path) -> tuple[int, int]:
    """(width, height) of a PNG file, from its signature and IHDR chunk."""
    import struct

    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR", head
    return struct.unpack(">II", head[16:24])


@pytest.mark.verify  # ~55 s on two cores (design value-and-grad, constraints, simulate compile)
def test_design_cli_success(tmp_path, capsys, monkeypatch):
    """``flexsat design`` on a one-variable table: exit 0; the JSON's objectives are the RMS
    pointing of ``simulate`` at the initial and optimal tip mass (recomputed from pitch, yaw,
    roll); the objective fell; the optimum meets the mass budget computed from the masses. Its
    default figures (no --plot given) are written, whole PNGs of a figure's size."""
    monkeypatch.chdir(tmp_path)
    path, out = tmp_path / "d.toml", tmp_path / "d.json"
    path.write_text(DESIGN_CLI_TOML)
    assert main(["design", str(path), "--out", str(out)]) == 0
    import matplotlib.image

    for name in ("flexsat_design.png", "flexsat_design_libration.png"):
        width, height = _png_size(tmp_path / name)
        assert width >= 400 and height >= 300, (name, width, height)
        # The whole image decodes, at the size its header says.
        assert matplotlib.image.imread(tmp_path / name).shape[:2] == (height, width), name
        assert (tmp_path / name).stat().st_size > 10_000, name
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "d.json", "d.toml", "flexsat_design.png", "flexsat_design_libration.png"
    ]
    res = json.loads(out.read_text())
    # The JSON names its units (the optimum's convergence is tests/studies/test_design.py's).
    assert res["objective"] == "rms_pointing" and res["units"]["variables"] == {"tip_mass": "kg"}
    assert res["units"]["objective_optimum"] == "rad" and res["units"]["total_mass_kg"] == "kg"
    cfg = load_config(path)
    m_opt = res["variables"]["tip_mass"]["optimum"]
    assert 1.0 <= m_opt <= 8.0
    sat = cfg.satellite
    mass = float(sat.hub.mass) + 2 * (float(sat.booms.mass) + m_opt)
    np.testing.assert_allclose(res["total_mass_kg"], mass, rtol=1e-12)
    assert mass <= 111.0 * (1 + 1e-4)  # the design tolerance
    import equinox as eqx

    def rms(tip):
        s = eqx.tree_at(lambda s: s.booms.tip_mass, sat, np.asarray(tip))
        kw = {"orbits": 0.05, "saves": 11, "rtol": 1e-8, "atol": 1e-10, "solver": "tsit5"}
        t = fs.simulate(s, cfg.orbit, cfg.initial, **kw)
        return float(np.sqrt(np.mean(t.pitch**2 + t.yaw**2 + t.roll**2)))

    m0 = res["variables"]["tip_mass"]["initial"]
    np.testing.assert_allclose(res["objective_initial"], rms(m0), rtol=1e-6)
    np.testing.assert_allclose(res["objective_optimum"], rms(m_opt), rtol=1e-6)
    assert res["objective_optimum"] < res["objective_initial"]
    printed = capsys.readouterr().out
    assert "objective (rms_pointing)" in printed
    assert "plots        flexsat_design.png, flexsat_design_libration.png" in printed
