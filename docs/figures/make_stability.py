"""Rigid-limit stability map in the DeBra-Delp plane (docs/figures/stability.png).

A hub-dominated satellite (light, stiff 1 m booms) whose inertia ratios k1, k3 are set through the
hub; the classical boundaries are drawn dashed over the computed map. Run from the repository
root: ``python docs/figures/make_stability.py`` (about a minute on two cores).
"""

from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np

import flexsat as fs
from flexsat._studies._stability import plot_stability, stability_map

sat = fs.Satellite(
    fs.Hub(50.0, [100.0, 100.0, 100.0]), fs.Booms(1.0, 0.01, 0.0, 10.0, 0.0, [0.0, 0.5], 0.0, 1)
)
k = np.linspace(-0.99, 0.99, 66)  # no grid point on k1 = 0
res = stability_map(sat, fs.Orbit(), {"k1": k, "k3": k + 0.0101})
out = Path(__file__).with_name("stability.png")
plot_stability(res, out, "rigid limit: Lagrange (k1 > k3 > 0) and DeBra-Delp regions")
print(out, int(res.stable.sum()), "stable of", res.stable.size)
