"""Render the cached reference results as Markdown tables in docs/verification.md."""

from __future__ import annotations

import json
from pathlib import Path

from flexsat._interface._files import write_text

BEGIN, END = "<!-- table:reference -->", "<!-- /table:reference -->"


def _load(data: Path, name: str):
    path = data / f"{name}.json"
    return json.loads(path.read_text(encoding="utf-8")) if path.exists() else None


def _modes_table(doc) -> list[str]:
    ks = doc["k_links"]
    rows = [
        f"Natural frequencies (rad/s), chains of K = {', '.join(map(str, ks))} links per boom, "
        "Richardson-extrapolated at order 2 from the two finest (the observed order from the "
        "three finest; the error estimate as in `reference/cases.py`):",
        "",
        "| case | mode | "
        + " | ".join(f"K = {k}" for k in ks)
        + " | extrapolated | observed order | error estimate (relative) |",
        "| --- | --- | " + " | ".join("---" for _ in ks) + " | --- | --- | --- |",
    ]
    for name, case in doc["cases"].items():
        f = case["per_k"]["frequencies_rad_s"]
        for i, ext in enumerate(case["extrapolated_frequencies_rad_s"][:8]):
            order = case["observed_order"][i]
            rows.append(
                f"| {name} | {i + 1} | "
                + " | ".join(f"{f[j][i]:.9g}" for j in range(len(ks)))
                + f" | {ext:.10g} | {order:.2f} | {case['error_estimate_rad_s'][i] / ext:.1e} |"
            )
    return rows


def _static_table(doc) -> list[str]:
    ks = doc["k_links"]
    rows = [
        "",
        "Static tip deflection of boom 1 (m, body axes x1, x3) at the relative equilibrium:",
        "",
        "| case | EJ (N m^2) | "
        + " | ".join(f"K = {k}" for k in ks)
        + " | extrapolated | of L | observed order | error estimate (m) |",
        "| --- | --- | " + " | ".join("---" for _ in ks) + " | --- | --- | --- | --- |",
    ]
    for name, case in doc["cases"].items():
        t = case["per_k"]["tip_deflection_m"]
        e = case["extrapolated_tip_deflection_m"]
        err = max(case["error_estimate_m"])
        order = case["observed_order"][0]
        rows.append(
            f"| {name} | {case['satellite']['booms']['bending_stiffness']} | "
            + " | ".join(f"({t[j][0]:.6f}, {t[j][2]:.6f})" for j in range(len(ks)))
            + f" | ({e[0]:.8f}, {e[2]:.8f}) | {100 * case['deflection_over_length']:.2f}% | "
            f"{order:.2f} | {err:.1e} |"
        )
    return rows


ANGLE_NAMES = ("pitch", "yaw", "roll")


def _trajectory_table(doc) -> list[str]:
    ks = doc["k_links"]
    case0 = next(iter(doc["cases"].values()))
    s = case0["solver"]
    spans = ", ".join(f"{a}-{b}-{c}" for a, b, c in zip(ks, ks[1:], ks[2:]))
    rows = [
        "",
        f"2-orbit trajectories of the chain reduced to its booms' lowest "
        f"{case0['modes_per_plane']} cantilever mode{'s' * (case0['modes_per_plane'] > 1)} per "
        "plane (`reference/reduced.py`; "
        f"{s['name']}, rtol {s['rtol']:g}, atol {s['atol']:g}), each angle apart: its value (rad) "
        "at the end of the run at each K and extrapolated (order 2, the two finest); the observed "
        f"order of the runs (K = {spans}) and of the extrapolations, from the largest changes "
        "over the run; the extrapolation's error estimate (from that order, "
        "`reference/cases.py`); the booms' imprint (the largest difference from the rigid "
        "satellite over the run) and the share of it the estimate is:",
        "",
        "| case | e | angle | steps per K | "
        + " | ".join(f"K = {k}" for k in ks)
        + " | extrapolated | observed order | extrapolation order | error estimate (rad) "
        "| booms' imprint (rad) | estimate / imprint |",
        "| --- | --- | --- | --- | "
        + " | ".join("---" for _ in ks)
        + " | --- | --- | --- | --- | --- | --- |",
    ]
    for name, case in doc["cases"].items():
        a = case["per_k"]["angles_rad"]
        ext = case["extrapolated_angles_rad"][-1]
        for i, angle in enumerate(ANGLE_NAMES):
            orders = ", ".join(f"{row[i]:.2f}" for row in case["observed_order"])
            err, imprint = case["error_estimate_rad"][i], case["imprint_rad"][i]
            rows.append(
                f"| {name} | {case['satellite']['orbit']['eccentricity']} | {angle} | "
                f"{', '.join(map(str, case['steps'])) if i == 0 else ''} | "
                + " | ".join(f"{a[j][-1][i]:.10f}" for j in range(len(ks)))
                + f" | {ext[i]:.10f} | {orders} | {case['extrapolation_order'][i]:.2f} | "
                f"{err:.1e} | {imprint:.2e} | {100 * err / imprint:.2g}% |"
            )
    return rows


def table_text(data: Path) -> str:
    """The Markdown of every part's table rendered from the JSON under `data`."""
    rows: list[str] = []
    for name, fn in (
        ("modes", _modes_table),
        ("static", _static_table),
        ("trajectory", _trajectory_table),
    ):
        doc = _load(data, name)
        if doc is not None:
            rows += fn(doc)
            rows.append("")
            rows.append(f"({name}: {doc['machine']}; {doc['seconds']:.0f} s in all.)")
    return "\n".join(rows).strip()


def quoted_table(text: str) -> str:
    """The tables a page holds between the markers (what ``render`` last wrote there)."""
    if BEGIN not in text or END not in text:
        raise SystemExit(f"no {BEGIN} ... {END} markers")
    return text.split(BEGIN, 1)[1].split(END, 1)[0].strip()


def render(data: Path, doc_path: Path) -> None:
    """Write the tables of the JSON under `data` between the markers of `doc_path`."""
    text = doc_path.read_text(encoding="utf-8")
    if BEGIN not in text or END not in text:
        raise SystemExit(f"{doc_path}: no {BEGIN} ... {END} markers")
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    write_text(doc_path, f"{head}{BEGIN}\n{table_text(data)}\n{END}{tail}")
    print(f"wrote {doc_path}")
