"""The Monte Carlo store's integrity: checksummed done-markers, verification on report and on
resume, repair, and one writer at a time.

One small study (12 samples in chunks of 4, n = 1, 0.05 orbits, Tsit5 at rtol 1e-5: one compiled
chunk program) is run once; each damage case damages a copy of its store, checks that
``open_monte_carlo`` (``flexsat report``) refuses it in one line naming the chunk, array or file,
and that resuming repairs it to the very same values. The concurrency cases run the CLI in
subprocesses.
"""

import hashlib
import json
import os
import re
import shutil
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
from helpers import MONTE_CARLO_TOML
from helpers import assert_same_values as _assert_same
from helpers import store_values as _values

import flexsat as fs
from flexsat._interface import _store
from flexsat.cli import main

TOML = MONTE_CARLO_TOML.format(samples=12, chunk=4)


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished store and its values (name -> array, coordinates included)."""
    path = tmp_path_factory.mktemp("store") / "ref.zarr"
    ds = fs.monte_carlo(TOML, path).load()
    assert ds.attrs["complete"] == 1 and ds.attrs["chunks_done"] == 3
    return path, _values(ds)


def _copy(finished, tmp_path):
    path = tmp_path / "p.zarr"
    shutil.copytree(finished[0], path)
    return path


def _flip(file):
    data = bytearray(file.read_bytes())
    data[len(data) // 2] ^= 0xFF
    file.write_bytes(bytes(data))


def _truncate(file):
    file.write_bytes(file.read_bytes()[:12])


# (damage, what open_monte_carlo says, what the resumed run warns)
CHUNK_DAMAGE = {
    "deleted chunk file": (
        lambda p: os.remove(p / "max_pointing_error" / "c" / "1"),
        r"chunk 1 of max_pointing_error is damaged \(missing chunk file c/1\)",
        r"chunks 1 damaged \(max_pointing_error: missing chunk file\); recomputing them",
    ),
    "truncated chunk file": (
        lambda p: _truncate(p / "pointing_error" / "c" / "2" / "0"),
        r"chunk 2 of pointing_error is damaged \(size 12 != \d+ recorded\)",
        r"chunks 2 damaged \(pointing_error: size 12 != \d+ recorded\)",
    ),
    "flipped bytes": (
        lambda p: _flip(p / "result" / "c" / "0"),
        r"chunk 0 of result is damaged \(content differs from its recorded checksum\)",
        r"chunks 0 damaged \(result: content differs",
    ),
    "two chunks": (
        lambda p: (_flip(p / "num_steps" / "c" / "0"), os.remove(p / "failure" / "c" / "2")),
        r"chunk 0 of num_steps is damaged \(.*\) \(chunks 2 too\)",
        r"chunks 0, 2 damaged \(failure: missing chunk file; num_steps: content differs",
    ),
    "deleted array metadata": (
        lambda p: os.remove(p / "max_tip_deflection" / "zarr.json"),
        r"max_tip_deflection/zarr.json is damaged \(missing file\)",
        r"rebuilt damaged metadata max_tip_deflection/zarr.json \(missing file\)",
    ),
    "garbled array metadata": (
        lambda p: (p / "attitude.rates" / "zarr.json").write_text('{"shape": [12, '),
        r"attitude.rates/zarr.json is damaged \(size \d+ != \d+ recorded\)",
        r"rebuilt damaged metadata attitude.rates/zarr.json",
    ),
    "deleted coordinate chunk": (
        lambda p: os.remove(p / "sample" / "c" / "1"),
        r"coordinate sample is damaged \(missing chunk file c/1\)",
        r"rewrote damaged coordinates sample \(missing chunk file c/1\)",
    ),
}


@pytest.mark.verify
@pytest.mark.parametrize("case", list(CHUNK_DAMAGE))
def test_damage_is_refused_by_the_report_and_repaired_by_resuming(finished, tmp_path, case):
    damage, refused, warned = CHUNK_DAMAGE[case]
    path = _copy(finished, tmp_path)
    damage(path)
    with pytest.raises(ValueError, match=f"^store {re.escape(str(path))}: .*{refused}") as err:
        fs.open_monte_carlo(path)
    assert "\n" not in str(err.value) and "--out" in str(err.value)
    with pytest.warns(UserWarning, match=f"^store {re.escape(str(path))}: .*{warned}"):
        ds = fs.monte_carlo(TOML, path)
    _assert_same(ds.load(), finished[1])
    _assert_same(fs.open_monte_carlo(path).load(), finished[1])


def test_report_cli_refuses_a_damaged_store_in_one_line(finished, tmp_path, capsys):
    path = _copy(finished, tmp_path)
    os.remove(path / "max_pointing_error" / "c" / "1")
    assert main(["report", str(path), "--no-plot"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.strip().count("\n") == 0
    assert "chunk 1 of max_pointing_error is damaged" in captured.err


def _garble(p):
    (p / "zarr.json").write_text('{"attributes": {"format": "flexsat-mont')


ROOT_DAMAGE = {
    "garbled": (_garble, "is not valid JSON"),
    "deleted": (lambda p: os.remove(p / "zarr.json"), "is missing"),
    "altered": (
        lambda p: (p / "zarr.json").write_text(
            (p / "zarr.json").read_text().replace('"seed": 7', '"seed": 8')
        ),
        r"is damaged \(content differs from its recorded checksum\)",
    ),
}


@pytest.mark.parametrize("case", list(ROOT_DAMAGE))
def test_damaged_root_metadata_is_named_and_starting_over_works(finished, tmp_path, case):
    damage, problem = ROOT_DAMAGE[case]
    path = _copy(finished, tmp_path)
    damage(path)
    root = path / "zarr.json"
    for call in (lambda: fs.open_monte_carlo(path), lambda: fs.monte_carlo(TOML, path)):
        with pytest.raises(
            ValueError, match=f"^store {re.escape(str(path))}: {re.escape(str(root))} {problem}"
        ) as err:
            call()
        assert "damaged beyond repair" in str(err.value) and "--overwrite" in str(err.value)
    _assert_same(fs.monte_carlo(TOML, path, overwrite=True).load(), finished[1])


def test_an_unreadable_chunk_not_yet_done_is_never_read_and_resuming_completes_it(
    finished, tmp_path
):
    """A run killed while writing a chunk leaves a truncated file and no mark: readers skip the
    chunk (its samples read as not run; no codec error, no fill values taken for results) and
    say so; resuming completes it."""
    path = _copy(finished, tmp_path)
    os.remove(path / "_progress" / "chunk_000001")
    _truncate(path / "rms_pointing_error" / "c" / "1")
    ds = fs.open_monte_carlo(path).load()
    assert (ds.attrs["chunks_skipped"], ds.attrs["samples_skipped"]) == (1, 4)
    np.testing.assert_array_equal(ds["result"].values[4:8], -1)
    assert np.isnan(ds["rms_pointing_error"].values[4:8]).all()
    _assert_same(fs.monte_carlo(TOML, path).load(), finished[1])


def test_an_incomplete_intact_store_still_opens(finished, tmp_path):
    path = _copy(finished, tmp_path)
    os.remove(path / "_progress" / "chunk_000002")
    ds = fs.open_monte_carlo(path)
    assert ds.attrs["complete"] == 0 and ds.attrs["chunks_done"] == 2


def test_unreadable_done_marker_is_recomputed(finished, tmp_path):
    path = _copy(finished, tmp_path)
    (path / "_progress" / "chunk_000001").write_text("{")
    with pytest.raises(ValueError, match=r"chunk 1 of _progress is damaged \(unreadable"):
        fs.open_monte_carlo(path)
    with pytest.warns(UserWarning, match=r"chunks 1 damaged"):
        _assert_same(fs.monte_carlo(TOML, path).load(), finished[1])


def test_done_markers_record_every_chunk_file(finished):
    """Each marker names, per array, the Zarr chunk files of its run chunk (all of them, also
    those of fill values only) with their sizes and SHA-256."""
    path = finished[0]
    marker = json.loads((path / "_progress" / "chunk_000002").read_text())
    assert marker["chunk"] == 2
    files = marker["files"]
    assert set(files["max_pointing_error"]) == {"c/2"}
    assert set(files["pointing_error"]) == {"c/2/0"}
    assert set(files["attitude.rates"]) == {"c/2/0"}
    for name, keys in files.items():
        for key, rec in keys.items():
            data = (path / name / key).read_bytes()
            assert rec == {"size": len(data), "sha256": hashlib.sha256(data).hexdigest()}
    on_disk = set()
    for array in path.iterdir():
        if (array / "zarr.json").is_file() and array.name != "sample":  # a coordinate
            c2 = array / "c" / "2"
            found = [c2] if c2.is_file() else c2.rglob("*")
            on_disk |= {str(f.relative_to(path)) for f in found if f.is_file()}
    assert on_disk == {f"{name}/{key}" for name, keys in files.items() for key in keys}


def test_a_store_of_the_older_format_is_read_unverified_and_not_resumed(finished, tmp_path):
    path = _copy(finished, tmp_path)
    meta = json.loads((path / "zarr.json").read_text())
    meta["attributes"]["format"] = "flexsat-montecarlo-1"
    (path / "zarr.json").write_text(json.dumps(meta))
    with pytest.warns(UserWarning, match="without checksums"):
        _assert_same(fs.open_monte_carlo(path).load(), finished[1])
    with pytest.raises(ValueError, match="older flexsat .* cannot be resumed; start over"):
        fs.monte_carlo(TOML, path)


# --- one writer at a time ----------------------------------------------------------------


HOLD = """\
import sys, time
from flexsat._interface import _store
lock = _store.WriterLock(sys.argv[1])
lock.hold_{which}()
print("held", flush=True)
time.sleep(60)
"""


def _holder(path, which):
    proc = subprocess.Popen(
        [sys.executable, "-c", HOLD.format(which=which), str(path)],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout.readline().strip() == "held"
    return proc


@pytest.mark.parametrize("which", ["store", "creation"])
def test_a_second_writer_fails_at_once_with_the_holder_named(finished, tmp_path, which):
    """Another process holding the store's lock (or, for a store not yet created, the creation
    lock) makes a run fail at once; the lock goes with the process (kill -9), and then the run
    resumes (or creates) the store."""
    path = _copy(finished, tmp_path) if which == "store" else tmp_path / "new.zarr"
    if which == "store":
        os.remove(path / "_progress" / "chunk_000001")
    proc = _holder(path, which)
    try:
        host = socket.gethostname()
        store = re.escape(str(path))
        expected = rf"^store {store} is in use by pid {proc.pid} on host {host} since 20\d\d-"
        start = time.monotonic()
        with pytest.raises(ValueError, match=expected + r".*; wait for it or stop it$"):
            fs.monte_carlo(TOML, path)
        assert time.monotonic() - start < 5
    finally:
        proc.kill()
        proc.wait()
    _assert_same(fs.monte_carlo(TOML, path).load(), finished[1])
    assert not (tmp_path / f".{path.name}.lock").exists()


@pytest.mark.verify
def test_two_concurrent_creations_of_one_store(finished, tmp_path):
    """Two CLI runs started together on one new store: each ends with the complete, verified
    store or one clear in-use line, never a traceback (no Errno 39 from the skeleton's rename)."""
    config = tmp_path / "c.toml"
    config.write_text(TOML)
    path = tmp_path / "p.zarr"
    args = [sys.executable, "-m", "flexsat", "montecarlo", str(config), "--out", str(path)]
    procs = [
        subprocess.Popen(
            [*args, "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        for _ in range(2)
    ]
    results = [(p.wait(timeout=300), *p.communicate()) for p in procs]
    ok = [r for r in results if r[0] == 0]
    assert ok, results
    for rc, out, err in results:
        assert "Traceback" not in err, err
        if rc == 0:
            assert "12 of 12 done" in out
        else:
            assert rc == 2 and err.strip().count("\n") == 0, err
            assert f"store {path} is in use by pid" in err, err
    _assert_same(fs.open_monte_carlo(path).load(), finished[1])
    assert not _store.verify(path)


def test_the_lock_is_released_after_a_run(finished, tmp_path):
    path = _copy(finished, tmp_path)
    fs.monte_carlo(TOML, path)
    info = json.loads((path / "_progress" / "LOCK").read_text())
    assert info["pid"] == os.getpid() and info["host"] == socket.gethostname()
    with _store.WriterLock(path) as lock:
        lock.hold_store()  # free again
