"""Atomic outputs and output-path checks (``flexsat._interface._files``), and their use by the writers.

The guarantee: a process killed at any instant (``kill -9``) leaves under the final name either
the old file or the complete new one. It is tested by killing, at random instants, a process
that rewrites one file in a loop with alternating contents, then reading what is left.
"""

from __future__ import annotations

import json
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from flexsat._interface import _files
from flexsat.io import ENGINE, save_results, write_json


def test_atomic_output_keeps_the_old_file_on_an_error(tmp_path):
    target = tmp_path / "r.json"
    target.write_text("old")
    with pytest.raises(RuntimeError), _files.atomic_output(target) as tmp:
        tmp.write_text("partial")
        raise RuntimeError("the writer failed half-way")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json"]  # no temporary left


def test_atomic_output_replaces_the_file_not_its_content(tmp_path):
    # A new inode: a reader holding the old file keeps reading the old content.
    target = tmp_path / "r.json"
    target.write_text("old")
    before = target.stat().st_ino
    write_json({"a": 1}, target)
    assert target.stat().st_ino != before
    assert json.loads(target.read_text()) == {"a": 1}
    assert target.stat().st_mode & 0o777 == 0o666 & ~_files._umask()


def test_abandon_removes_temporaries_and_refuses_new_ones(tmp_path):
    target = tmp_path / "r.nc"
    with pytest.raises(KeyboardInterrupt):
        with _files.atomic_output(target) as tmp:
            tmp.write_text("partial")
            assert _files.abandon() == [tmp]
            assert not tmp.exists()
            with _files.atomic_output(tmp_path / "other.nc"):
                pass
    _files._CLOSING.clear()
    assert list(tmp_path.iterdir()) == []


_WRITER = textwrap.dedent(
    """
    import sys
    import numpy as np
    import xarray as xr
    from flexsat.io import save_results, write_json
    from flexsat._interface._plots import _new_figure, _save

    kind, path = sys.argv[1], sys.argv[2]
    print("ready", flush=True)
    for i in range(10**6):
        value = i % 2
        if kind == "nc":
            ds = xr.Dataset({"x": ("t", np.full(200_000, float(value)))})
            save_results(ds, path)
        elif kind == "json":
            write_json({"value": value, "pad": [value] * 200_000}, path)
        else:
            fig, ax = _new_figure(1, 3.0)
            ax[0].plot(np.arange(2000) * value)
            _save(fig, path)
    """
)


def _complete(kind: str, path: Path) -> bool:
    if kind == "nc":
        with xr.open_dataset(path, engine=ENGINE) as ds:
            x = ds["x"].values
        return x.shape == (200_000,) and len(np.unique(x)) == 1
    if kind == "json":
        data = json.loads(path.read_text())
        return len(data["pad"]) == 200_000
    from matplotlib.image import imread

    return imread(path).ndim == 3


@pytest.mark.verify
def test_kill_9_at_random_instants_never_leaves_a_partial_file(tmp_path):
    rng = random.Random(12)
    for trial, kind in enumerate(["nc", "json", "png"] * 2):
        target = tmp_path / f"out.{kind}"
        proc = subprocess.Popen(  # noqa: S603
            [sys.executable, "-c", _WRITER, kind, str(target)],
            stdout=subprocess.PIPE,
            text=True,
        )
        assert proc.stdout.readline().strip() == "ready"
        deadline = time.monotonic() + 60
        while not target.exists() and time.monotonic() < deadline:
            time.sleep(0.01)
        time.sleep(rng.uniform(0.0, 0.6))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        assert _complete(kind, target), f"trial {trial}: a partial {kind} file under the name"


def test_check_outputs_refuses_what_cannot_work(tmp_path):
    config = tmp_path / "c.toml"
    config.write_text("")
    with pytest.raises(ValueError, match="--out .*is the config"):
        _files.check_outputs({"--out": config}, {"config": config})
    with pytest.raises(ValueError, match="--plot .*is also the --out file"):
        _files.check_outputs({"--out": tmp_path / "r.png", "--plot": tmp_path / "r.png"})
    with pytest.raises(ValueError, match="--out .*is a directory"):
        _files.check_outputs({"--out": tmp_path})
    with pytest.raises(FileNotFoundError, match="output folder not found"):
        _files.check_outputs({"--out": tmp_path / "missing" / "r.nc"})
    # /proc takes no new files, not even from root (permission bits do not stop root).
    with pytest.raises(PermissionError, match="cannot write in the folder /proc"):
        _files.check_outputs({"--out": "/proc/flexsat_results.nc"})
    _files.check_outputs({"--out": tmp_path / "r.nc", "--plot": None}, {"config": None})
    assert list(tmp_path.iterdir()) == [config]  # the write probe left nothing


def test_save_results_is_atomic_over_an_existing_file(tmp_path):
    path = tmp_path / "r.nc"
    path.write_bytes(b"an older file")
    inode = path.stat().st_ino
    save_results(xr.Dataset({"x": ("t", np.arange(3.0))}), path)
    assert path.stat().st_ino != inode
    with xr.open_dataset(path, engine=ENGINE) as ds:
        np.testing.assert_array_equal(ds["x"].values, np.arange(3.0))
    assert [p.name for p in tmp_path.iterdir()] == ["r.nc"]


def test_the_package_writes_files_only_through_atomic_output():
    # Every writer of the package goes through flexsat._interface._files: no direct write calls elsewhere
    # (Zarr writes the store's chunk files itself; the store's done-markers, written after the
    # data and recording its checksums, make those safe: tests/interface/test_store.py).
    package = Path(_files.__file__).parent
    direct = (".write_text(", ".write_bytes(", ".to_netcdf(", ".savefig(", "json.dump(", "open(")
    offenders = []
    for path in package.rglob("*.py"):
        if path.name == "_files.py":
            continue
        for number, line in enumerate(path.read_text().splitlines(), start=1):
            code = line.split("#")[0]
            if "open(" in code and not any(m in code for m in ('"w', '"a', "'w", "'a")):
                continue  # a read
            if "open_group(" in code:
                continue  # Zarr's own writer (see above)
            in_memory = "buffer" in code or ".to_netcdf(None," in code  # then write_bytes
            if any(d in code for d in direct) and "tmp" not in code and "_files" not in code:
                if in_memory:
                    continue
                offenders.append(f"{path.name}:{number}: {line.strip()}")
    assert offenders == [], offenders
