"""The command line under hostile but realistic use: outputs that cannot work, files replaced
atomically, Ctrl-C and SIGTERM while compiling and while integrating, an interrupted Monte Carlo
run.

The exit statuses are the documented ones: 0 ok, 1 a failed integration, 2 bad input or an
unusable file, 130 interrupted (SIGINT), 143 terminated (SIGTERM).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import MONTE_CARLO_TOML, no_integration

import flexsat as fs
from flexsat._numerics._segments import SEGMENT_DONE, STARTING
from flexsat._numerics._stop_points import STOP_POINTS
from flexsat.cli import main
from flexsat.io import load_results

SHORT = """\
[booms]
modes = 1

[simulation]
orbits = 0.05
saves = 21
"""


def _flexsat(*args, cwd, env=None) -> subprocess.Popen:
    return subprocess.Popen(  # noqa: S603
        [sys.executable, "-m", "flexsat", *map(str, args)],
        cwd=cwd,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _one_line(stderr: str, start: str = "flexsat: error: ") -> str:
    lines = [line for line in stderr.strip().splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(start), stderr
    assert "Traceback" not in stderr
    return lines[0]


@pytest.mark.parametrize(
    "args, message",
    [
        (["--out", "r.png", "--plot", "r.png"], "--plot r.png: is also the --out file"),
        (["--out", "c.toml"], "is the config this command reads"),
        (["--out", "."], "is a directory"),
        (["--out", "missing/r.nc"], "output folder not found"),
        (["--plot", "/proc/r.png"], "cannot write in the folder /proc"),
    ],
)
def test_unusable_outputs_are_refused_before_any_work(tmp_path, capsys, monkeypatch, args, message):
    config = tmp_path / "c.toml"
    config.write_text(SHORT)
    monkeypatch.chdir(tmp_path)
    with no_integration():
        assert main(["simulate", str(config.name), *args]) == 2
    err = _one_line(capsys.readouterr().err)
    assert message in err
    assert config.read_text() == SHORT  # the configuration is intact
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.toml"]


def test_other_commands_check_their_outputs_too(tmp_path, capsys):
    config = tmp_path / "c.toml"
    config.write_text(SHORT)
    cases = [
        (["modes", str(config), "--plot", str(config)], "is the config"),
        (["linearize", str(config), "--out", str(config)], "is the config"),
        (["stability", str(config), "--grid", "k1=0:1:2", "--grid", "k3=0:1:2",
          "--out", str(tmp_path / "m.nc"), "--plot", str(tmp_path / "m.nc")], "is also the --out"),
        (["sensitivity", str(config), "--plot", str(tmp_path)], "is a directory"),
        (["plot", str(config), "--out", str(config)], "is the results file"),
        (["montecarlo", str(config), "--out", str(config)], "is a file, not a results store"),
    ]  # fmt: skip
    for args, message in cases:
        assert main(args) == 2, args
        assert message in _one_line(capsys.readouterr().err), args
    assert config.read_text() == SHORT


@pytest.mark.verify
def test_simulate_replaces_an_old_results_file_and_warns_of_an_unstable_equilibrium(tmp_path):
    # The radial orientation of the default satellite is unstable (``flexsat modes`` says so).
    (tmp_path / "c.toml").write_text(SHORT + '\n[attitude]\norientation = "radial"\n')
    old = tmp_path / "old.nc"
    old.write_bytes(b"an older results file")
    inode = old.stat().st_ino
    proc = _flexsat("simulate", "c.toml", "--out", "old.nc", "--no-plot", cwd=tmp_path)
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    assert "flexsat: warning: the nominal orientation 'radial' is an unstable equilibrium" in err
    assert old.stat().st_ino != inode  # replaced by a rename, not overwritten in place
    assert load_results(old).attrs["orientation"] == "radial"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.toml", "old.nc"]


@pytest.mark.verify
@pytest.mark.parametrize("signum, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_while_simulate_compiles_or_integrates_stops_it_at_once(tmp_path, signum, status):
    # The instants by stop points (events, not delays): before the integration is compiled,
    # and between two segments of a long run (2000 orbits of the default satellite). The
    # command's worker thread then waits at the stop point forever; only the main thread's
    # handler can end the process, with one line and no partial output. (A hang would be the
    # failure: the communicate timeout only bounds it.)
    (tmp_path / "c.toml").write_text("[simulation]\norbits = 2000\nsaves = 101\n")
    stop = tmp_path.parent / f"stopped-{tmp_path.name}"
    for point in (STARTING, SEGMENT_DONE):  # simulate.starting, simulate.segment_done
        assert point in STOP_POINTS
        stop.unlink(missing_ok=True)
        env = {**os.environ, "FLEXSAT_STOP_AT": point, "FLEXSAT_STOP_FILE": str(stop)}
        proc = _flexsat("simulate", "c.toml", "--out", "r.nc", cwd=tmp_path, env=env)
        while not stop.exists() and proc.poll() is None:
            time.sleep(0.02)  # polling for the event (the file), not a timed stop
        assert stop.exists() and stop.read_text() == point, proc.communicate()
        proc.send_signal(signum)
        out, err = proc.communicate(timeout=60)
        assert proc.returncode == status, (point, err)
        line = _one_line(err, "flexsat: ")
        assert "simulate stopped; nothing was written" in line, line
        assert sorted(p.name for p in tmp_path.iterdir()) == ["c.toml"]


@pytest.mark.verify
def test_an_interrupted_monte_carlo_run_keeps_its_chunks_and_says_how_to_resume(tmp_path):
    (tmp_path / "mc.toml").write_text(MONTE_CARLO_TOML.format(samples=3000, chunk=7))
    proc = _flexsat("montecarlo", "mc.toml", "--out", "p.zarr", cwd=tmp_path)
    progress = tmp_path / "p.zarr" / "_progress"
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        if progress.is_dir() and any(p.name.startswith("chunk_") for p in progress.iterdir()):
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    line = _one_line(err, "flexsat: ")
    assert "chunks are saved in p.zarr; run the same command to resume" in line, line
    ds = fs.open_monte_carlo(tmp_path / "p.zarr")  # verified: nothing damaged
    assert 1 <= ds.attrs["chunks_done"] < ds.attrs["n_chunks"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mc.toml", "p.zarr"]
    assert Path(tmp_path / "p.zarr").is_dir()
