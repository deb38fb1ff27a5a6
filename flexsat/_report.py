"""Reports of Monte Carlo stores: percentiles of the summaries, capture probability, plots."""

from __future__ import annotations

import math
from collections import Counter
from pathlib import Path

import numpy as np

PERCENTILES = (1, 5, 50, 95, 99)
_ROWS = (
    ("max_pointing_error", "deg", np.degrees),
    ("rms_pointing_error", "deg", np.degrees),
    ("final_libration_amplitude", "deg", np.degrees),
    ("max_tip_deflection", "m", lambda x: x),
    ("num_steps", "", lambda x: x),
)


def _wilson(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """The Wilson score interval (95 %) of a binomial proportion k / n."""
    if n == 0:
        return math.nan, math.nan
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    # Exactly, lo <= p <= hi; clamp the rounding at p = 0 and p = 1 (centre +- half is 0 or 1
    # only to the last few ulps there).
    return min(max(centre - half, 0.0), p), max(min(centre + half, 1.0), p)


def summarize_monte_carlo(ds) -> dict:
    """Statistics of a Monte Carlo dataset (``flexsat.open_monte_carlo``) as a dict.

    Percentiles are over the successful samples; the capture probability is over the samples
    that ran (failed samples count as not captured), with its 95 % Wilson interval.
    """
    result = np.asarray(ds["result"].values)
    ran = result >= 0
    ok = result == 0
    captured = np.asarray(ds["captured"].values) & ran
    n_ran, n_ok = int(ran.sum()), int(ok.sum())
    stats = {}
    for name, unit, conv in _ROWS:
        v = np.asarray(ds[name].values, float)[ok]
        stats[name] = {
            "unit": unit,
            "mean": float(conv(v.mean())) if n_ok else math.nan,
            **{
                f"p{p}": float(conv(np.percentile(v, p))) if n_ok else math.nan for p in PERCENTILES
            },
            "max": float(conv(v.max())) if n_ok else math.nan,
        }
    reasons = Counter(str(f).split(":")[0] for f in np.asarray(ds["failure"].values)[ran & ~ok])
    lo, hi = _wilson(int(captured.sum()), n_ran)
    return {
        "samples": int(ds.attrs.get("samples", len(result))),
        "ran": n_ran,
        "succeeded": n_ok,
        "failed": n_ran - n_ok,
        "failure_kinds": dict(reasons),
        "captured": int(captured.sum()),
        "capture_probability": captured.sum() / n_ran if n_ran else math.nan,
        "capture_probability_95": (lo, hi),
        "complete": bool(ds.attrs.get("complete", True)),
        "statistics": stats,
    }


def monte_carlo_report(ds) -> str:
    """The printed report of a Monte Carlo dataset."""
    s = summarize_monte_carlo(ds)
    lines = [
        f"samples      {s['ran']} of {s['samples']} run"
        + ("" if s["complete"] else " (INCOMPLETE: resume with the same command)"),
        f"succeeded    {s['succeeded']}, failed {s['failed']}"
        + (
            " (" + ", ".join(f"{k}: {v}" for k, v in sorted(s["failure_kinds"].items())) + ")"
            if s["failed"]
            else ""
        ),
        (
            f"captured     {s['captured']} of {s['ran']}: "
            f"P(capture) = {s['capture_probability']:.4g}"
            f" (95% interval {s['capture_probability_95'][0]:.4g} to "
            f"{s['capture_probability_95'][1]:.4g}; threshold "
            f"{math.degrees(float(ds.attrs.get('capture_threshold_rad', math.nan))):.4g} deg)"
        ),
        "",
        f"{'summary (successful samples)':<34}{'unit':>5}"
        + "".join(f"{'p' + str(p):>11}" for p in PERCENTILES)
        + f"{'max':>11}",
    ]
    for name, row in s["statistics"].items():
        lines.append(
            f"{name:<34}{row['unit']:>5}"
            + "".join(f"{row[f'p{p}']:>11.4g}" for p in PERCENTILES)
            + f"{row['max']:>11.4g}"
        )
    return "\n".join(lines)


def plot_monte_carlo(ds, path: str | Path) -> Path:
    """Write the report figure: pointing-error envelopes over time, histograms of the tip
    deflection and the maximum pointing error, and the capture probability (PNG)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    s = summarize_monte_carlo(ds)
    ok = np.asarray(ds["result"].values) == 0
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5), constrained_layout=True)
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
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


__all__ = ["monte_carlo_report", "plot_monte_carlo", "summarize_monte_carlo"]
