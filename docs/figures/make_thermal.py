"""Figure for docs/beyond/thermal.md: solar thermal bending in and out of eclipse.

The default satellite (one mode per plane, to keep it fast) and the same with swept booms
(mount angle 0.3 rad), from rest in the nominal attitude on the default equatorial 800 km orbit
with the Sun fixed at +x (ECI): the Earth's shadow covers nu in (2.05, 4.24) rad each orbit.
Run: ``python docs/figures/make_thermal.py`` (writes thermal.png next to this script).
"""

from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import flexsat as fs


def satellite(mount_angle):
    return fs.Satellite(
        fs.Hub(100.0, [10.0, 12.0, 8.0]),
        fs.Booms(
            15.0,
            0.3,
            5.0,
            5.0,
            mount_angle=mount_angle,
            root_offset=[0.0, 0.5],
            log_decrement=0.03,
            n_modes=1,
        ),
    )


def main():
    orbit = fs.Orbit(semi_major_axis=7178137.0)
    ic = fs.InitialConditions(angles=[0.0, 0.0, 0.0])
    kw = {"orbits": 3.0, "saves": 1501, "rtol": 1e-8, "atol": 1e-10}
    runs = {}
    for g in (0.0, 0.3):
        sat = satellite(g)
        runs[g, True] = fs.simulate(sat, orbit, ic, loads=(fs.thermal_bending(sat),), **kw)
        runs[g, False] = fs.simulate(sat, orbit, ic, **kw)
    tr = runs[0.3, True]
    period = float(orbit.period)
    t = tr.time / period
    nu = tr.true_anomaly
    dark = np.cos(nu) < 0  # shadow shading: behind the Earth and within R_E of the axis
    dark &= np.abs(7178137.0 * np.sin(nu)) < fs.EARTH_RADIUS

    fig, axes = plt.subplots(3, 1, figsize=(8, 7.5), sharex=True)
    for ax in axes:
        ax.fill_between(
            t,
            0,
            1,
            where=dark,
            transform=ax.get_xaxis_transform(),
            color="0.85",
            lw=0,
            label="Earth's shadow",
        )
    axes[0].plot(t, 1e3 * tr.aux[:, 0], label="boom 1, in-plane")
    axes[0].plot(t, 1e3 * tr.aux[:, 2], "--", label="boom 2, in-plane")
    axes[0].set_ylabel("thermal curvature (1/km)")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[1].plot(t, 1e3 * tr.tip_deflection[:, 0, 0], label="boom 1 tip, x1")
    axes[1].plot(t, 1e3 * runs[0.3, False].tip_deflection[:, 0, 0], ":", label="no heating")
    axes[1].set_ylabel("tip deflection (mm)")
    axes[1].legend(loc="upper right", fontsize=8)
    for (g, on), style in {(0.3, True): "-", (0.3, False): ":", (0.0, True): "--"}.items():
        label = f"g = {g} rad, " + ("heated" if on else "no heating")
        axes[2].plot(t, np.degrees(runs[g, on].pitch), style, label=label)
    axes[2].set_ylabel("pitch (deg)")
    axes[2].set_xlabel("time (orbits)")
    axes[2].legend(loc="upper right", fontsize=8)
    fig.suptitle("Solar thermal bending: default booms, Sun in the orbit plane")
    fig.tight_layout()
    out = Path(__file__).with_name("thermal.png")
    fig.savefig(out, dpi=120)
    for key, run in runs.items():
        print(key, "max |pitch| (deg):", float(np.degrees(np.abs(run.pitch).max())))


if __name__ == "__main__":
    main()
