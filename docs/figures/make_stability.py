"""Rigid-limit stability map in the DeBra-Delp plane (docs/figures/stability.png).

The README's rigid-limit satellite (100 kg m^2 hub, light, stiff 1 m booms with 50 g tips) whose
inertia ratios k1, k3 are set through the hub, on the full square [-1, 1]^2 (the points implying
a non-physical hub inertia greyed); the classical boundaries are drawn dashed over the computed
map. Run from the repository root: ``python docs/figures/make_stability.py`` (~15 s on two cores).
"""

from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np

import flexsat as fs
from flexsat.plots import plot_stability

sat = fs.Satellite(
    fs.Hub(100.0, [100.0, 100.0, 100.0]), fs.Booms(1.0, 0.01, 0.05, 10.0, 0.0, [0.0, 0.5], 0.0, 1)
)
k = np.linspace(-1.0, 1.0, 41)
res = fs.stability_map(sat, fs.Orbit(), {"k1": k, "k3": k})
out = Path(__file__).with_name("stability.png")
plot_stability(res, out, "rigid limit: Lagrange (k1 > k3 > 0) and DeBra-Delp regions")
print(out, int(res.stable.sum()), "stable of", res.stable.size)
