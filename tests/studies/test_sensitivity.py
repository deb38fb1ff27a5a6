"""Sensitivities (flexsat.sensitivity): finite differences and the signs of known physics."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import default_like

import flexsat as fs

ORBIT = fs.Orbit()


@pytest.fixture(scope="module")
def sens():
    # A swept boom (mount angle 0.1 rad) so that the equilibrium tip deflection is not zero.
    # Every physical parameter, 201 saves: the same compiled program as the CLI test below.
    sat = default_like(n_modes=1, log_decrement=0.03, mount_angle=0.1)
    return sat, fs.sensitivity(sat, ORBIT, outputs="frequencies,tip_deflection", saves=201)


COLS = {"bending_stiffness": 7, "tip_mass": 6, "mount_angle": 8}


def test_frequencies_match_modes(sens):
    sat, s = sens
    m = fs.modes(sat, ORBIT)
    np.testing.assert_allclose(s.values[:7], m.frequencies_rad_s, rtol=1e-10)
    assert m.labels[3].endswith("bending")


def test_first_bending_frequency_physics(sens):
    _, s = sens
    rows = {lab: (n, raw) for lab, n, raw in s.ranked("frequency[3]")}
    # rises with EJ; for a cantilever with a tip mass omega ~ sqrt(EJ / (m2 L^3)): exponents
    # 1/2, -1/2 (less the boom's own mass share) and -3/2; the gravity-gradient stiffening
    # lowers the EJ exponent slightly below 1/2.
    assert 0.45 < rows["bending_stiffness"][0] < 0.5
    assert -0.5 < rows["tip_mass"][0] < -0.4
    assert -1.55 < rows["length"][0] < -1.4
    assert rows["bending_stiffness"][1] > 0 and rows["tip_mass"][1] < 0


def test_sensitivity_matches_central_differences(sens):
    sat, s = sens
    assert [s.parameter_labels[c] for c in COLS.values()] == list(COLS)

    @eqx.filter_jit
    def out(x):
        sp = eqx.tree_at(
            lambda t: (t.booms.bending_stiffness, t.booms.tip_mass, t.booms.mount_angle),
            sat,
            (x[0], x[1], x[2]),
        )
        f = fs.natural_frequencies(sp, ORBIT)
        tip = fs.equilibrium(sp, ORBIT).tip_deflection[0]
        return jnp.concatenate([f, tip])

    x0 = np.array([5.0, 5.0, 0.1])
    for j, col in enumerate(COLS.values()):
        h = 1e-4 * x0[j]
        e = np.zeros(3)
        e[j] = h
        fd = np.asarray(out(x0 + e) - out(x0 - e)) / (2 * h)
        raw = s.jacobian[:, col]
        scale = np.abs(fd).max()
        # relative to the column's largest entry: entries that vanish by symmetry are ~0 in both
        assert np.max(np.abs(raw - fd)) <= 1e-5 * scale, (j, raw, fd)
        assert scale > 0
    # normalized = raw * p / y
    np.testing.assert_allclose(s.normalized[3, 7], s.jacobian[3, 7] * 5.0 / s.values[3])


def test_unknown_names():
    sat = default_like(n_modes=1)
    with pytest.raises(ValueError, match="unknown output"):
        fs.sensitivity(sat, ORBIT, outputs="speed")
    with pytest.raises(ValueError, match="unknown parameter"):
        fs.sensitivity(sat, ORBIT, params=["colour"])


def test_sensitivity_cli(tmp_path, capsys):
    from flexsat.cli import main

    cfg = tmp_path / "c.toml"
    cfg.write_text("[booms]\nmodes = 1\n")
    png = tmp_path / "s.png"
    argv = ["sensitivity", str(cfg), "--outputs", "frequencies,tip_deflection", "--plot", str(png)]
    assert main(argv) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("frequency[3]")
    ranked = [line.split()[0] for line in out[2:] if line.strip() and not line.startswith("plot")]
    assert len(ranked) == 14
    assert ranked[0] == "length"  # omega ~ L^-3/2 dominates
    assert png.stat().st_size > 0
    assert main(["sensitivity", str(cfg), "--outputs", "speed"]) == 2
    assert "unknown output" in capsys.readouterr().err


def test_sensitivity_reports_its_block_when_asked():
    lines = []
    sat = default_like(n_modes=1, log_decrement=0.03, mount_angle=0.1)
    fs.sensitivity(sat, ORBIT, outputs="tip_deflection", params=["tip_mass"], progress=lines.append)
    assert len(lines) == 2
    assert "3 outputs (tip_deflection) in 1 parameters (tip_mass)" in lines[0]
    assert "Jacobian done" in lines[1]
