"""The built-in default satellite over two orbits, as `flexsat simulate` draws it
(docs/figures/simulate.png, the README's figure).

Run from the repository root: ``python docs/figures/make_simulate.py`` (~30 s on two cores).
"""

import tempfile
from pathlib import Path

from flexsat.cli import main

out = Path(__file__).with_name("simulate.png")
with tempfile.TemporaryDirectory() as tmp:
    assert main(["simulate", "--out", str(Path(tmp) / "run.nc"), "--plot", str(out)]) == 0
print(out)
