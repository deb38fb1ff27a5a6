"""Regenerate the benchmark tables of the documentation from ``benchmarks/results/*.json``.

Run from the repository root: ``python -m benchmarks tables``. Each table sits in
``docs/benchmarks.md`` between ``<!-- table:NAME -->`` and ``<!-- /table:NAME -->``; only the
tables whose JSON exists are rewritten (the file is replaced atomically).
"""

from __future__ import annotations

import json
from pathlib import Path

from flexsat._interface._files import write_text

from ._common import RESULTS

PAGE = Path(__file__).resolve().parents[1] / "docs" / "benchmarks.md"


def solvers_table(data: dict) -> str:
    lines = [
        "| satellite | n | solver | rtol | steps | ms / orbit | angle error (rad) "
        "| tip error (of max) | Monte Carlo, 1 process (samples/s) | 2 workers (samples/s) "
        "| fixed steps |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in data["rows"]:
        pool = r.get("mc2_samples_per_s")
        lines.append(
            f"| {r['satellite']} | {r['n_modes']} | {r['solver']} | {r['rtol']:.0e} "
            f"| {r['steps']} | {r['orbit_wall_ms']:.1f} | {r['angle_error_rad']:.1e} "
            f"| {100 * r['tip_error_rel']:.2f}% | {r['mc_samples_per_s']:.1f} "
            f"| {'-' if pool is None else f'{pool:.1f}'} | {r['mc_fixed_steps'] or '-'} |"
        )
    m = data["machine"]
    lines.append("")
    lines.append(
        f"Machine: {m['cpu']}, {m['cores']} cores, jax {m['jax']} ({m['backend']}, {m['dtype']})."
    )
    return "\n".join(lines)


TABLES = {"solvers": solvers_table}


def render(text: str) -> str:
    """`text` with every table whose results exist rewritten between its markers."""
    for name, table in TABLES.items():
        source = RESULTS / f"{name}.json"
        start, end = f"<!-- table:{name} -->", f"<!-- /table:{name} -->"
        if not source.exists() or start not in text:
            continue
        head, rest = text.split(start, 1)
        _, tail = rest.split(end, 1)
        body = table(json.loads(source.read_text(encoding="utf-8")))
        text = f"{head}{start}\n{body}\n{end}{tail}"
    return text


def main(argv=None) -> int:
    text = render(PAGE.read_text(encoding="utf-8"))
    write_text(PAGE, text)
    print(f"{PAGE.relative_to(PAGE.parents[1])}: tables {', '.join(TABLES)} from {RESULTS}")
    return 0
