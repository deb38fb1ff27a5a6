"""Reports of Monte Carlo stores: percentiles of the summaries, capture probability, plots."""

from __future__ import annotations

import math
from collections import Counter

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
    that ran (failed samples count as not captured), with its 95 % Wilson interval. The samples
    of chunks not marked done are not read (``open_monte_carlo``); ``skipped`` counts them.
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
        "skipped": int(ds.attrs.get("samples_skipped", 0)),
        "skipped_chunks": int(ds.attrs.get("chunks_skipped", 0)),
        "statistics": stats,
        "units": {
            "capture_probability": "1",
            "capture_probability_95": "1",
            **{f"statistics.{name}": unit or "1" for name, unit, _ in _ROWS},
        },
    }


# The printed report's unit of a quantity the summary (and its JSON) gives in SI: the unit of
# the terminal and the figures (a tip deflection in mm, as the report's histogram).
_PRINTED = {"m": ("mm", 1e3)}


def monte_carlo_report(ds) -> str:
    """The printed report of a Monte Carlo dataset (tip deflections in mm; the summary's JSON
    keeps m)."""
    s = summarize_monte_carlo(ds)
    n, k = s["skipped"], s["skipped_chunks"]
    skipped = (
        f"; {n} sample{'s' * (n != 1)} of {k} chunk{'s' * (k != 1)} not marked done "
        f"{'were' if n != 1 else 'was'} skipped"
    )
    lines = [
        f"samples      {s['ran']} of {s['samples']} run"
        + ("" if s["complete"] else f" (INCOMPLETE: resume with the same command{skipped})"),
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
        unit, scale = _PRINTED.get(row["unit"], (row["unit"], 1.0))
        lines.append(
            f"{name:<34}{unit:>5}"
            + "".join(f"{scale * row[f'p{p}']:>11.4g}" for p in PERCENTILES)
            + f"{scale * row['max']:>11.4g}"
        )
    return "\n".join(lines)


__all__ = ["monte_carlo_report", "summarize_monte_carlo"]
