"""The exported linear model (``flexsat.linear_model``) against independent facts.

The eigenvalues against ``flexsat.modes`` (another set of coordinates, another code path); B and
C against central differences of the nonlinear vector field and observables; the mass matrix
against B (a torque enters through M^-1); the open-loop structure of a conservative system in a
rotating frame (K symmetric, the velocity terms' symmetric part the booms' damping, the rest
skew); the closed forms of what rate damping and a bias wheel add; the mode shapes against the
model's own tip shape samples; file round trips. One satellite (n = 1, swept, damped booms, a
closed rate-damping and bias-wheel loop) compiled once for the module.
"""

import json
import sys
from pathlib import Path

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

import flexsat as fs
from flexsat._physics._dynamics import Params, SumTorque
from flexsat.io import load_linear_model

sys.path.insert(0, str(Path(__file__).parents[1]))
from helpers import default_like  # noqa: E402
from test_readme import blocks  # noqa: E402

DOCS_PAGE = Path(__file__).parents[2] / "docs" / "linearize.md"

A_ORBIT = 7178137.0
GAIN = np.array([0.3, 0.5, 0.2])  # N m s
WHEEL = 1.5  # N m s


class ReferenceLaw(eqx.Module):
    """Rate damping with a rate command, a bias wheel and a constant body torque, written here
    from their definitions: M = -K_d (w_rel - w_c) - w x (h x2) + tau (N m)."""

    gain: jnp.ndarray
    command: jnp.ndarray
    wheel: jnp.ndarray
    torque: jnp.ndarray

    def __call__(self, t, state, dcm, coeffs, orbit):
        w_rel = state.omega - orbit.mean_motion * dcm[:, 1]
        h = jnp.array([0.0, 1.0, 0.0]) * self.wheel
        return -self.gain * (w_rel - self.command) - jnp.cross(state.omega, h) + self.torque


# jit-compiled once: op by op, a few calls of these cost seconds
_field = eqx.filter_jit(fs.vector_field)
_observables = eqx.filter_jit(fs.observables)
_mass_matrix = eqx.filter_jit(fs.mass_matrix)


class Case(tuple):
    """(sat, orbit, law, model), and `coeffs` (computed once: eager, it takes seconds)."""

    def __new__(cls, sat, orbit, law, model, coeffs):
        self = super().__new__(cls, (sat, orbit, law, model))
        self.coeffs = coeffs
        return self


@pytest.fixture(scope="module")
def case():
    sat = default_like(n_modes=1, mount_angle=0.1, log_decrement=0.05)
    orbit = fs.Orbit(semi_major_axis=A_ORBIT)
    law = SumTorque((fs.RateDamping(GAIN), fs.BiasWheel(WHEEL)))
    model = fs.linear_model(sat, orbit, torque_law=law, grid_points=11, config_toml="# test\n")
    return Case(sat, orbit, law, model, fs.coefficients(sat))


def _y_eq(model):
    return np.concatenate(
        [
            model.equilibrium_quaternion,
            model.equilibrium_omega,
            model.equilibrium_q,
            np.zeros(model.equilibrium_q.size),
            [0.0],
        ]
    )


def _nd(model):
    return model.M.shape[0]


@pytest.mark.verify
def test_eigenvalues_equal_those_of_modes(case):
    sat, orbit, law, model = case
    result = fs.modes(sat, orbit, torque_law=law)
    lam = model.eigenvalues
    assert lam.size == 2 * (3 + 4 * sat.n_modes)
    # every mode of `modes` (one per conjugate pair) is an eigenvalue of the exported A, and so is
    # its conjugate: the same spectrum in other coordinates (w -> dtheta')
    for mu in result.eigenvalues:
        assert np.min(np.abs(lam - mu)) < 1e-10
        assert np.min(np.abs(lam - np.conj(mu))) < 1e-10
    assert model.stable == result.stable
    np.testing.assert_allclose(model.max_real_part_rad_s, result.max_real_part, atol=1e-12)
    # eigen-decomposition: A V = V diag(lambda)
    v = model.eigenvectors
    np.testing.assert_allclose(model.A @ v, v * lam, atol=1e-12 * np.abs(lam).max())


def test_second_order_form(case):
    sat, _, _, model = case
    nd = _nd(model)
    a = model.A
    np.testing.assert_array_equal(a[:nd, :nd], 0.0)
    np.testing.assert_allclose(a[:nd, nd:], np.eye(nd), atol=1e-14)
    minv = np.linalg.inv(model.M)
    np.testing.assert_allclose(a[nd:, :nd], -minv @ model.K, atol=1e-12 * np.abs(a).max())
    np.testing.assert_allclose(a[nd:, nd:], -minv @ model.D, atol=1e-12 * np.abs(a).max())
    np.testing.assert_allclose(
        model.D, model.D_structural + model.G + model.D_control, atol=1e-15, rtol=0
    )
    # M: the model's mass matrix at the equilibrium deflection, symmetric positive definite
    coeffs = case.coeffs
    np.testing.assert_allclose(
        model.M, np.asarray(_mass_matrix(coeffs, jnp.asarray(model.equilibrium_q))), rtol=1e-14
    )
    assert np.all(np.linalg.eigvalsh(model.M) > 0)


def test_open_loop_is_conservative_plus_boom_damping(case):
    _, _, _, model = case
    nd = _nd(model)
    k_open = model.K - model.K_control
    d_open = model.D - model.D_control
    # a Lagrangian system in a rotating frame: symmetric stiffness, gyroscopic (skew) velocity
    # terms; dissipation only from the booms' modal damping (rows and columns of q')
    scale_k = np.abs(k_open).max()
    np.testing.assert_allclose(k_open, k_open.T, atol=1e-11 * scale_k)
    np.testing.assert_allclose(0.5 * (d_open + d_open.T), model.D_structural, atol=1e-13)
    np.testing.assert_allclose(model.G, -model.G.T, atol=1e-13)
    assert np.abs(model.G).max() > 1e-4  # the gyroscopic terms are there (orbital rate)
    np.testing.assert_array_equal(model.D_structural[:3], 0.0)
    # booms' damping: positive semi-definite and non-zero
    ev = np.linalg.eigvalsh(model.D_structural[3:, 3:])
    assert ev.min() > -1e-15 and ev.max() > 0
    assert nd == 3 + len(model.q_names) - 3


def test_control_terms_in_closed_form(case):
    _, orbit, _, model = case
    n = np.sqrt(fs.EARTH_MU / A_ORBIT**3)
    np.testing.assert_allclose(model.orbital_rate_rad_s, n, rtol=1e-14)
    v = model.equilibrium_omega / n  # C z2 (body axes): the equilibrium spins at n about it
    np.testing.assert_allclose(v @ v, 1.0, rtol=1e-12)
    x2 = np.array([0.0, 1.0, 0.0])

    def cross_matrix(a):
        return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])

    # rate damping M = -K_d dtheta'; wheel M = -w x h x2, w = dtheta' + n C z2 and
    # C z2 -> v - dtheta x v: velocity terms h [x2 x], stiffness n h (dtheta x v) x x2
    d_expect = np.diag(GAIN) - WHEEL * cross_matrix(x2)
    k_expect = np.stack(
        [-n * WHEEL * np.cross(np.cross(e, v), x2) for e in np.eye(3)], axis=1
    )  # K = -dM/dtheta
    np.testing.assert_allclose(model.D_control[:3, :3], d_expect, atol=1e-12)
    np.testing.assert_allclose(model.K_control[:3, :3], k_expect, atol=1e-14)
    np.testing.assert_allclose(model.D_control[3:], 0.0, atol=1e-14)
    np.testing.assert_allclose(model.K_control[3:], 0.0, atol=1e-14)
    # the law's linearisation closes the loop: A = A_open + B_torque F
    np.testing.assert_allclose(model.A, model.A_open + model.B_torque @ model.F_control, atol=1e-13)


def test_input_matrix_by_finite_differences(case):
    sat, orbit, law, model = case
    nd = _nd(model)
    big_n = nd - 3
    coeffs = case.coeffs
    y0 = jnp.asarray(_y_eq(model))

    def rates(torque=np.zeros(3), command=np.zeros(3), wheel=WHEEL):
        # x' of the exported coordinates at the equilibrium: w_rel = 0 there, so an input moves
        # dtheta'' as it moves w' (the n w_rel x C z2 term is second order)
        ref = ReferenceLaw(jnp.asarray(GAIN), jnp.asarray(command), jnp.asarray(wheel), torque)
        dy = np.asarray(_field(0.0, y0, Params(coeffs, orbit, ref)))
        return np.concatenate([np.zeros(nd), dy[4:7], dy[7 + big_n : 7 + 2 * big_n]])

    def central(f, eps, k):
        return np.stack([(f(eps * e) - f(-eps * e)) / (2 * eps) for e in np.eye(k)], axis=1)

    # the field is linear in the torque and the rate command, nearly so in the wheel's momentum
    fd = central(lambda u: rates(torque=jnp.asarray(u)), 1e-3, 3)
    np.testing.assert_allclose(model.B_torque, fd, atol=1e-10 * np.abs(fd).max())
    e = np.zeros((nd, 3))
    e[:3] = np.eye(3)
    minv_e = np.linalg.solve(model.M, e)
    np.testing.assert_allclose(model.B_torque[nd:], minv_e, atol=1e-12 * np.abs(minv_e).max())
    assert model.u_names == (
        "torque_1",
        "torque_2",
        "torque_3",
        "rate_command_1",
        "rate_command_2",
        "rate_command_3",
        "wheel_momentum",
    )
    assert model.u_units[3:] == ("rad/s",) * 3 + ("N m s",)
    fd_cmd = central(lambda c: rates(command=jnp.asarray(c)), 1e-4, 3)
    np.testing.assert_allclose(model.B_control[:, :3], fd_cmd, atol=1e-10 * np.abs(fd_cmd).max())
    fd_h = central(lambda dh: rates(wheel=WHEEL + dh[0]), 1e-3, 1)
    np.testing.assert_allclose(model.B_control[:, 3:], fd_h, atol=1e-10 * np.abs(fd_h).max())
    # the reference law reproduces the library's at the equilibrium (same closed loop)
    np.testing.assert_allclose(rates(), 0.0, atol=1e-12)


def _quat_exp(v):
    angle = np.linalg.norm(v)
    if angle == 0:
        return np.array([1.0, 0.0, 0.0, 0.0])
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * v / angle])


def _quat_mul(a, b):
    return np.concatenate(
        [[a[0] * b[0] - a[1:] @ b[1:]], a[0] * b[1:] + b[0] * a[1:] + np.cross(a[1:], b[1:])]
    )


def test_output_matrix_by_finite_differences(case):
    sat, _, _, model = case
    nd = _nd(model)
    coeffs = case.coeffs
    y0 = _y_eq(model)

    def outputs(dx):
        # the attitude perturbed by the exact exponential map (the model uses another map that
        # agrees to first order)
        y = y0.copy()
        y[:4] = _quat_mul(y0[:4], _quat_exp(dx[:3]))
        y[7 : 7 + nd - 3] += dx[3:nd]
        obs = _observables(coeffs, jnp.asarray(y)[None])
        return np.concatenate(
            [[obs[k][0] for k in ("pitch", "yaw", "roll")], np.ravel(obs["tip_deflection"][0])]
        )

    eps = 1e-6  # rad, m: central differences, error ~eps^2
    fd = np.stack([(outputs(eps * e) - outputs(-eps * e)) / (2 * eps) for e in np.eye(nd)], axis=1)
    np.testing.assert_allclose(model.C[:, :nd], fd, atol=1e-8)
    np.testing.assert_array_equal(model.C[:, nd:], 0.0)
    np.testing.assert_allclose(model.y_equilibrium, outputs(np.zeros(nd)), atol=1e-15)
    assert model.y_names[:3] == ("pitch", "yaw", "roll") and model.y_units[3:] == ("m",) * 6


def test_mode_shapes_along_the_booms(case):
    sat, _, _, model = case
    coeffs = case.coeffs
    n = sat.n_modes
    np.testing.assert_allclose(model.s_over_L, np.linspace(0, 1, 11))
    assert model.mode_shapes.shape == (model.n_states, 2, 2, 11)
    np.testing.assert_allclose(model.mode_shapes[..., 0], 0.0, atol=1e-14)  # clamped roots
    tip = np.asarray(coeffs.shapes.tip)  # (plane, mode): phi_a(1) of the equations of motion
    qv = model.eigenvectors[3 : 3 + 4 * n].T.reshape(-1, 2, 2, n)
    np.testing.assert_allclose(
        model.mode_shapes[..., -1], np.einsum("kbpa,pa->kbp", qv, tip), atol=1e-12
    )
    # the static deflection's tip: the in-plane component of the equilibrium tip deflection
    inplane = np.asarray(coeffs.inplane)
    np.testing.assert_allclose(
        model.equilibrium_shape[:, 0, -1],
        np.sum(model.equilibrium_tip_deflection * inplane, axis=1),
        atol=1e-14,
    )
    assert np.abs(model.equilibrium_shape).max() > 1e-6  # swept booms bend at rest


@pytest.mark.parametrize("suffix", [".npz", ".mat", ".json"])
def test_file_round_trips(case, tmp_path, suffix):
    if suffix == ".mat":
        pytest.importorskip("scipy.io")
    model = case[3]
    path = model.save(tmp_path / f"model{suffix}")
    back = load_linear_model(path)
    for name, value in model.arrays().items():
        got = back.arrays()[name]
        assert got.shape == value.shape, name
        np.testing.assert_array_equal(got, value, err_msg=name)
    for name in ("x_names", "x_units", "q_names", "u_names", "u_units", "y_names", "y_units"):
        assert getattr(back, name) == getattr(model, name)
    assert back.config_toml == "# test\n" and back.schema == "flexsat-linear-model-1"
    assert back.flexsat_version == fs.__version__ and back.stable == model.stable
    assert back.units["B_torque"].startswith("rad/s^2 per N m")


def test_file_layouts(case, tmp_path):
    model = case[3]
    with np.load(model.to_npz(tmp_path / "m.npz")) as f:
        units = dict(f["units"])
        assert set(units) == set(model.arrays())
        assert str(f["schema"]) == "flexsat-linear-model-1"
    import json

    doc = json.loads(model.to_json(tmp_path / "m.json").read_text())
    assert set(doc["units"]) == set(model.arrays())
    assert set(doc["eigenvalues"]) == {"real", "imag"}
    with pytest.raises(ValueError, match=r"must end in \.npz, \.mat or \.json"):
        model.save(tmp_path / "m.txt")
    with pytest.raises(ValueError, match=r"must end in \.mat"):
        model.to_mat(tmp_path / "m.npz")
    assert not list(tmp_path.glob("*.txt")) and not list(tmp_path.glob(".*tmp*"))


def test_statespace_poles(case):
    pytest.importorskip("control")
    model = case[3]
    sys_ = model.to_statespace()
    poles = np.asarray(sys_.poles())
    for lam in model.eigenvalues:
        assert np.min(np.abs(poles - lam)) < 1e-9 * np.abs(model.eigenvalues).max()
    assert sys_.ninputs == 7 and sys_.noutputs == 9


@pytest.mark.parametrize("suffix", [".npz", ".mat"])
def test_files_are_a_statespace_quadruple(case, tmp_path, suffix):
    """What a control engineer types first, ``control.ss(A, B, C, D)`` of the file's arrays,
    works and has the model's poles: `D` is the zero feedthrough (outputs, inputs), the damping
    matrix `D_damping`."""
    control = pytest.importorskip("control")
    sat, orbit, law, model = case
    path = model.save(tmp_path / f"model{suffix}")
    if suffix == ".mat":
        scipy_io = pytest.importorskip("scipy.io")
        m = scipy_io.loadmat(path)  # the default options, as typed at a prompt
    else:
        m = dict(np.load(path))
    n_x, n_u, n_y = model.n_states, len(model.u_names), len(model.y_names)
    np.testing.assert_array_equal(m["D"], np.zeros((n_y, n_u)))
    np.testing.assert_array_equal(m["D_damping"], model.D_damping)
    plant = control.ss(m["A"], m["B"], m["C"], m["D"])
    assert (plant.nstates, plant.ninputs, plant.noutputs) == (n_x, n_u, n_y)
    # The torques alone: B_torque and the first three columns of D.
    assert control.ss(m["A"], m["B_torque"], m["C"], m["D"][:, :3]).ninputs == 3
    poles = np.asarray(plant.poles())
    # One pole per eigenvalue, one to one: the file's A is the model's bit for bit, so they differ
    # by the eigensolvers' round-off only (~1e-16 |A| over the gaps between eigenvalues; the
    # closest pair, the two slowest modes, is 6e-5 |lambda|_max apart): 1e-9 |lambda|_max leaves
    # room for that and is far below any gap, so a wrong or transposed matrix fails.
    tol = 1e-9 * np.abs(model.eigenvalues).max()
    nearest = [int(np.argmin(np.abs(poles - lam))) for lam in model.eigenvalues]
    assert sorted(nearest) == list(range(n_x))
    np.testing.assert_allclose(poles[nearest], model.eigenvalues, rtol=0, atol=tol)
    # and those of `flexsat modes` (another code path, other coordinates; one per conjugate
    # pair), to the 1e-10 rad/s of test_eigenvalues_equal_those_of_modes
    for mu in fs.modes(sat, orbit, torque_law=law).eigenvalues:
        assert np.min(np.abs(poles - mu)) < 1e-10 and np.min(np.abs(poles - np.conj(mu))) < 1e-10


def _previous_layout(model):
    """The files' arrays as the previous layout wrote them: `D` the damping matrix, in the second
    place, and no feedthrough."""
    return {
        ("D" if name == "D_damping" else name): a
        for name, a in model.arrays().items()
        if name != "D"
    }


@pytest.mark.parametrize("suffix", [".npz", ".mat", ".json"])
def test_previous_layout_still_reads(case, tmp_path, monkeypatch, suffix):
    if suffix == ".mat":
        pytest.importorskip("scipy.io")
    model = case[3]
    old = _previous_layout(model)
    # The writer of the previous release differed only in the arrays it was given.
    monkeypatch.setattr(fs.LinearModel, "arrays", lambda self: old)
    path = model.save(tmp_path / f"old{suffix}")
    monkeypatch.undo()
    if suffix == ".npz":
        with np.load(path) as f:
            assert "D_damping" not in f and f["D"].shape == model.M.shape
    back = load_linear_model(path)
    np.testing.assert_array_equal(back.D_damping, model.D_damping)
    np.testing.assert_array_equal(back.D_feedthrough, np.zeros((9, 7)))
    for name, value in model.arrays().items():
        np.testing.assert_array_equal(back.arrays()[name], value, err_msg=name)


def test_reading_refuses_a_feedthrough_it_cannot_hold(case, tmp_path, monkeypatch):
    model = case[3]
    arrays = model.arrays()
    bad = {
        "non-zero D": dict(arrays, D=np.ones_like(arrays["D"])),
        "D of the wrong shape": dict(arrays, D=np.zeros((9, 2))),
        "no D_damping and a D that is not it": {
            k: v for k, v in arrays.items() if k != "D_damping"
        },
    }
    for i, (what, data) in enumerate(bad.items()):
        monkeypatch.setattr(fs.LinearModel, "arrays", lambda self, data=data: data)
        path = model.save(tmp_path / f"bad{i}.npz")
        monkeypatch.undo()
        with pytest.raises(ValueError, match="D"):
            load_linear_model(path)


def test_deprecated_damping_name(case):
    model = case[3]
    with pytest.warns(DeprecationWarning, match="D_damping"):
        d = model.D
    assert d is model.D_damping


def test_statespace_without_control(case, monkeypatch):
    monkeypatch.setitem(sys.modules, "control", None)
    with pytest.raises(ImportError, match="pip install control"):
        case[3].to_statespace()


def test_refusals():
    sat = default_like(n_modes=1)
    orbit = fs.Orbit(semi_major_axis=A_ORBIT)
    with pytest.raises(ValueError, match="magnetic damper"):
        fs.linear_model(sat, orbit, torque_law=fs.MagneticDamper(1.0))
    with pytest.raises(ValueError, match="grid_points"):
        fs.linear_model(sat, orbit, grid_points=1)


# The fixture's satellite and control loop as a configuration: the command line's runs below
# reuse the programs the fixture compiled.
CASE_TOML = """\
[booms]
modes = 1
mount_angle = 0.1
log_decrement = 0.05

[control]
rate_gain = [0.3, 0.5, 0.2]
wheel_momentum = 1.5
"""


def test_cli_linearize_matches_modes_json(case, tmp_path, capsys):
    from flexsat.cli import main

    config = tmp_path / "case.toml"
    config.write_text(CASE_TOML)
    assert main(["modes", str(config), "--json"]) == 0
    modes_json = json.loads(capsys.readouterr().out)
    out = tmp_path / "lin.json"
    assert main(["linearize", str(config), "--out", str(out), "--grid", "11"]) == 0
    summary = capsys.readouterr().out
    assert "stable" in summary and str(out) in summary and "inputs       7" in summary
    doc = json.loads(out.read_text())
    lam = np.asarray(doc["eigenvalues"]["real"]) + 1j * np.asarray(doc["eigenvalues"]["imag"])
    ref = np.asarray(modes_json["eigenvalues_real"]) + 1j * np.asarray(
        modes_json["eigenvalues_imag"]
    )
    assert len(ref) == len(lam) // 2
    for mu in ref:
        assert np.min(np.abs(lam - mu)) < 1e-10
    assert doc["schema"] == "flexsat-linear-model-1" and doc["flexsat_version"] == fs.__version__
    assert "rate_gain" in doc["config_toml"] and doc["units"]["K"].startswith("N m/rad")
    # the configuration describes the fixture's model: the same matrices
    np.testing.assert_allclose(np.asarray(doc["A"]), case[3].A, rtol=0, atol=1e-15)


def test_cli_linearize_refuses_bad_outputs(tmp_path, capsys, monkeypatch):
    from flexsat.cli import main

    for name, expect in [("m.txt", "must end in .npz, .mat or .json"), ("m", "(no suffix)")]:
        assert main(["linearize", "--out", str(tmp_path / name)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("flexsat: error: ") and expect in err[0]
    monkeypatch.setitem(sys.modules, "scipy.io", None)  # as if scipy were not installed
    assert main(["linearize", "--out", str(tmp_path / "m.mat")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install scipy" in err[0]
    assert main(["linearize", "--out", str(tmp_path / "m.npz"), "--grid", "1"]) == 2
    assert "--grid" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_linearize_page_python_runs(case, tmp_path, monkeypatch, capsys):
    """docs/linearize.md's two Python blocks run as printed, in a fresh folder holding the
    module's configuration as ``satellite.toml`` and the ``.npz`` that ``flexsat linearize``
    writes of it (the programs the fixture compiled serve); the second with x64 off, as in a new
    interpreter, so that it must turn it on itself."""
    pytest.importorskip("control")
    import jax

    from flexsat.cli import main

    reading, building = blocks(DOCS_PAGE.read_text(), "python")
    monkeypatch.chdir(tmp_path)
    Path("satellite.toml").write_text(CASE_TOML)
    assert main(["linearize", "satellite.toml", "--out", "satellite_linear.npz"]) == 0
    assert "D (9 x 7, zero: no feedthrough)" in capsys.readouterr().out
    namespace: dict = {}
    exec(compile(reading, "docs/linearize.md", "exec"), namespace)
    plant = namespace["plant"]
    assert (plant.nstates, plant.ninputs, plant.noutputs) == (14, 7, 9)
    namespace = {}
    jax.config.update("jax_enable_x64", False)
    try:
        exec(compile(building, "docs/linearize.md", "exec"), namespace)
    finally:
        jax.config.update("jax_enable_x64", True)
    # the configuration describes the fixture's model (as test_cli_linearize_matches_modes_json)
    np.testing.assert_allclose(namespace["model"].A, case[3].A, rtol=0, atol=1e-15)
    assert load_linear_model("satellite_linear.json").D_damping.shape == (7, 7)
    assert namespace["sys"].ninputs == 7
