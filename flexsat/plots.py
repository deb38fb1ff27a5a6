"""Quick-look figures of results datasets and natural modes, written as PNG files.

Figures are drawn on the Agg canvas directly (``matplotlib.figure.Figure``), never through
``pyplot``: nothing here changes matplotlib's global state or its selected backend.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure


def _new_figure(nrows: int, height: float) -> tuple[Figure, np.ndarray]:
    fig = Figure(figsize=(9.0, height), layout="constrained")
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(nrows, 1, sharex=True))
    return fig, axes


def _time_axis(ds):
    t = np.asarray(ds["time"], dtype=float)
    period = ds.attrs.get("orbital_period_s")
    if period:
        return t / float(period), "time (orbits)"
    return t, "time (s)"


def plot_trajectory(ds, path: str | Path) -> Path:
    """Plot libration angles, boom tip deflections and the Jacobi integral's drift.

    **Arguments:**

    - `ds`: a results dataset (``flexsat.io``: ``Trajectory.to_xarray()`` or ``load_results``).
    - `path`: the PNG file to write.

    **Returns:** the path written.
    """
    t, t_label = _time_axis(ds)
    fig, (ax_ang, ax_tip, ax_jac) = _new_figure(3, 9.0)

    for name in ("pitch", "yaw", "roll"):
        ax_ang.plot(t, np.degrees(np.asarray(ds[name])), label=name)
    ax_ang.set_ylabel("angle (deg)")
    ax_ang.set_title(f"libration from the {ds.attrs.get('orientation', 'nominal')} attitude")
    ax_ang.legend(loc="upper right", fontsize="small")

    defl = np.asarray(ds["tip_deflection"], dtype=float)  # (time, boom, body axis)
    if "boom_inplane" in ds:
        directions = [
            ("in-plane", np.asarray(ds["boom_inplane"], dtype=float)),
            ("out-of-plane", np.tile([0.0, 1.0, 0.0], (2, 1))),
        ]
    else:
        directions = [
            ("x1", np.tile([1.0, 0.0, 0.0], (2, 1))),
            ("x2", np.tile([0.0, 1.0, 0.0], (2, 1))),
        ]
    scale, unit = (1e3, "mm") if np.nanmax(np.abs(defl), initial=0.0) < 1.0 else (1.0, "m")
    for label, dirs in directions:
        for b in range(defl.shape[1]):
            component = np.einsum("ti,i->t", defl[:, b], dirs[b])
            style = "-" if b == 0 else "--"
            ax_tip.plot(t, scale * component, style, label=f"boom {b + 1} {label}")
    ax_tip.set_ylabel(f"tip deflection ({unit})")
    ax_tip.set_title("boom tip deflection from the undeformed tip")
    ax_tip.legend(loc="upper right", fontsize="small", ncol=2)

    jac = np.asarray(ds["jacobi"], dtype=float)
    finite = np.isfinite(jac)
    if finite.any():
        j0 = jac[finite][0]
        if j0 != 0.0:
            ax_jac.plot(t[finite], (jac[finite] - j0) / abs(j0))
            ax_jac.set_ylabel("(J - J0) / |J0|")
        else:
            ax_jac.plot(t[finite], jac[finite] - j0)
            ax_jac.set_ylabel("J - J0 (J)")
        ax_jac.set_title("drift of the Jacobi integral (conserved without damping)")
    else:
        ax_jac.text(
            0.5,
            0.5,
            "Jacobi integral not defined (elliptic orbit)",
            ha="center",
            va="center",
            transform=ax_jac.transAxes,
        )
        ax_jac.set_yticks([])
    ax_jac.set_xlabel(t_label)
    for ax in (ax_ang, ax_tip, ax_jac):
        ax.grid(True, alpha=0.3)

    path = Path(path)
    fig.savefig(path, dpi=110)
    return path


def plot_modes(modes, path: str | Path) -> Path:
    """Bar chart of natural frequencies (multiples of the orbital rate) with their labels.

    **Arguments:**

    - `modes`: a ``flexsat.Modes`` (from ``flexsat.modes``).
    - `path`: the PNG file to write.

    **Returns:** the path written.
    """
    freq = np.asarray(modes.frequencies_rad_s, dtype=float)
    zeta = np.asarray(modes.damping_ratios, dtype=float)
    ratio = freq / float(modes.orbital_rate_rad_s)
    fig, (ax,) = _new_figure(1, 1.0 + 0.4 * len(freq))
    y = np.arange(len(freq))
    ax.barh(
        y, ratio, color=["tab:blue" if "bending" in lab else "tab:orange" for lab in modes.labels]
    )
    ax.set_yticks(y, [f"{i + 1}: {lab}" for i, lab in enumerate(modes.labels)], fontsize="small")
    ax.invert_yaxis()
    ax.set_xscale("log")
    for yi, r, z in zip(y, ratio, zeta):
        ax.text(r, yi, f"  {r:.3g} n, zeta = {z:.2g}", va="center", fontsize="x-small")
    ax.set_xlabel("frequency / orbital rate")
    ax.set_title("natural modes" + ("" if modes.stable else " (UNSTABLE equilibrium)"))
    ax.grid(True, axis="x", alpha=0.3)
    path = Path(path)
    fig.savefig(path, dpi=110)
    return path


__all__ = ["plot_modes", "plot_trajectory"]
