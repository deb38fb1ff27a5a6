"""Every figure flexsat draws, written as PNG files: results datasets, natural modes, Monte
Carlo reports, stability maps, fits, designs and sensitivities.

Figures are drawn on the Agg canvas directly (``matplotlib.figure.Figure``), never through
``pyplot``: nothing here changes matplotlib's global state or its selected backend.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ._files import atomic_output
from ._studies._report import summarize_monte_carlo
from ._studies._stability import StabilityMap, classical_boundaries


def _save(fig: Figure, path: Path) -> None:
    """Write the figure as PNG, atomically (``flexsat._files.atomic_output``)."""
    with atomic_output(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")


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
    _save(fig, path)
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
    _save(fig, path)
    return path


def plot_monte_carlo(ds, path: str | Path) -> Path:
    """Write the report figure: pointing-error envelopes over time, histograms of the tip
    deflection and the maximum pointing error, and the capture probability (PNG)."""
    s = summarize_monte_carlo(ds)
    ok = np.asarray(ds["result"].values) == 0
    fig = Figure(figsize=(11, 7.5), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 2)
    ax = axes[0, 0]
    if "pointing_error" in ds and ok.any():
        t = np.asarray(ds["time"].values) / float(ds.attrs["orbital_period_s"])
        e = np.degrees(np.asarray(ds["pointing_error"].values)[ok])
        ax.fill_between(
            t, *np.percentile(e, [0, 100], axis=0), color="C0", alpha=0.15, label="min-max"
        )
        ax.fill_between(
            t, *np.percentile(e, [5, 95], axis=0), color="C0", alpha=0.35, label="5-95 %"
        )
        ax.plot(t, np.median(e, axis=0), color="C0", label="median")
        ax.legend()
    else:
        ax.text(0.5, 0.5, "no time series stored", ha="center", transform=ax.transAxes)
    ax.set(xlabel="time (orbits)", ylabel="pointing error (deg)", title="pointing-error envelope")
    ax = axes[0, 1]
    defl = np.asarray(ds["max_tip_deflection"].values)[ok]
    ax.hist(defl * 1e3, bins=max(5, min(50, int(np.sqrt(max(len(defl), 1))) * 2)), color="C1")
    ax.set(xlabel="max tip deflection (mm)", ylabel="samples", title="tip deflection")
    ax = axes[1, 0]
    mpe = np.degrees(np.asarray(ds["max_pointing_error"].values)[ok])
    ax.hist(mpe, bins=max(5, min(50, int(np.sqrt(max(len(mpe), 1))) * 2)), color="C2")
    ax.set(xlabel="max pointing error (deg)", ylabel="samples", title="max pointing error")
    ax = axes[1, 1]
    p = s["capture_probability"]
    lo, hi = s["capture_probability_95"]
    ax.bar(["captured", "tumbled / failed"], [p, 1 - p], color=["C2", "C3"])
    ax.errorbar([0], [p], yerr=[[p - lo], [hi - p]], color="k", capsize=6)
    ax.set(
        ylim=(0, 1),
        ylabel="probability",
        title=f"capture probability {p:.3g} ({s['captured']} of {s['ran']})",
    )
    fig.suptitle(f"flexsat Monte Carlo: {s['ran']} samples")
    path = Path(path)
    _save(fig, path)
    return path


def plot_stability(result: StabilityMap, path, title: str | None = None) -> Path:
    """Plot the least-damped mode's damping ratio with the stable region outlined (PNG).

    On a (k1, k3) map the classical rigid-body boundaries are drawn over it (dashed). Masked
    points (singular, non-physical hub inertia: ``result.status``) are grey and cross-hatched,
    with a legend entry giving their count.
    """
    from matplotlib.colors import TwoSlopeNorm
    from matplotlib.patches import Patch

    fig = Figure(figsize=(6.4, 6.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    x, y = result.values
    z = np.clip(result.min_damping, -1.0, 1.0)
    finite = z[np.isfinite(z)]
    lo = min(float(finite.min(initial=0.0)), -1e-9)
    hi = max(float(finite.max(initial=0.0)), 1e-9)
    cmap = matplotlib.colormaps["RdBu"].with_extremes(bad="0.75")  # masked points: grey
    z = np.ma.masked_where(~result.valid | np.isnan(z), z)
    mesh = ax.pcolormesh(x, y, z.T, shading="nearest", cmap=cmap, norm=TwoSlopeNorm(0.0, lo, hi))
    fig.colorbar(mesh, ax=ax, label="least-damped mode damping ratio")
    handles = []
    valid = result.valid.T
    if np.any(valid):
        st = np.ma.masked_where(~valid, result.stable.T.astype(float))
        if np.any(~st.filled(1.0).astype(bool)):
            ax.contourf(x, y, st, levels=[-0.5, 0.5], colors="none", hatches=["//"])
            handles.append(Patch(facecolor="none", hatch="//", label="unstable"))
        ax.contour(x, y, st, levels=[0.5], colors="k", linewidths=1.2)
    n_masked = int(np.sum(~valid))
    if n_masked:
        ax.contourf(x, y, (~valid).astype(float), levels=[0.5, 1.5], colors="none", hatches=["xx"])
        counts = {k: v for k, v in result.counts().items() if k != "ok" and v}
        why = ", ".join(f"{k}: {v}" for k, v in counts.items())
        handles.append(Patch(facecolor="0.75", hatch="xx", label=f"masked {n_masked} ({why})"))
    for values, set_scale in ((x, ax.set_xscale), (y, ax.set_yscale)):
        v = np.asarray(values)
        if np.all(v > 0) and len(v) > 2 and np.allclose(np.diff(np.log(v)), np.log(v[1] / v[0])):
            set_scale("log")
    if result.names == ("k1", "k3"):
        k = np.linspace(min(x), max(x), 400)
        ax.plot(k, k, "g--", lw=1, label="pitch: k1 = k3")
        ax.axhline(0.0, color="g", ls=":", lw=1)
        ax.axvline(0.0, color="g", ls=":", lw=1, label="roll-yaw: k1 k3 = 0")
        kk = np.linspace(-1.0 / 3.0 + 1e-9, -1e-9, 400)
        ax.plot(kk, classical_boundaries(kk), "m--", lw=1, label="DeBra-Delp curve")
        dy = (max(y) - min(y)) / max(len(y) - 1, 1) / 2  # whole edge cells (masked rows) shown
        ax.set_ylim(min(y) - dy, max(y) + dy)
    if handles or result.names == ("k1", "k3"):
        ax.legend(
            handles=ax.get_legend_handles_labels()[0] + handles,
            fontsize="small",
            loc="upper center",
            bbox_to_anchor=(0.5, -0.12),
            ncols=2,
        )
    ax.set_xlabel(result.names[0])
    ax.set_ylabel(result.names[1])
    ax.set_title(title or "stability map (hatched: unstable; black: boundary; grey: masked)")
    _save(fig, path)
    return Path(path)


def plot_fit(obs, curves: dict, times, path: str | Path) -> Path:
    """The data of a fit against model curves, one panel per observed variable.

    **Arguments:** `obs` the ``Observations``; `curves` {label: observables dict}, e.g. the
    initial guess and the fitted model (``flexsat._studies._fit.predicted_observables``) on
    `times` (s); `path` the PNG file.
    """
    names = obs.variables
    fig, axes = _new_figure(len(names), 2.6 * len(names) + 1.0)
    t = np.asarray(obs.times)
    times = np.asarray(times)
    styles = dict(zip(curves, ("--", "-", ":", "-.")))
    for ax, name in zip(axes, names):
        v = np.asarray(obs.values[name]).reshape(len(t), -1)
        w = np.asarray(obs.weights[name]).reshape(len(t), -1)
        for k in range(v.shape[1]):
            ok = w[:, k] > 0
            ax.plot(t[ok], v[ok, k], ".", ms=2, color="0.4", label="data" if k == 0 else None)
            for label, curve in curves.items():
                c = np.asarray(curve[name]).reshape(len(times), -1)[:, k]
                ax.plot(times, c, styles[label], lw=1, label=label if k == 0 else None)
        ax.set_ylabel(name)
        ax.legend(loc="upper right", fontsize="small")
    axes[0].set_title("fit: data, initial guess and fitted model")
    axes[-1].set_xlabel("time (s)")
    _save(fig, path)
    return Path(path)


def plot_design_convergence(result, path: str | Path) -> Path:
    """The objective (relative to its start) and the largest constraint violation per outer
    iteration of a ``DesignResult``."""
    fig, (ax,) = _new_figure(1, 3.5)
    k = np.arange(1, len(result.history) + 1)
    ax.plot(k, result.history, "o-", label="objective / start")
    ax.plot(k, result.violation_history, "s--", label="max constraint violation")
    ax.set_xlabel("outer iteration")
    ax.legend(fontsize="small")
    ax.set_title("design convergence")
    _save(fig, path)
    return Path(path)


def plot_librations(runs: dict, path: str | Path, title: str = "libration") -> Path:
    """Pitch, yaw and roll (deg) over time (orbits) of several runs {label: Trajectory}."""
    fig, axes = _new_figure(3, 7.0)
    for label, tr in runs.items():
        for ax, name in zip(axes, ("pitch", "yaw", "roll")):
            ax.plot(tr.time / float(tr.orbit.period), np.degrees(getattr(tr, name)), label=label)
            ax.set_ylabel(f"{name} (deg)")
    axes[0].legend(fontsize="small")
    axes[0].set_title(title)
    axes[-1].set_xlabel("time (orbits)")
    _save(fig, path)
    return Path(path)


def plot_sensitivity(rows, output: str, path: str | Path) -> Path:
    """Bar chart of normalized sensitivities d ln y / d ln p, `rows` as ``Sensitivity.ranked``."""
    fig, (ax,) = _new_figure(1, 4.0)
    labs = [r[0] for r in rows]
    vals = [0.0 if not np.isfinite(r[1]) else r[1] for r in rows]
    ax.barh(labs[::-1], vals[::-1])
    ax.set_xlabel(f"d ln {output} / d ln p")
    ax.set_title(f"sensitivity of {output}")
    _save(fig, path)
    return Path(path)


__all__ = [
    "plot_design_convergence",
    "plot_fit",
    "plot_librations",
    "plot_modes",
    "plot_monte_carlo",
    "plot_sensitivity",
    "plot_stability",
    "plot_trajectory",
]
