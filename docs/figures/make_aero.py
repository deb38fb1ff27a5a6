"""Figure for docs/beyond/aero.md: pitch libration and boom sag under aerodynamic drag at 400 km.

The default satellite (one mode per plane, to keep it fast) on a 400 km circular orbit, from rest
in the nominal attitude: without drag it stays there; with drag (Vallado's 400-450 km exponential
band, C_D = 2.2) the symmetric default satellite feels no torque but its booms sag backwards;
with the hub box's centre 0.3 m above the centre of mass the drag torque tips it backwards and it
librates about the static offset psi = tau2 / (3 n^2 (I1 - I3)).
Run: ``python docs/figures/make_aero.py`` (writes aero.png next to this script).
"""

from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import flexsat as fs

ATMOSPHERE = fs.ExponentialAtmosphere(2.803e-12, 400e3, 58.515e3)


def main():
    sat = fs.Satellite(
        fs.Hub(100.0, [10.0, 12.0, 8.0]),
        fs.Booms(15.0, 0.3, 5.0, 5.0, root_offset=[0.0, 0.5], log_decrement=0.03, n_modes=1),
    )
    orbit = fs.Orbit(semi_major_axis=fs.EARTH_RADIUS + 400e3)
    ic = fs.InitialConditions(angles=[0.0, 0.0, 0.0])
    cases = {
        "no drag": (),
        "drag, symmetric hub": (fs.aero_load(sat, atmosphere=ATMOSPHERE),),
        "drag, hub box 0.3 m above CoM": (
            fs.aero_load(sat, atmosphere=ATMOSPHERE, hub_offset=[0.0, 0.0, 0.3]),
        ),
    }
    runs = {
        name: fs.simulate(sat, orbit, ic, orbits=2.0, saves=801, loads=loads, rtol=1e-8, atol=1e-10)
        for name, loads in cases.items()
    }
    coeffs = fs.coefficients(sat)
    theta = np.asarray(coeffs.theta0)
    state = fs.split_state(fs.initial_state(sat, orbit, ic), sat.n_coordinates)
    tau = fs.aero_forces(
        cases["drag, hub box 0.3 m above CoM"][0], state, jnp.eye(3), coeffs, orbit
    )
    psi = float(tau.torque[1]) / (3 * float(orbit.mean_motion) ** 2 * (theta[0, 0] - theta[2, 2]))
    # Quasi-static sag of the symmetric satellite: K q = Q (recoil included, no gravity-gradient
    # or centrifugal stiffening).
    sym = fs.aero_forces(cases["drag, symmetric hub"][0], state, jnp.eye(3), coeffs, orbit)
    q_static = np.linalg.solve(np.asarray(coeffs.k), np.asarray(sym.generalized_force))
    sag = float(q_static[: sat.n_modes] @ np.asarray(coeffs.phi_tip))

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7.5, 5.5), sharex=True)
    for name, tr in runs.items():
        t = tr.time / float(orbit.period)
        ax1.plot(t, np.degrees(tr.pitch), label=name)
        ax2.plot(t, 1e3 * tr.tip_deflection[:, 0, 0], lw=0.8)
    ax1.axhline(
        np.degrees(psi), color="k", ls=":", lw=1, label="static offset $\\tau_2/3n^2(I_1-I_3)$"
    )
    ax1.set_ylabel("pitch (deg)")
    ax1.legend(fontsize=8, loc="lower left")
    ax1.set_title("Aerodynamic drag at 400 km, default satellite (1 mode per plane)")
    ax2.axhline(1e3 * sag, color="k", ls=":", lw=1, label="static sag $K^{-1}Q$")
    ax2.legend(fontsize=8, loc="lower right")
    ax2.set_ylabel("boom 1 tip, along x1 (mm)")
    ax2.set_xlabel("time (orbits)")
    fig.tight_layout()
    out = Path(__file__).with_name("aero.png")
    fig.savefig(out, dpi=120)
    print(f"wrote {out}; static pitch offset {np.degrees(psi):.4f} deg, sag {1e3 * sag:.3f} mm")
    for name, tr in runs.items():
        print(
            f"{name:32s} pitch mean {np.degrees(tr.pitch.mean()):+.4f} deg, "
            f"range [{np.degrees(tr.pitch.min()):+.4f}, {np.degrees(tr.pitch.max()):+.4f}] deg, "
            f"boom-1 tip x1 mean {1e3 * tr.tip_deflection[:, 0, 0].mean():+.3f} mm"
        )


if __name__ == "__main__":
    main()
