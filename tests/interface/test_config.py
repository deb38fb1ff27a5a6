"""TOML configuration: defaults, round trips, partial configs, one-line errors naming the field."""

import math
import tomllib

import numpy as np
import pytest
from helpers import default_like, tree_allclose

import flexsat as fs
from flexsat._physics._checks import check_range
from flexsat.config import DEFAULT_TOML, Config, config_from_models, load_config, parse_config


def _with(table, **values):
    return {table: values}


# (config dict, substrings the one-line message must contain: the TOML field, the allowed range)
BAD = {
    "hub mass zero": (_with("hub", mass=0.0), ["hub.mass", "> 0"]),
    "hub mass negative": (_with("hub", mass=-5.0), ["hub.mass", "> 0"]),
    "hub mass string": (_with("hub", mass="100"), ["hub.mass", "number"]),
    "inertia length": (_with("hub", inertia=[1.0, 2.0]), ["hub.inertia", "3 entries"]),
    "inertia negative": (_with("hub", inertia=[1.0, -2.0, 2.0]), ["hub.inertia", "> 0"]),
    "inertia triangle": (
        _with("hub", inertia=[1.0, 1.0, 5.0]),
        ["hub.inertia", "sum of the other"],
    ),
    "inertia not numbers": (_with("hub", inertia=["a", 1, 2]), ["hub.inertia", "list of numbers"]),
    "boom mass zero": (_with("booms", mass=0.0), ["booms.mass", "> 0"]),
    "tip mass negative": (_with("booms", tip_mass=-1.0), ["booms.tip_mass", ">= 0"]),
    "length zero": (_with("booms", length=0.0), ["booms.length", "> 0"]),
    "length negative": (_with("booms", length=-15.0), ["booms.length", "> 0"]),
    "length nan": (_with("booms", length=math.nan), ["booms.length", "finite"]),
    "EJ zero": (_with("booms", bending_stiffness=0.0), ["booms.bending_stiffness", "> 0"]),
    "EJ negative": (_with("booms", bending_stiffness=-5.0), ["booms.bending_stiffness", "> 0"]),
    "modes zero": (_with("booms", modes=0), ["booms.modes", ">= 1"]),
    "modes float": (_with("booms", modes=2.5), ["booms.modes", "integer"]),
    "modes integral float": (_with("booms", modes=2.0), ["booms.modes", "integer"]),
    "modes bool": (_with("booms", modes=True), ["booms.modes", "integer"]),
    "mount angle": (_with("booms", mount_angle=2.0), ["booms.mount_angle", "<= 1.5708"]),
    "root offset length": (_with("booms", root_offset=[0.5]), ["booms.root_offset", "[R2, R1]"]),
    "root offset R1": (_with("booms", root_offset=[0.0, -0.5]), ["booms.root_offset", ">= 0"]),
    "decrement length": (
        _with("booms", modes=2, log_decrement=[0.1, 0.2, 0.3]),
        ["booms.log_decrement", "one entry per mode"],
    ),
    "decrement negative": (_with("booms", log_decrement=-0.1), ["booms.log_decrement", ">= 0"]),
    "mode shape": (
        _with("booms", mode_shape="free_free"),
        ["booms.mode_shape", "clamped_free_tip"],
    ),
    "mu": (_with("orbit", mu=0.0), ["orbit.mu", "> 0"]),
    "eccentricity one": (_with("orbit", eccentricity=1.0), ["orbit.eccentricity", "< 1"]),
    "eccentricity negative": (_with("orbit", eccentricity=-0.1), ["orbit.eccentricity", ">= 0"]),
    "perigee": (
        _with("orbit", semi_major_axis=7.0e6, eccentricity=0.2),
        ["orbit.semi_major_axis", "Earth's radius"],
    ),
    "below the ground": (
        _with("orbit", semi_major_axis=6.0e6),
        ["orbit.semi_major_axis", "perigee"],
    ),
    "orientation": (_with("attitude", orientation="sideways"), ["attitude.orientation", "radial"]),
    "angles length": (_with("attitude", angles=[0.1, 0.0]), ["attitude.angles", "3 entries"]),
    "rates length": (_with("attitude", rates=[0.0] * 4), ["attitude.rates", "3 entries"]),
    "modal_q length": (_with("attitude", modal_q=[0.0] * 3), ["attitude.modal_q", "4n = 8"]),
    "modal_qdot length": (
        _with("attitude", modal_qdot=[0.0] * 9),
        ["attitude.modal_qdot", "4n = 8"],
    ),
    "orbits and duration": (
        _with("simulation", orbits=1.0, duration=100.0),
        ["simulation.orbits", "simulation.duration"],
    ),
    "orbits zero": (_with("simulation", orbits=0.0), ["simulation.orbits", "> 0"]),
    "duration negative": (_with("simulation", duration=-1.0), ["simulation.duration", "> 0"]),
    "saves": (_with("simulation", saves=1), ["simulation.saves", ">= 2"]),
    "saves float": (_with("simulation", saves=100.5), ["simulation.saves", "integer"]),
    "rtol": (_with("simulation", rtol=0.0), ["simulation.rtol", "> 0"]),
    "atol": (_with("simulation", atol=-1e-10), ["simulation.atol", "> 0"]),
    "solver": (_with("simulation", solver="euler"), ["simulation.solver", "dopri8"]),
    "max_steps": (_with("simulation", max_steps=0), ["simulation.max_steps", ">= 1"]),
    "unknown table": (
        {"boom": {"length": 1.0}},
        ["[boom]", "hub, booms, orbit, attitude, simulation"],
    ),
    "top-level key": ({"length": 1.0}, ["length", "allowed tables"]),
    "unknown key": (_with("booms", lenght=15.0), ["booms.lenght", "length, mass, tip_mass"]),
    "unknown key in simulation": (_with("simulation", steps=10), ["simulation.steps", "max_steps"]),
    "table not a table": ({"hub": 3.0}, ["hub"]),
    # Non-finite numbers (TOML spells nan and inf): refused at parse time, naming the field.
    "modal_q nan": (
        _with("attitude", modal_q=[math.nan] + [0.0] * 7),
        ["attitude.modal_q = [nan, 0.0", "must be finite"],
    ),
    "modal_qdot inf": (
        _with("attitude", modal_qdot=[0.0] * 7 + [math.inf]),
        ["attitude.modal_qdot", "inf]", "must be finite"],
    ),
    "angles nan": (_with("attitude", angles=[0.1, math.nan, 0.0]), ["attitude.angles", "finite"]),
    "rates -inf": (_with("attitude", rates=[0.0, -math.inf, 0.0]), ["attitude.rates", "finite"]),
    "inertia inf": (_with("hub", inertia=[math.inf, 1.0, 1.0]), ["hub.inertia", "finite"]),
    "raan nan": (_with("orbit", raan=math.nan), ["orbit.raan = nan: must be finite"]),
    "true anomaly inf": (_with("orbit", true_anomaly=math.inf), ["orbit.true_anomaly", "finite"]),
    "decrement vector nan": (
        _with("booms", log_decrement=[0.1, math.nan]),
        ["booms.log_decrement", "finite"],
    ),
    "duration inf": (_with("simulation", duration=math.inf), ["simulation.duration", "finite"]),
    "design bounds nan": (
        {"design": {"variables": ["length"], "bounds": {"length": [1.0, math.nan]}}},
        ["design.bounds", "length"],
    ),
    "aero vector nan": ({"aero": {"hub_size": [1.0, math.nan, 1.0]}}, ["aero.hub_size", "finite"]),
    "control nan": (
        {"control": {"wheel_momentum": math.nan}},
        ["control.wheel_momentum", "finite"],
    ),
    "thermal inf": ({"thermal": {"solar_flux": math.inf}}, ["thermal.solar_flux", "finite"]),
    # Found by the fuzzer (test_config_fuzz.py): each was a crash or a message on two lines.
    "key with a newline": (_with("booms", **{"len\ngth": 1.0}), ['booms."len\\ngth"', "unknown"]),
    "table with a newline": ({"bo\noms": {}}, ['["bo\\noms"]', "allowed tables"]),
    "montecarlo key with a newline": (
        {"montecarlo": {"see\nd": 1}},
        ['montecarlo."see\\nd"', "unknown key"],
    ),
    "dispersion key with a newline": (
        {"montecarlo": {"dispersions": {"booms.tip_mass": {"distribution": "normal", "m\n": 1}}}},
        ['montecarlo.dispersions.booms.tip_mass."m\\n"', "unknown key"],
    ),
    "design bound with a newline": (
        {"design": {"bounds": {"len\ngth": [2.0, 1.0]}}},
        ['design.bounds."len\\ngth"', "lower must be < upper"],
    ),
    "distribution a table": (
        {"montecarlo": {"dispersions": {"booms.tip_mass": {"distribution": {"normal": 1}}}}},
        ["montecarlo.dispersions.", "distribution = {'normal': 1}", "normal"],
    ),
    "distribution a list": (
        {"montecarlo": {"dispersions": {"booms.tip_mass": {"distribution": ["normal"]}}}},
        ["distribution = ['normal']", "must be one of"],
    ),
    "modes huge": (_with("booms", modes=2**40), ["booms.modes = 1099511627776", "[1, 100]"]),
    "modes 101": (_with("booms", modes=101), ["booms.modes", "[1, 100]"]),
    "integer beyond 64 bits": (_with("hub", mass=10**400), ["hub.mass", "64-bit"]),
    "integer 2**63 in a list": (
        _with("hub", inertia=[10.0, 2**63, 8.0]),
        ["hub.inertia[1]: a 64-bit integer", "outside"],
    ),
    "montecarlo integer beyond 64 bits": (
        {"montecarlo": {"capture_threshold": 10**400}},
        ["montecarlo.capture_threshold", "64-bit"],
    ),
}


@pytest.mark.parametrize("data, expected", BAD.values(), ids=BAD.keys())
def test_bad_input_names_the_field(data, expected):
    with pytest.raises(ValueError) as info:
        parse_config(data)
    message = str(info.value)
    assert "\n" not in message
    for text in expected:
        assert text in message, (text, message)


def test_default_values():
    cfg = load_config(None)
    assert isinstance(cfg, Config)
    # The default satellite is the tests' reference satellite with its 0.03 decrement.
    assert tree_allclose(cfg.satellite, default_like(n_modes=2, log_decrement=0.03), rtol=0)
    assert cfg.satellite.booms.mode_shape == "clamped_free_tip"
    assert tree_allclose(cfg.orbit, fs.Orbit(fs.EARTH_MU, 7178137.0, 0.0, 0.0), rtol=0)
    assert cfg.orbit.semi_major_axis - fs.EARTH_RADIUS == 800_000.0
    np.testing.assert_array_equal(cfg.initial.angles, [0.1, 0.02, 0.05])
    np.testing.assert_array_equal(cfg.initial.rates, [0.0, 0.0, 0.0])
    assert cfg.initial.q is None and cfg.initial.qdot is None
    assert cfg.orientation == "along_track"
    assert (cfg.orbits, cfg.duration_s, cfg.saves) == (2.0, None, 1001)
    assert (cfg.rtol, cfg.atol, cfg.solver, cfg.max_steps) == (1e-8, 1e-9, "exprk4", 500_000)
    assert cfg.total_duration_s == pytest.approx(2 * float(cfg.orbit.period), rel=1e-15)


def test_default_toml_is_documented():
    for text in ("GGSE", "DODGE", "STEM", "SI units", "radians", "(kg)", "(N m^2)", "(rad)"):
        assert text in DEFAULT_TOML
    assert tomllib.loads(DEFAULT_TOML) == load_config(None).raw


def _assert_same(a: Config, b: Config):
    assert a.raw == b.raw
    assert tree_allclose(a.satellite, b.satellite, rtol=0)
    assert a.satellite.booms.mode_shape == b.satellite.booms.mode_shape
    assert a.satellite.n_modes == b.satellite.n_modes
    assert tree_allclose(a.orbit, b.orbit, rtol=0)
    assert tree_allclose(a.initial, b.initial, rtol=0)
    assert a.orientation == b.orientation
    for name in ("duration_s", "orbits", "saves", "rtol", "atol", "solver", "max_steps"):
        assert getattr(a, name) == getattr(b, name), name


def test_default_round_trip():
    cfg = load_config(None)
    _assert_same(parse_config(tomllib.loads(cfg.to_toml())), cfg)


def test_full_round_trip(tmp_path):
    data = {
        "hub": {"mass": 80, "inertia": [9.0, 11.0, 7.5]},
        "booms": {
            "modes": 3,
            "log_decrement": [0.01, 0.02, 0.05],
            "mount_angle": 0.2,
            "mode_shape": "polynomial",
        },
        "orbit": {"eccentricity": 0.01, "true_anomaly": 1.0},
        "attitude": {"orientation": "radial", "modal_q": [1e-3] * 12, "modal_qdot": [0.0] * 12},
        "simulation": {"duration": 1234.5, "saves": 11, "solver": "kvaerno5"},
    }
    cfg = parse_config(data)
    assert cfg.duration_s == 1234.5 and cfg.orbits is None
    assert cfg.satellite.hub.mass.dtype == np.float64  # TOML integers become floats
    path = tmp_path / "full.toml"
    path.write_text(cfg.to_toml())
    again = load_config(path)
    _assert_same(again, cfg)
    assert again.initial.q.shape == (12,)
    # Rebuilding a config from the models gives the same configuration.
    _assert_same(
        config_from_models(cfg.satellite, cfg.orbit, cfg.initial, **data["simulation"]), cfg
    )


def test_partial_configs():
    default = load_config(None)
    _assert_same(parse_config({}), default)
    cfg = parse_config({"booms": {"modes": 1, "length": 10.0}})
    assert cfg.satellite.n_modes == 1 and float(cfg.satellite.booms.length) == 10.0
    assert float(cfg.satellite.booms.tip_mass) == 5.0  # the rest keeps its defaults
    assert cfg.raw["hub"] == default.raw["hub"] and cfg.raw["orbit"] == default.raw["orbit"]
    # duration replaces the default orbits
    cfg = parse_config({"simulation": {"duration": 100.0}})
    assert (cfg.duration_s, cfg.orbits, cfg.total_duration_s) == (100.0, None, 100.0)
    assert "orbits" not in cfg.raw["simulation"]
    cfg = parse_config({"simulation": {"orbits": 0.5}})
    assert (cfg.duration_s, cfg.orbits) == (None, 0.5)
    kwargs = cfg.simulate_kwargs()
    assert kwargs["orbits"] == 0.5 and kwargs["duration_s"] is None
    assert tomllib.loads(kwargs["config_toml"]) == cfg.raw
    # a per-mode decrement
    cfg = parse_config({"booms": {"modes": 2, "log_decrement": [0.01, 0.1]}})
    np.testing.assert_array_equal(cfg.satellite.booms.log_decrement, [0.01, 0.1])


def test_load_config_file(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("[booms]\nmodes = 1\n\n[orbit]\nsemi_major_axis = 7.0e6\n")
    cfg = load_config(path)
    assert cfg.satellite.n_modes == 1 and float(cfg.orbit.semi_major_axis) == 7.0e6
    assert load_config(str(path)).raw == cfg.raw


def test_missing_file(tmp_path):
    path = tmp_path / "nope.toml"
    with pytest.raises(FileNotFoundError, match="nope.toml") as info:
        load_config(path)
    assert "\n" not in str(info.value)


def test_invalid_toml(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("[booms\nlength = 1\n")
    with pytest.raises(ValueError, match="broken.toml: invalid TOML") as info:
        load_config(path)
    assert "\n" not in str(info.value)


def test_bad_value_in_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[booms]\nbending_stiffness = -1.0\n")
    with pytest.raises(
        ValueError, match=r"booms\.bending_stiffness = -1.0: must be finite and > 0"
    ):
        load_config(path)


def test_non_finite_toml_literals(tmp_path):
    """TOML's own nan and inf literals are refused when the file is read, naming the field."""
    path = tmp_path / "nan.toml"
    for line, field in [
        ("[attitude]\nmodal_q = [nan, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\n", "attitude.modal_q"),
        ("[attitude]\nrates = [0.0, +inf, 0.0]\n", "attitude.rates"),
        ("[booms]\nlength = -nan\n", "booms.length"),
    ]:
        path.write_text(line)
        with pytest.raises(ValueError, match="must be finite") as info:
            load_config(path)
        assert str(info.value).startswith(f"{field} = ") and "\n" not in str(info.value)


def test_directory_is_not_reported_missing(tmp_path):
    with pytest.raises(IsADirectoryError) as info:
        load_config(tmp_path)
    assert str(info.value) == f"{tmp_path}: is a directory, not a TOML file"
    assert isinstance(info.value, OSError)  # the CLI's exit code 2 covers it


def test_range_message_without_bounds():
    """A value with no bound but finiteness says just that (not "finite and finite")."""
    with pytest.raises(ValueError) as info:
        check_range("control.wheel_momentum", math.nan)
    assert str(info.value) == "control.wheel_momentum = nan: must be finite (it is NaN)"
    with pytest.raises(ValueError) as info:
        check_range("control.max_dipole", -1.0, gt=0, finite=False)
    assert str(info.value) == "control.max_dipole = -1.0: must be > 0"
    with pytest.raises(ValueError) as info:
        check_range("booms.length", -1.0, gt=0)
    assert str(info.value) == "booms.length = -1.0: must be finite and > 0"
    check_range("control.max_dipole", math.inf, gt=0, finite=False)  # no limit: allowed
