"""Every figure flexsat draws, written as PNG files: results datasets, natural modes, Monte
Carlo reports, stability maps, fits, designs and sensitivities.

Figures are drawn on the Agg canvas directly (``matplotlib.figure.Figure``), never through
``pyplot``: nothing here changes matplotlib's global state or its selected backend.
"""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from ._files import write_bytes
from .._physics._attitude import ORIENTATION_LABELS
from .._physics._observables import tip_deflection_norm
from .._studies._report import summarize_monte_carlo
from .._studies._stability import StabilityMap, classical_boundaries


def _save(fig: Figure, path: Path) -> None:
    """Write the figure as PNG, drawn in memory, then atomically
    (``flexsat._interface._files.write_bytes``; a failure is one ``WriteError``)."""
    buffer = io.BytesIO()
    fig.savefig(buffer, dpi=110, format="png")
    write_bytes(path, buffer.getbuffer())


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


def _unwrapped(angle) -> np.ndarray:
    """An angle (rad) without the 2 pi jumps of its wrap to (-pi, pi] (``np.unwrap``): a pitch
    that tumbles through +-180 deg is drawn as a continuing line, not a jump."""
    a = np.asarray(angle, dtype=float)
    finite = np.isfinite(a)
    out = a.copy()
    out[finite] = np.unwrap(a[finite])
    return out


def plot_trajectory(ds, path: str | Path) -> Path:
    """Plot libration angles, boom tip deflections and the Jacobi integral's drift.

    The angles are unwrapped (``np.unwrap``; the axis label says so): a run that tumbles shows
    pitch growing past +-180 deg instead of jumping by 360 deg.

    **Arguments:**

    - `ds`: a results dataset (``flexsat.io``: ``Trajectory.to_xarray()`` or ``load_results``).
    - `path`: the PNG file to write.

    **Returns:** the path written.
    """
    path = Path(path)
    _save(trajectory_figure(ds), path)
    return path


def trajectory_figure(ds) -> Figure:
    """The figure of ``plot_trajectory`` (not written)."""
    t, t_label = _time_axis(ds)
    fig, (ax_ang, ax_tip, ax_jac) = _new_figure(3, 9.0)

    for name in ("pitch", "yaw", "roll"):
        ax_ang.plot(t, np.degrees(_unwrapped(ds[name])), label=name)
    ax_ang.set_ylabel("angle (deg, unwrapped)")
    label = ORIENTATION_LABELS.get(ds.attrs.get("orientation"))
    ax_ang.set_title("libration from the nominal attitude" + (f" ({label})" if label else ""))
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
    scale, unit = 1e3, "mm"  # the terminal's unit too (files keep m)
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
    return fig


def common_time_grid(runs: dict, interpolate: bool = False) -> np.ndarray:
    """The time grid (s) several results datasets share: the first run's.

    **Raises:** ``ValueError`` naming the runs whose time grids differ from the first's (to
    relative 1e-9 of its span), unless `interpolate`; then the grid is the first run's times
    inside every run's span (the others are interpolated linearly onto it by ``plot_runs``).
    """
    labels = list(runs)
    t0 = np.asarray(runs[labels[0]]["time"], dtype=float)
    span = max(float(t0[-1] - t0[0]), 1e-300)
    differ = []
    for lab in labels[1:]:
        t = np.asarray(runs[lab]["time"], dtype=float)
        if t.shape != t0.shape or np.max(np.abs(t - t0)) > 1e-9 * span:
            differ.append(lab)
    if not differ:
        return t0
    if not interpolate:
        raise ValueError(
            f"time grids differ: {', '.join(differ)} vs {labels[0]} (length or times); "
            "give runs saved at the same times, or --interpolate to compare on the first run's "
            "times"
        )
    lo = max(float(np.asarray(runs[lab]["time"])[0]) for lab in labels)
    hi = min(float(np.asarray(runs[lab]["time"])[-1]) for lab in labels)
    inside = (t0 >= lo) & (t0 <= hi)
    if inside.sum() < 2:
        raise ValueError(f"time grids: the runs {', '.join(labels)} do not overlap in time")
    return t0[inside]


def _run_series(ds, name: str, t) -> np.ndarray:
    """A run's series on `t`: pitch, yaw, roll in deg (unwrapped); tip_deflection: |boom 1| (mm)."""
    tr = np.asarray(ds["time"], dtype=float)
    if name == "tip_deflection":
        v = 1e3 * tip_deflection_norm(np.asarray(ds["tip_deflection"], dtype=float))[:, 0]
    else:
        v = np.degrees(_unwrapped(ds[name]))
    if v.shape == t.shape and np.array_equal(tr, t):
        return v
    return np.interp(t, tr, v)


def plot_runs(runs: dict, path: str | Path, interpolate: bool = False) -> Path:
    """Overlay several results datasets and plot their differences from the first.

    **Arguments:** `runs` {label: results dataset} (the first is the reference); `path` the PNG
    file; `interpolate`: compare runs saved at different times on the first run's times (linear
    interpolation; ``common_time_grid``), else such runs are refused.

    Left column: pitch, yaw, roll (deg, unwrapped) and the magnitude of boom 1's tip deflection
    (mm) of every run; right column: each later run minus the first, on the common time grid.

    **Raises:** ``ValueError`` for fewer than two runs or mismatched time grids.
    """
    path = Path(path)
    _save(runs_figure(runs, interpolate), path)
    return path


def runs_figure(runs: dict, interpolate: bool = False) -> Figure:
    """The figure of ``plot_runs`` (not written)."""
    if len(runs) < 2:
        raise ValueError("plot_runs: give at least two runs to compare")
    labels = list(runs)
    t = common_time_grid(runs, interpolate)
    periods = {float(ds.attrs.get("orbital_period_s", 0.0)) for ds in runs.values()}
    if len(periods) == 1 and next(iter(periods)) > 0:
        x, x_label = t / next(iter(periods)), "time (orbits)"
    else:
        x, x_label = t, "time (s)"
    names = (("pitch", "deg"), ("yaw", "deg"), ("roll", "deg"), ("tip_deflection", "mm"))
    fig = Figure(figsize=(12.0, 10.0), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(names), 2, sharex=True)
    ref = labels[0]
    for row, (name, unit) in enumerate(names):
        series = {lab: _run_series(ds, name, t) for lab, ds in runs.items()}
        what = "|boom 1 tip deflection|" if name == "tip_deflection" else name
        for i, lab in enumerate(labels):
            axes[row, 0].plot(x, series[lab], color=f"C{i}", lw=1.2, label=lab)
            if i:
                axes[row, 1].plot(x, series[lab] - series[ref], color=f"C{i}", lw=1.2, label=lab)
        axes[row, 0].set_ylabel(f"{what} ({unit})")
        axes[row, 1].set_ylabel(f"{what} - {ref} ({unit})")
        for ax in axes[row]:
            ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize="small", loc="upper right")
    axes[0, 1].legend(fontsize="small", loc="upper right")
    axes[0, 0].set_title("runs overlaid (angles unwrapped)")
    grid = "first run's times, interpolated" if interpolate else "common time grid"
    axes[0, 1].set_title(f"difference from {ref} ({grid})")
    axes[-1, 0].set_xlabel(x_label)
    axes[-1, 1].set_xlabel(x_label)
    return fig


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
    real = np.asarray(getattr(modes, "is_real", np.zeros(len(freq), bool)))
    for yi, r, z, is_real in zip(y, ratio, zeta, real):
        # A real root is a rate, not a frequency: say so instead of "zeta = -1".
        text = (
            f"  {modes.describe(int(yi))} (|lambda| / n = {r:.3g})"
            if is_real
            else (f"  {r:.3g} n, zeta = {z:.2g}")
        )
        ax.text(r, yi, text, va="center", fontsize="x-small")
    ax.set_xlabel("frequency / orbital rate (a real root: |lambda| / n, a rate)")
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
    for ax in (axes[0, 1], axes[1, 0]):  # sample counts: whole numbers
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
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


# The observables a fit figure draws, each in its one display unit (the terminal's too; files
# keep SI): angles in deg, tip deflections in mm. A fit to other variables (omega, modal_q,
# modal_qdot: internal states) is judged by these; the title names the ones not drawn.
_FIT_OBSERVABLES = {
    "pitch": ("deg", np.degrees),
    "yaw": ("deg", np.degrees),
    "roll": ("deg", np.degrees),
    "tip_deflection": ("mm", lambda x: 1e3 * np.asarray(x)),
}
# How each curve of a fit figure is drawn: the guess dashed and translucent, on top of the fit
# (a good guess lies on the fit and would otherwise be hidden under it).
_CURVE_STYLES = {
    "initial guess": {"color": "tab:orange", "ls": "--", "lw": 1.3, "alpha": 0.85, "zorder": 4},
    "fit": {"color": "tab:blue", "ls": "-", "lw": 1.6, "zorder": 3},
}


def plot_fit(obs, curves: dict, times, path: str | Path, fit_at_data: dict | None = None) -> Path:
    """The observed and modelled observables of a fit, and the residuals, two panels each.

    **Arguments:** `obs` the ``Observations``; `curves` {label: observables dict}, e.g. the
    initial guess and the fitted model (``flexsat._studies._fit.predicted_observables``) on
    `times` (s); `path` the PNG file; `fit_at_data` the fitted model's observables at
    ``obs.times`` (the residual panel's data minus fit; without it, the ``"fit"`` curve
    interpolated to the data times, or no residual panel if there is no ``"fit"`` curve).

    The panels are the observed ones of pitch, yaw, roll (deg) and the tip deflection (mm; the
    components along the body axes that move), each with its residual panel (data - fit)
    below; variables fitted but not drawn (``omega``, ``modal_q``, ...) are named in the title.
    Data are dots, the initial guess a dashed line drawn over the fit's solid line.
    """
    _save(fit_figure(obs, curves, times, fit_at_data), path)
    return Path(path)


def _components(name: str, a, t_len: int) -> tuple[np.ndarray, list[str]]:
    """`a` as (time, component) columns and their names (a tip deflection: boom and body axis)."""
    a = np.asarray(a, dtype=float).reshape(t_len, -1)
    if name != "tip_deflection":
        return a, [name]
    return a, [f"boom {b + 1} x{k + 1}" for b in range(2) for k in range(3)]


def fit_figure(obs, curves: dict, times, fit_at_data: dict | None = None) -> Figure:
    """The figure of ``plot_fit`` (not written)."""
    t, times = np.asarray(obs.times), np.asarray(times)
    names = [n for n in _FIT_OBSERVABLES if n in obs.values]
    hidden = [n for n in obs.variables if n not in _FIT_OBSERVABLES]
    fit_curve = curves.get("fit")
    if not names:  # fitted to internal states only: the model's observables, without data
        names = [n for n in _FIT_OBSERVABLES if all(n in c for c in curves.values())]
    if fit_at_data is None and fit_curve is not None:
        fit_at_data = {}
        for name in names:
            c = np.asarray(fit_curve[name]).reshape(len(times), -1)
            fit_at_data[name] = np.stack([np.interp(t, times, col) for col in c.T], axis=1)
    rows = 2 if fit_at_data is not None and any(n in obs.values for n in names) else 1
    fig = Figure(
        figsize=(9.0, 0.8 + (2.6 if rows == 2 else 1.9) * len(names)), layout="constrained"
    )
    FigureCanvasAgg(fig)
    ratios = [3, 1.1] * len(names) if rows == 2 else [1] * len(names)
    axes = np.atleast_1d(
        fig.subplots(rows * len(names), 1, sharex=True, gridspec_kw={"height_ratios": ratios})
    )
    for j, name in enumerate(names):
        ax = axes[rows * j]
        unit, conv = _FIT_OBSERVABLES[name]
        model = {lab: _components(name, conv(c[name]), len(times))[0] for lab, c in curves.items()}
        if name in obs.values:
            v, labels = _components(name, conv(obs.values[name]), len(t))
            w = np.asarray(obs.weights[name]).reshape(len(t), -1) > 0
        else:
            v, labels = _components(name, conv(next(iter(curves.values()))[name]), len(times))
            w = np.zeros((len(t), v.shape[1]), bool)
        # The components that move (a tip's axial shortening is second order: left out).
        span = np.ptp(np.concatenate([v[w.any(axis=1)], *model.values()]), axis=0)
        shown = [k for k in range(v.shape[1]) if span[k] > 1e-3 * max(span.max(), 1e-300)]
        one = len(shown) == 1
        for n_k, k in enumerate(shown):
            colour = "k" if one else f"C{n_k}"
            data_label = "data" if one else None
            ax.plot(t[w[:, k]], v[w[:, k], k], ".", ms=3, color=colour, zorder=5, label=data_label)
            for lab, c in model.items():
                style = {
                    **_CURVE_STYLES.get(lab, {"ls": ":"}),
                    **({} if one else {"color": colour}),
                }
                label = lab if one else (labels[k] if lab == "fit" else None)
                ax.plot(times, c[:, k], **style, label=label)
        if not one:  # the kinds of curve, in grey beside the components' colours
            kinds = {"data": {"ls": "none", "marker": "."}, **_CURVE_STYLES}
            for lab in ("data", *model):
                style = {
                    s: x for s, x in kinds.get(lab, {"ls": ":"}).items() if s in ("ls", "marker")
                }
                ax.plot([], [], color="0.3", label=lab, **style)
        ax.set_ylabel(f"{name.replace('_', ' ')} ({unit})")
        ax.legend(loc="upper right", fontsize="small", ncols=1 if one else 2)
        ax.grid(True, alpha=0.3)
        if rows == 2:
            ax_r = axes[rows * j + 1]
            if name in obs.values:
                f = _components(name, conv(fit_at_data[name]), len(t))[0]
                for n_k, k in enumerate(shown):
                    ok = w[:, k]
                    colour = "tab:blue" if one else f"C{n_k}"
                    ax_r.plot(t[ok], v[ok, k] - f[ok, k], ".", ms=3, color=colour)
            ax_r.axhline(0.0, color="0.5", lw=0.8)
            ax_r.set_ylabel(f"data - fit ({unit})", fontsize="small")
            ax_r.grid(True, alpha=0.3)
    title = "fit: data, initial guess (dashed) and fitted model; residuals (data - fit) below"
    if hidden:
        title += "\nalso fitted, not drawn: " + ", ".join(hidden)
    axes[0].set_title(title)
    axes[-1].set_xlabel("time (s)")
    return fig


def plot_design_convergence(result, path: str | Path) -> Path:
    """The objective (relative to its start) and the largest constraint violation per outer
    iteration of a ``DesignResult`` (iteration 0: the start), and the bounds the optimum sits
    on (named in the title)."""
    _save(design_convergence_figure(result), path)
    return Path(path)


def design_convergence_figure(result) -> Figure:
    """The figure of ``plot_design_convergence`` (not written)."""
    fig, (ax_f, ax_g) = _new_figure(2, 5.0)
    k = np.arange(0, len(result.history) + 1)
    ax_f.plot(k, [1.0, *result.history], "o-", color="tab:blue")
    ax_f.set_ylabel(f"objective / start ({getattr(result, 'objective_name', '') or 'objective'})")
    viol = [float(getattr(result, "violation_initial", 0.0)), *result.violation_history]
    ax_g.plot(k, viol, "s--", color="tab:red")
    ax_g.set_ylabel("max constraint violation (normalized g, 1)")
    if max(viol) > 0:
        ax_g.set_yscale("symlog", linthresh=1e-6)
    ax_g.set_xlabel("outer iteration (0: start)")
    ax_g.set_xticks(k)
    bounds = list(getattr(result, "active_bounds", []))
    title = "design convergence" + (": on bounds " + ", ".join(bounds) if bounds else "")
    ax_f.set_title(title)
    for ax in (ax_f, ax_g):
        ax.grid(True, alpha=0.3)
    return fig


def plot_librations(runs: dict, path: str | Path, title: str = "libration") -> Path:
    """Pitch, yaw and roll (deg) over time (orbits) of several runs {label: Trajectory}."""
    fig, axes = _new_figure(3, 7.0)
    for label, tr in runs.items():
        for ax, name in zip(axes, ("pitch", "yaw", "roll")):
            ax.plot(
                tr.time / float(tr.orbit.period),
                np.degrees(_unwrapped(getattr(tr, name))),
                label=label,
            )
            ax.set_ylabel(f"{name} (deg, unwrapped)")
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
    "common_time_grid",
    "design_convergence_figure",
    "fit_figure",
    "runs_figure",
    "trajectory_figure",
    "plot_design_convergence",
    "plot_fit",
    "plot_librations",
    "plot_modes",
    "plot_monte_carlo",
    "plot_runs",
    "plot_sensitivity",
    "plot_stability",
    "plot_trajectory",
]
