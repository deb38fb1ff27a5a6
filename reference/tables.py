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


def _trajectory_table(doc) -> list[str]:
    ks = doc["k_links"]
    case0 = next(iter(doc["cases"].values()))
    s = case0["solver"]
    rows = [
        "",
        f"2-orbit trajectories of the chain reduced to its booms' lowest "
        f"{case0['modes_per_plane']} cantilever mode{'s' * (case0['modes_per_plane'] > 1)} per "
        "plane (`reference/reduced.py`; "
        f"{s['name']}, rtol {s['rtol']:g}, atol {s['atol']:g}): pitch, yaw, roll (rad) at the "
        "end; the observed order and the error estimate are the largest over the run and the "
        "three angles; the booms' imprint is the largest difference from the rigid satellite:",
        "",
        "| case | e | steps per K | "
        + " | ".join(f"K = {k}" for k in ks)
        + " | extrapolated | observed order | error estimate (rad) | booms' imprint (rad) |",
        "| --- | --- | --- | " + " | ".join("---" for _ in ks) + " | --- | --- | --- | --- |",
    ]
    for name, case in doc["cases"].items():
        a = case["per_k"]["angles_rad"]
        ext = case["extrapolated_angles_rad"][-1]

        def angles(v):
            return "(" + ", ".join(f"{x:.9f}" for x in v) + ")"

        rows.append(
            f"| {name} | {case['satellite']['orbit']['eccentricity']} | "
            f"{', '.join(map(str, case['steps']))} | "
            + " | ".join(angles(a[j][-1]) for j in range(len(ks)))
            + f" | {angles(ext)} | {min(case['observed_order']):.2f} to "
            f"{max(case['observed_order']):.2f} | {max(case['max_error_estimate_rad']):.1e} | "
            f"{max(case['max_flexible_effect_rad']):.1e} |"
        )
    return rows


def render(data: Path, doc_path: Path) -> None:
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
    table = "\n".join(rows).strip()
    text = doc_path.read_text(encoding="utf-8")
    if BEGIN not in text or END not in text:
        raise SystemExit(f"{doc_path}: no {BEGIN} ... {END} markers")
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    write_text(doc_path, f"{head}{BEGIN}\n{table}\n{END}{tail}")
    print(f"wrote {doc_path}")
