"""Figure for docs/beyond/root_springs.md: natural frequencies of the default satellite against the
root stiffness k_r of its boom roots (both bending planes), with the clamped values (k_r -> inf).

Run: .venv/bin/python docs/figures/make_root_springs.py  (writes docs/figures/root_springs.png)
"""

import warnings
from pathlib import Path

import jax
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

jax.config.update("jax_enable_x64", True)
import equinox as eqx

import flexsat as fs
from flexsat.config import load_config


def main():
    cfg = load_config()
    sat, orbit = cfg.satellite, cfg.orbit
    n_rate = float(np.sqrt(orbit.mu / orbit.semi_major_axis**3))
    stiffness = np.geomspace(1e-5, 1e4, 28)  # N m/rad
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        clamped = fs.modes(sat, orbit)
        rows, labels = [], []
        for kr in stiffness:
            booms = eqx.tree_at(
                lambda b: b.root_stiffness,
                sat.booms,
                np.array([kr, kr]),
                is_leaf=lambda x: x is None,
            )
            m = fs.modes(fs.Satellite(sat.hub, booms), orbit)
            rows.append(m.frequencies_rad_s)
            labels.append(m.labels)
    freqs = np.array(rows) / n_rate
    kappa = stiffness * float(sat.booms.length) / float(sat.booms.bending_stiffness)

    fig, ax = plt.subplots(figsize=(7.0, 4.6))
    colours = {
        "pitch": "k",
        "roll/yaw": "0.5",
        "in-plane symmetric bending": "C0",
        "in-plane antisymmetric bending": "C1",
        "out-of-plane symmetric bending": "C2",
        "out-of-plane antisymmetric bending": "C3",
    }
    for j in range(freqs.shape[1]):
        lab = labels[-1][j]
        ax.loglog(kappa, freqs[:, j], ".-", color=colours.get(lab, "C4"), ms=3, lw=1)
    for f, lab in zip(clamped.frequencies_rad_s / n_rate, clamped.labels):
        ax.axhline(f, color=colours.get(lab, "C4"), ls=":", lw=0.8)
    for lab, c in colours.items():
        ax.plot([], [], color=c, label=lab)
    ax.plot([], [], "k:", lw=0.8, label="clamped roots")
    ax.set_xlabel(r"dimensionless root stiffness $\kappa = k_r L / EJ$")
    ax.set_ylabel(r"natural frequency / orbital rate $n$")
    ax.set_title("Default satellite: root springs between hub and booms")
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    out = Path(__file__).with_name("root_springs.png")
    fig.savefig(out, dpi=130)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
