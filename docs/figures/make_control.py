"""Boom flexibility against a rate-damping loop (docs/figures/control.png).

Left: the stability map of the default satellite (n = 1) with rate damping measured at the boom
tips (non-collocated), bending stiffness EJ against the gain K_d. Right: pitch libration of the
default satellite with collocated rate damping (K_d = 1 N m s) and without. Run from the
repository root: ``python docs/figures/make_control.py``.
"""

from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

import flexsat as fs
from flexsat._physics import _control as ctl
from flexsat._studies._stability import stability_map

sat = fs.Satellite(
    fs.Hub(100.0, [10.0, 12.0, 8.0]), fs.Booms(15.0, 0.3, 5.0, 5.0, 0.0, [0.0, 0.5], 0.03, 1)
)
orbit = fs.Orbit()
law = ctl.rate_damping(sat, orbit, 1.0, "tip")
ej = np.geomspace(1.0, 1e3, 16)
gain = np.geomspace(0.05, 10.0, 16)
res = stability_map(
    sat, orbit, {"bending_stiffness": ej, "control.rate_gain": gain}, torque_law=law
)

ic = fs.InitialConditions(angles=[0.1, 0.0, 0.0])
runs = {
    "no control": fs.simulate(sat, orbit, ic, orbits=1.0, saves=301),
    "hub rate damping 1 N m s": fs.simulate(
        sat, orbit, ic, orbits=1.0, saves=301, torque_law=ctl.rate_damping(sat, orbit, 1.0)
    ),
}

fig = Figure(figsize=(11.0, 4.4), layout="constrained")
FigureCanvasAgg(fig)
ax1, ax2 = fig.subplots(1, 2)
z = np.clip(res.min_damping, -0.2, 0.2)
mesh = ax1.pcolormesh(ej, gain, z.T, shading="nearest", cmap="RdBu", vmin=-0.2, vmax=0.2)
ax1.contour(ej, gain, res.stable.T.astype(float), levels=[0.5], colors="k")
ax1.set_xscale("log")
ax1.set_yscale("log")
ax1.set_xlabel("bending stiffness EJ (N m^2)")
ax1.set_ylabel("rate gain K_d (N m s), tip sensor")
ax1.set_title("least-damped mode damping (red: unstable)")
fig.colorbar(mesh, ax=ax1)
for label, tr in runs.items():
    ax2.plot(tr.time / float(orbit.period), np.degrees(tr.pitch), label=label)
ax2.set_xlabel("time (orbits)")
ax2.set_ylabel("pitch (deg)")
ax2.legend()
ax2.set_title("default satellite, 0.1 rad initial pitch")
out = Path(__file__).with_name("control.png")
fig.savefig(out, dpi=110)
print(out)
