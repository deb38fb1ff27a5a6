"""A Monte Carlo study on a local Dask cluster (``flexsat montecarlo --workers 2``), stopped:
Ctrl-C (SIGINT to the whole process group, as a terminal sends it), SIGTERM to the command
alone, or ``kill -9`` of the command. Each ends at once, says so in one line (or, killed,
says nothing), and leaves no process behind.

The signal is sent on an event, never after a sleep: the stop point
``montecarlo.dask.submitted`` (the first chunks submitted, the workers busy compiling them), or
the first chunk's done-marker where the command has no such stop point.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time

import pytest
from helpers import MONTE_CARLO_TOML

pytest.importorskip("distributed")
# Two-process clusters stopped and killed: the full tier only (the quick tier runs a study on a
# cluster of threads, tests/interface/test_montecarlo.py).
pytestmark = pytest.mark.verify
import psutil  # noqa: E402 -- a dependency of distributed

import flexsat as fs  # noqa: E402


@pytest.fixture(autouse=True, scope="module")
def busy_dashboard_port():
    """Distributed's default dashboard port held (as another cluster on the machine would hold
    it): the study's one line must not gain distributed's "Port 8787 is already in use"."""
    import socket

    holder = socket.socket()
    try:
        holder.bind(("0.0.0.0", 8787))
        holder.listen()
    except OSError:
        pass  # held already, by someone else
    yield
    holder.close()


def _start(tmp_path):
    """The study running on two workers, at the stop point; with every process it started."""
    (tmp_path / "mc.toml").write_text(MONTE_CARLO_TOML.format(samples=200, chunk=1))
    stop = tmp_path / "stopped"
    env = dict(os.environ, FLEXSAT_STOP_AT="montecarlo.dask.submitted", FLEXSAT_STOP_FILE=str(stop))
    proc = subprocess.Popen(  # noqa: S603
        [sys.executable, "-m", "flexsat", "montecarlo", "mc.toml", "--out", "s.zarr"]
        + ["--no-progress", "--workers", "2"],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # a process group of its own, as a shell job has
    )
    progress = tmp_path / "s.zarr" / "_progress"
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        if stop.exists() or (progress.is_dir() and any(progress.glob("chunk_*"))):
            break
        time.sleep(0.01)
    assert proc.poll() is None, proc.communicate()
    descendants = psutil.Process(proc.pid).children(recursive=True)
    workers = [p for p in descendants if "resource_tracker" not in " ".join(p.cmdline())]
    assert len(workers) == 2, [p.cmdline() for p in descendants]
    return proc, descendants


def _left_behind(processes, timeout=10.0):
    """The processes still alive after `timeout` s (each one's end is waited for, not slept)."""
    _, alive = psutil.wait_procs(processes, timeout=timeout)
    return [(p.pid, p.cmdline()) for p in alive if p.is_running()]


@pytest.mark.parametrize("how", ["ctrl-c", "sigterm"])
def test_a_stopped_dask_study_ends_at_once_in_one_line_and_leaves_no_process(tmp_path, how):
    proc, descendants = _start(tmp_path)
    sent = time.perf_counter()
    if how == "ctrl-c":
        os.killpg(proc.pid, signal.SIGINT)  # the command and its workers, as at a terminal
    else:
        proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    latency = time.perf_counter() - sent
    status, said = (
        (130, "interrupted (Ctrl-C)") if how == "ctrl-c" else (143, "terminated (SIGTERM)")
    )
    assert proc.returncode == status, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err  # no log lines of distributed's around it
    assert re.fullmatch(
        rf"flexsat: {re.escape(said)}: montecarlo stopped; \d+ of 200 chunks are saved in "
        r"s\.zarr; run the same command to resume",
        lines[0],
    ), lines
    assert latency < 1.5, latency  # measured 0.12 to 0.22 s (was 4.4 s)
    assert _left_behind(descendants) == []
    ds = fs.open_monte_carlo(tmp_path / "s.zarr")  # verified: nothing damaged
    assert ds.attrs["complete"] == 0


def test_a_killed_dask_study_leaves_no_process_and_no_warning(tmp_path):
    proc, descendants = _start(tmp_path)
    proc.send_signal(signal.SIGKILL)
    # EOF on stderr: every process holding it (workers, the resource tracker) has closed it.
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    assert err.strip() == "", err  # was "... 12 leaked semaphore objects to clean up ..."
    assert _left_behind(descendants) == []
