"""A full disk (and other failures of the file system) under every writer: one line naming the
file and the cause, the previous file kept, no temporary left, the process never crashed; a
command that wrote some files before the one that failed says which.

Two ways: a real small disk (a tmpfs mounted for the test, where the machine allows it: root in
a container), and ``ENOSPC`` (or another error) injected into the one low-level write of the
package's files, ``flexsat._interface._files._write``.
"""

from __future__ import annotations

import errno
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from helpers import default_like

import flexsat as fs
from flexsat._interface import _files
from flexsat._interface._files import WriteError
from flexsat.cli import main
from flexsat.io import load_results, save_linear_model, save_results, write_json


@pytest.fixture
def small_disk(tmp_path, request):
    """A tmpfs of `request.param` bytes (600 KB unless parametrized) at tmp_path/disk."""
    size = getattr(request, "param", "600k")
    disk = tmp_path / "disk"
    disk.mkdir()
    done = subprocess.run(  # noqa: S603, S607
        ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(disk)],
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here: {done.stderr.strip()}")
    try:
        yield disk
    finally:
        subprocess.run(["umount", str(disk)], check=False)  # noqa: S603, S607


def _run(tmp_path, saves):
    (tmp_path / "c.toml").write_text(
        f"[booms]\nmodes = 1\n\n[simulation]\norbits = 0.05\nsaves = {saves}\n"
    )


@pytest.mark.verify
def test_a_results_file_that_does_not_fit_is_one_line_and_the_old_file_is_kept(
    tmp_path, small_disk
):
    """1450 saves (a 650 KB file) on a 600 KB disk: HDF5 met ENOSPC midway and the process
    crashed (exit 139, after h5py tracebacks), or said ``buf = 0x..., total write size = ...``."""
    _run(tmp_path, 1450)
    old = small_disk / "r.nc"
    old.write_bytes(b"the previous results")
    done = subprocess.run(  # noqa: S603 -- in a process of its own: it used to segfault
        [sys.executable, "-m", "flexsat", "simulate", "c.toml", "--out", "disk/r.nc", "--no-plot"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert done.returncode == 2, (done.returncode, done.stderr)
    assert done.stderr.splitlines() == [
        "flexsat: error: cannot write disk/r.nc: no space left on device "
        "(the previous r.nc is kept)"
    ], done.stderr
    assert old.read_bytes() == b"the previous results"
    assert [p.name for p in small_disk.iterdir()] == ["r.nc"]  # no temporary left


@pytest.mark.verify
@pytest.mark.parametrize("small_disk", ["64k"], indirect=True)
def test_a_figure_that_does_not_fit_after_the_results_says_what_was_written(
    tmp_path, small_disk, capsys
):
    """The 40 KB results fit on a 64 KB disk, the ~100 KB figure does not: once ``[Errno 28]
    No space left on device``, naming neither file nor saying that the results were written."""
    _run(tmp_path, 21)
    config, out, plot = tmp_path / "c.toml", small_disk / "r.nc", small_disk / "r.png"
    status = main(["simulate", str(config), "--out", str(out), "--plot", str(plot)])
    err = capsys.readouterr().err
    assert status == 2, err
    assert err.splitlines() == [
        f"flexsat: error: cannot write {plot}: no space left on device; {out} was written"
    ], err
    assert load_results(out).sizes["time"] == 21
    assert [p.name for p in small_disk.iterdir()] == ["r.nc"]


# --- injected failures: every writer ---


def _failing_write(code):
    def write(tmp, data):
        with open(tmp, "wb") as fh:  # half the file reaches the disk, then the error
            fh.write(bytes(memoryview(data).cast("B")[: len(data) // 2]))
        raise OSError(code, os.strerror(code))

    return write


@pytest.fixture(scope="module")
def model():
    sat = default_like(n_modes=1)
    return fs.linear_model(sat, fs.Orbit(semi_major_axis=7.0e6), grid_points=5)


def _writers(model):
    ds = xr.Dataset({"pitch": ("time", np.zeros(5))}, coords={"time": np.arange(5.0)})

    def figure(path):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        from flexsat._interface._plots import _save

        fig = Figure()
        FigureCanvasAgg(fig)
        fig.subplots().plot([0, 1], [1, 0])
        _save(fig, path)

    return {
        "r.nc": lambda p: save_results(ds, p),
        "r.png": figure,
        "r.json": lambda p: write_json({"a": 1, "units": {}}, p, kind="fit"),
        "m.npz": lambda p: save_linear_model(model, p),
        "m.mat": lambda p: save_linear_model(model, p),
        "m.json": lambda p: save_linear_model(model, p),
        "notes.txt": lambda p: _files.write_text(p, "text\n"),
    }


@pytest.mark.parametrize(
    "code, cause",
    [
        (errno.ENOSPC, "no space left on device"),
        (errno.EDQUOT, "disk quota exceeded"),
        (errno.EIO, "input/output error"),
    ],
)
def test_every_writer_turns_a_failed_write_into_one_line_and_keeps_the_old_file(
    tmp_path, monkeypatch, model, code, cause
):
    pytest.importorskip("scipy")
    writers = _writers(model)
    for name, write in writers.items():
        (tmp_path / name).write_bytes(b"old " + name.encode())
    monkeypatch.setattr(_files, "_write", _failing_write(code))
    for name, write in writers.items():
        path = tmp_path / name
        with pytest.raises(WriteError) as caught:
            write(path)
        assert str(caught.value) == f"cannot write {path}: {cause} (the previous {name} is kept)"
        assert caught.value.errno == code and isinstance(caught.value, OSError)
        assert path.read_bytes() == b"old " + name.encode()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(writers)  # no temporary


def test_a_new_file_that_cannot_be_written_leaves_nothing(tmp_path, monkeypatch):
    monkeypatch.setattr(_files, "_write", _failing_write(errno.ENOSPC))
    with pytest.raises(WriteError, match=r"^cannot write .*r\.json: no space left on device$"):
        write_json({"units": {}}, tmp_path / "r.json", kind="fit")
    assert list(tmp_path.iterdir()) == []


def _disk_full(*args):
    raise OSError(errno.ENOSPC, "No space left on device")


def test_a_failed_sync_or_rename_is_the_same_one_line(tmp_path, monkeypatch):
    """The write succeeded, the sync (a full disk seen late) or the rename failed."""
    path = tmp_path / "r.json"
    path.write_text("old")
    for target in ("fsync", "replace"):
        with monkeypatch.context() as m:
            m.setattr(_files.os, target, _disk_full)
            with pytest.raises(WriteError) as caught:
                write_json({"units": {}}, path, kind="fit")
        assert str(caught.value) == (
            f"cannot write {path}: no space left on device (the previous r.json is kept)"
        )
        assert path.read_text() == "old"
        assert [p.name for p in tmp_path.iterdir()] == ["r.json"]


def test_results_rendered_in_memory_read_back_as_written(tmp_path):
    """The NetCDF bytes rendered in memory are the file ``to_netcdf(path)`` writes, read back."""
    ds = xr.Dataset(
        {"pitch": ("time", np.linspace(0, 1, 7), {"units": "rad", "long_name": "pitch"})},
        coords={"time": np.arange(7.0), "boom": ("boom", [1, 2])},
        attrs={"config_toml": "[booms]\nmodes = 1\n", "n_modes": 1},
    )
    save_results(ds, tmp_path / "a.nc")
    ds.to_netcdf(tmp_path / "b.nc", engine="h5netcdf")
    with xr.open_dataset(tmp_path / "a.nc", engine="h5netcdf") as a:
        with xr.open_dataset(tmp_path / "b.nc", engine="h5netcdf") as b:
            xr.testing.assert_identical(a.load(), b.load())
    assert Path(tmp_path / "a.nc").stat().st_size > 0
