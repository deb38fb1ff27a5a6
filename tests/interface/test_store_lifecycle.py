"""A Monte Carlo store at every instant of its life: stopped (SIGINT, SIGTERM, SIGKILL) while its
skeleton is built and renamed into place, while ``--overwrite`` sets the old store aside and
removes it, and while a chunk is written and marked done. Each stop leaves no store, the old
store or a resumable one, and says which in one line; the next run removes what a killed run
left beside the store (saying so) and ends with the very store of a clean run; readers, during
the run and after, never count a sample of a chunk not marked done.

The instants are stop points (``flexsat._numerics._stop_points``): the command line stops there
and the test signals it, by events, never by sleeps. One small study (12 samples in chunks of 4,
as in test_store.py) is run once, in this process, as the clean reference; resumed runs are in
this process too (one compilation).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
import warnings

import numpy as np
import pytest
from helpers import MONTE_CARLO_TOML, assert_same_values, store_values

import flexsat as fs
from flexsat._interface import _store
from flexsat._numerics._stop_points import STOP_POINTS
from flexsat.cli import main
from flexsat.config import load_config

TOML = MONTE_CARLO_TOML.format(samples=12, chunk=4)
STATUS = {signal.SIGINT: 130, signal.SIGTERM: 143, signal.SIGKILL: -signal.SIGKILL}
HOW = {signal.SIGINT: "interrupted (Ctrl-C)", signal.SIGTERM: "terminated (SIGTERM)"}
NO_STORE = "montecarlo stopped; no store was created; run the same command to start again"


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    """A clean run's store, its values and its configuration (as the command line reads it)."""
    root = tmp_path_factory.mktemp("clean")
    (root / "c.toml").write_text(TOML)
    config = load_config(root / "c.toml")
    ds = fs.monte_carlo(config, root / "clean.zarr").load()
    assert ds.attrs["complete"] == 1
    return root / "clean.zarr", store_values(ds), config


@pytest.fixture
def folder(tmp_path):
    """The folder of a run (its configuration c.toml; the store is p.zarr there)."""
    run = tmp_path / "run"
    run.mkdir()
    (run / "c.toml").write_text(TOML)
    return run


def _stopped_at(point, folder, *args):
    """``flexsat montecarlo c.toml --out p.zarr ARGS`` stopped at the stop point `point`."""
    assert point in STOP_POINTS
    stop = folder.parent / "stopped"
    stop.unlink(missing_ok=True)
    env = {**os.environ, "FLEXSAT_STOP_AT": point, "FLEXSAT_STOP_FILE": str(stop)}
    cmd = [sys.executable, "-m", "flexsat", "montecarlo", "c.toml", "--out", "p.zarr"]
    proc = subprocess.Popen(  # noqa: S603
        [*cmd, "--no-progress", *args],
        cwd=folder,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 300
    while not stop.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)  # polling for the event (the file), not a timed stop
    if not stop.exists():
        proc.kill()
        out, err = proc.communicate()
        pytest.fail(f"the run never reached {point} (status {proc.returncode}): {err}")
    assert stop.read_text() == point
    return proc


def _signal(proc, signum):
    """Send `signum`; the exit status and stderr. The process waits at its stop point for ever
    (``_stop_points.reached``): that it ends at all shows the signal's handler ended it (a hang
    is the failure; the timeout only bounds it)."""
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == STATUS[signum], err
    assert "Traceback" not in err and "error" not in err, err
    return err


def _line(err, signum):
    """The one line an interrupted command line prints (none after SIGKILL)."""
    lines = [line for line in err.splitlines() if line.strip()]
    if signum == signal.SIGKILL:
        assert lines == [], err
        return ""
    assert len(lines) == 1 and lines[0].startswith(f"flexsat: {HOW[signum]}: "), err
    return lines[0]


def _names(folder):
    return sorted(p.name for p in folder.iterdir())


def _temporaries(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(".p.zarr."))


def _resumed(clean, path, overwrite=False):
    """The same command run again (in this process): its warnings and the store it ends with."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ds = fs.monte_carlo(clean[2], path, overwrite=overwrite).load()
    return [str(w.message) for w in caught], ds


def _assert_notes(notes, path, temporaries, killed):
    """The warnings of a run after a kill: one for the stale lock, one per temporary folder."""
    expected = len(temporaries) + (1 if killed else 0)
    assert len(notes) == expected, notes
    if killed:
        assert any(f"store {path}: removed the stale lock .p.zarr.lock left by pid" in n
                   for n in notes), notes  # fmt: skip
    for name in temporaries:
        assert (
            f"store {path}: removed {name}, a temporary folder left by a run that was killed"
            in notes
        )


# --- the skeleton ---------------------------------------------------------------------------

CREATION = [
    ("store.skeleton_built", signal.SIGINT),
    ("store.skeleton_built", signal.SIGKILL),
    ("store.skeleton_renaming", signal.SIGTERM),
    ("store.skeleton_renaming", signal.SIGKILL),
    ("store.skeleton_placed", signal.SIGINT),
    ("store.skeleton_placed", signal.SIGKILL),
]


@pytest.mark.verify
@pytest.mark.parametrize("point, signum", CREATION)
def test_a_stop_while_the_store_is_created_leaves_no_store_or_a_whole_one(
    clean, folder, point, signum
):
    path = folder / "p.zarr"
    line = _line(_signal(_stopped_at(point, folder), signum), signum)
    placed = point == "store.skeleton_placed"
    if placed:  # the whole skeleton, locked by nobody now: a store to resume
        assert signum == signal.SIGKILL or line.endswith("montecarlo stopped; 0 of 3 chunks are saved in p.zarr; run the "
                             "same command to resume"), line  # fmt: skip
        ds = fs.open_monte_carlo(path)
        assert (ds.attrs["chunks_done"], ds.attrs["samples_skipped"]) == (0, 12)
        assert _store.writer(path) is None
    else:
        assert not path.exists()
        if signum != signal.SIGKILL:
            assert line.endswith(NO_STORE), line
    left = _temporaries(folder)
    if signum == signal.SIGKILL and not placed:
        # The skeleton's temporary folder and the creation lock, both unlocked now.
        assert len(left) == 2 and ".p.zarr.lock" in left, left
    else:
        assert left == [], left  # an interrupted run removes its temporaries
    notes, ds = _resumed(clean, path)
    _assert_notes(notes, path, [n for n in left if n != ".p.zarr.lock"], ".p.zarr.lock" in left)
    assert_same_values(ds, clean[1])
    assert _names(folder) == ["c.toml", "p.zarr"]  # nothing left behind


# --- --overwrite ----------------------------------------------------------------------------

OVERWRITE = [
    ("store.old_setting_aside", signal.SIGINT),
    ("store.old_setting_aside", signal.SIGKILL),
    ("store.old_set_aside", signal.SIGTERM),
    ("store.old_set_aside", signal.SIGKILL),
    ("store.old_half_removed", signal.SIGINT),
    ("store.old_half_removed", signal.SIGKILL),
]


@pytest.mark.verify
@pytest.mark.parametrize("point, signum", OVERWRITE)
def test_a_stop_while_overwrite_removes_the_old_store_leaves_it_whole_or_none(
    clean, folder, point, signum
):
    path = folder / "p.zarr"
    shutil.copytree(clean[0], path)
    inode = path.stat().st_ino
    line = _line(_signal(_stopped_at(point, folder, "--overwrite"), signum), signum)
    left = _temporaries(folder)
    if point == "store.old_setting_aside":  # not yet renamed: the old store as it was
        assert path.stat().st_ino == inode
        assert_same_values(fs.open_monte_carlo(path).load(), clean[1])
        if signum == signal.SIGKILL:  # the empty folder it was to be renamed onto
            assert len(left) == 2 and ".p.zarr.lock" in left, left
        else:
            assert line.endswith("the old store p.zarr is untouched; run the same command to "
                                 "replace it"), line  # fmt: skip
    else:
        assert not path.exists()
        if signum == signal.SIGKILL:  # the old store's remains, aside, and the creation lock
            assert len(left) == 2 and ".p.zarr.lock" in left, left
            assert any(n.startswith(".p.zarr.old.") for n in left), left
        else:
            assert line.endswith("the old store p.zarr was removed (--overwrite) and no new "
                                 "store was created; run the same command to start again"), line  # fmt: skip
    if signum != signal.SIGKILL:
        assert left == [], left
    notes, ds = _resumed(clean, path, overwrite=True)
    _assert_notes(notes, path, [n for n in left if n != ".p.zarr.lock"], ".p.zarr.lock" in left)
    assert_same_values(ds, clean[1])
    assert _names(folder) == ["c.toml", "p.zarr"]


# --- chunks ---------------------------------------------------------------------------------


def _assert_read_done_only(path, done_chunks, clean_values):
    """Every reader counts only the samples of the chunks marked done, with their values."""
    n = 4 * done_chunks
    ds = fs.open_monte_carlo(path).load()
    assert ds.attrs["chunks_done"] == done_chunks and ds.attrs["samples_skipped"] == 12 - n
    for name, v in clean_values.items():
        if name in ds.data_vars and ds[name].dims[0] == "sample":
            got = np.asarray(ds[name].values)
            equal_nan = v.dtype.kind == "f"
            assert np.array_equal(got[:n], v[:n], equal_nan=equal_nan), name
    np.testing.assert_array_equal(ds["result"].values[n:], -1)  # not run
    summary = fs.summarize_monte_carlo(ds)
    assert summary["ran"] == n and summary["skipped"] == 12 - n
    ok = clean_values["result"][:n] == 0
    steps = clean_values["num_steps"][:n][ok]
    assert summary["statistics"]["num_steps"]["p1"] == pytest.approx(np.percentile(steps, 1))
    for name, row in summary["statistics"].items():
        assert all(np.isfinite(v) for k, v in row.items() if k != "unit"), (name, row)
    return ds


@pytest.mark.verify
@pytest.mark.parametrize(
    "point, signum",
    [
        ("store.chunk_partly_written", signal.SIGINT),
        ("store.chunk_partly_written", signal.SIGKILL),
        ("store.chunk_marked", signal.SIGTERM),
        ("store.chunk_marked", signal.SIGKILL),
    ],
)
def test_a_stop_while_a_chunk_is_written_leaves_a_resumable_store_that_readers_read_right(
    clean, folder, capsys, point, signum
):
    """A resumed run (chunk 0 done) stopped while it writes chunk 1, or just after marking it:
    readers during the run (the writer alive, holding the lock) and after its stop count only
    the chunks marked done; the same command completes the store."""
    path = folder / "p.zarr"
    shutil.copytree(clean[0], path)
    for chunk in (1, 2):
        (path / "_progress" / f"chunk_{chunk:06d}").unlink()
    proc = _stopped_at(point, folder)
    done = 2 if point == "store.chunk_marked" else 1
    assert _store.writer(path).startswith(f"pid {proc.pid} on host ")
    _assert_read_done_only(path, done, clean[1])
    assert main(["report", str(path), "--no-plot"]) == 0
    out = capsys.readouterr().out
    skipped = 12 - 4 * done
    assert out.startswith(
        f"samples      {4 * done} of 12 run (INCOMPLETE: resume with the same command; "
        f"{skipped} samples of {3 - done} chunk{'s' * (done == 1)} not marked done were skipped)"
    ), out
    assert "nan" not in out and " -1 " not in out, out
    line = _line(_signal(proc, signum), signum)
    if signum != signal.SIGKILL:
        assert line.endswith(f"montecarlo stopped; {done} of 3 chunks are saved in p.zarr; run "
                             "the same command to resume"), line  # fmt: skip
    _assert_read_done_only(path, done, clean[1])
    assert _temporaries(folder) == []
    notes, ds = _resumed(clean, path)
    assert notes == []
    assert_same_values(ds, clean[1])


def test_a_chunk_killed_between_two_arrays_is_not_read(clean, tmp_path):
    """A chunk whose result codes were written but not its step counts and summaries (fill
    values: -1 and NaN), and no mark: the report counts it neither as run nor in a statistic."""
    path = tmp_path / "p.zarr"
    shutil.copytree(clean[0], path)
    (path / "_progress" / "chunk_000002").unlink()
    import zarr

    group = zarr.open_group(path, mode="r+")
    group["result"][8:] = 0
    group["num_steps"][8:] = -1
    group["max_pointing_error"][8:] = np.nan
    ds = _assert_read_done_only(path, 2, clean[1])
    assert fs.monte_carlo_report(ds).startswith(
        "samples      8 of 12 run (INCOMPLETE: resume with the same command; 4 samples of 1 "
        "chunk not marked done were skipped)"
    )


# --- locks and leftovers --------------------------------------------------------------------

HOLD = """\
import sys, time
from flexsat._interface import _store
lock = _store.WriterLock(sys.argv[1])
lock.hold_store()
print("held", flush=True)
time.sleep(120)
"""


def test_a_deleted_lock_file_does_not_let_a_second_writer_in(clean, tmp_path):
    path = tmp_path / "p.zarr"
    shutil.copytree(clean[0], path)
    (path / "_progress" / "chunk_000001").unlink()
    proc = subprocess.Popen(  # noqa: S603
        [sys.executable, "-c", HOLD, str(path)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout.readline().strip() == "held"
        holder = json.loads((path / "_progress" / "LOCK").read_text())
        assert holder["pid"] == proc.pid
        (path / "_progress" / "LOCK").unlink()
        with pytest.raises(ValueError, match=f"^store {path} is in use by another process; wait"):
            fs.monte_carlo(clean[2], path)
        assert fs.open_monte_carlo(path).attrs["chunks_done"] == 2  # not written to
    finally:
        proc.kill()
        proc.wait()
    notes, ds = _resumed(clean, path)
    assert notes == []
    assert_same_values(ds, clean[1])


HOLD_TEMPORARY = """\
import os, sys, time
from flexsat._interface import _store_lock
os.mkdir(sys.argv[1])
fd = _store_lock.lock_folder(sys.argv[1])
print("held", flush=True)
time.sleep(120)
"""


def test_a_temporary_folder_in_use_is_never_taken_for_a_leftover(clean, tmp_path):
    """A ``.NAME.*`` folder locked by a live process is left alone; once that process is gone
    (killed), the next run removes it and says so."""
    path, live = tmp_path / "p.zarr", tmp_path / ".p.zarr.live1234"
    proc = subprocess.Popen(  # noqa: S603
        [sys.executable, "-c", HOLD_TEMPORARY, str(live)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout.readline().strip() == "held"
        (live / "data").write_text("a live process's")
        notes, ds = _resumed(clean, path)
        assert notes == [] and (live / "data").is_file()
    finally:
        proc.kill()
        proc.wait()
    notes, ds = _resumed(clean, path, overwrite=True)
    _assert_notes(notes, path, [live.name], killed=False)
    assert_same_values(ds, clean[1])
    assert _names(tmp_path) == ["p.zarr"]


def test_an_empty_folder_left_by_an_older_interrupted_creation_is_replaced(clean, tmp_path):
    path = tmp_path / "p.zarr"
    (path / "_progress").mkdir(parents=True)
    (path / "_progress" / "LOCK").write_text("{}")
    notes, ds = _resumed(clean, path)
    assert notes == [f"store {path}: removed the empty store folder an interrupted run left"]
    assert_same_values(ds, clean[1])
