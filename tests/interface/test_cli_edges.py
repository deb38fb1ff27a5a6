"""Edge cases of the command line's inputs and outputs: each refused in one line, exit status 2.

A configuration nested deeper than any needs (tomllib reads nesting recursively), a path that is
not a regular file (a named pipe would block the open), an output inside an input store, an
absurd sample count. All are refused before any compilation, so these tests compile nothing.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from flexsat.cli import main
from flexsat.config import parse_config

ROOT = Path(__file__).resolve().parents[2]


def _one_error_line(stderr: str) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr[-2000:]
    assert lines[0].startswith("flexsat: error: "), stderr[-2000:]
    assert "Traceback" not in stderr
    return lines[0]


DEEP = {
    "arrays": "a = " + "[" * 500 + "]" * 500 + "\n",
    "inline tables": "a = " + "{b = " * 500 + "1" + "}" * 500 + "\n",
    # Shallow enough for tomllib, too deep for any configuration: refused by the depth check.
    "40 arrays": "[booms]\nlength = " + "[" * 40 + "1.0" + "]" * 40 + "\n",
}


@pytest.mark.parametrize("command", ["config", "simulate", "modes"])
@pytest.mark.parametrize("text", DEEP.values(), ids=DEEP.keys())
def test_a_deeply_nested_config_is_one_line_and_exit_2(tmp_path, capsys, command, text):
    path = tmp_path / "deep.toml"
    path.write_text(text)
    assert main([command, str(path)]) == 2
    captured = capsys.readouterr()
    line = _one_error_line(captured.err)
    assert "nested too deeply" in line
    assert captured.out == ""


def test_parse_config_measures_any_depth_without_recursion():
    data: dict = {}
    inner = data
    for _ in range(100_000):  # far beyond Python's recursion limit
        inner["a"] = {}
        inner = inner["a"]
    with pytest.raises(ValueError, match="nested too deeply"):
        parse_config(data)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no named pipes on this platform")
def test_a_named_pipe_as_config_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    # Opening a FIFO for reading blocks until a writer comes: the timeout catches a hang.
    proc = subprocess.run(
        [sys.executable, "-m", "flexsat", "config", str(fifo)],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
        cwd=tmp_path,
    )
    assert proc.returncode == 2
    line = _one_error_line(proc.stderr)
    assert "pipe.toml" in line and "not a regular file" in line and "named pipe" in line
    assert "not found" not in line


@pytest.mark.skipif(not Path("/dev/null").exists(), reason="no /dev/null")
def test_a_device_as_config_is_not_reported_missing(capsys):
    assert main(["config", "/dev/null"]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert "not a regular file (a character device)" in line


def _fake_store(tmp_path: Path) -> Path:
    store = tmp_path / "study.zarr"
    store.mkdir()
    (store / "zarr.json").write_text('{"zarr_format": 3, "node_type": "group"}')
    return store


def test_check_outputs_refuses_an_output_inside_an_input_directory(tmp_path):
    from flexsat._interface._files import check_outputs

    store = _fake_store(tmp_path)
    with pytest.raises(ValueError, match=r"--plot .*zarr.json: lies inside the store .*study.zarr"):
        check_outputs({"--plot": store / "zarr.json"}, {"store": store})
    with pytest.raises(ValueError, match="lies inside the store"):
        check_outputs({"--plot": store / "new.png"}, {"store": store})
    # Through a symbolic link to the store, and with a path that is not normalised.
    link = tmp_path / "link.zarr"
    link.symlink_to(store, target_is_directory=True)
    with pytest.raises(ValueError, match="lies inside the store"):
        check_outputs({"--plot": link / "zarr.json"}, {"store": store})
    with pytest.raises(ValueError, match="lies inside the store"):
        check_outputs({"--plot": store / ".." / "study.zarr" / "x.png"}, {"store": store})
    # Beside the store is fine (the default STORE.png), and so is a name that merely starts alike.
    check_outputs({"--plot": tmp_path / "study.zarr.png"}, {"store": store})
    (tmp_path / "study.zarr2").mkdir()
    check_outputs({"--plot": tmp_path / "study.zarr2" / "s.png"}, {"store": store})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.zarr", "study.zarr", "study.zarr2"]
    assert sorted(p.name for p in store.iterdir()) == ["zarr.json"]  # nothing written


def test_report_refuses_a_plot_inside_its_store_and_writes_nothing(tmp_path, capsys):
    store = _fake_store(tmp_path)
    before = (store / "zarr.json").read_bytes()
    inode = (store / "zarr.json").stat().st_ino
    assert main(["report", str(store), "--plot", str(store / "zarr.json")]) == 2
    captured = capsys.readouterr()
    line = _one_error_line(captured.err)
    assert "--plot" in line and "zarr.json" in line and "inside the store" in line, line
    assert captured.out == ""
    assert (store / "zarr.json").read_bytes() == before
    assert (store / "zarr.json").stat().st_ino == inode
    assert sorted(p.name for p in store.iterdir()) == ["zarr.json"]


def test_montecarlo_overwrite_refuses_a_config_inside_its_store(tmp_path, capsys):
    store = _fake_store(tmp_path)
    config = store / "study.toml"
    config.write_text("[montecarlo]\nsamples = 2\n")
    assert main(["montecarlo", str(config), "--out", str(store), "--overwrite"]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert "study.toml" in line and "--overwrite" in line, line
    assert config.exists() and (store / "zarr.json").exists()


def test_an_absurd_sample_count_is_refused_with_the_limit(tmp_path, capsys):
    from flexsat._studies._sampling import _INT_MAX, parse_montecarlo

    limit = _INT_MAX["samples"]
    assert parse_montecarlo({"samples": limit}).samples == limit
    message = rf"^montecarlo.samples = {limit + 1}: must be <= {limit}$"
    with pytest.raises(ValueError, match=message):
        parse_montecarlo({"samples": limit + 1})
    path = tmp_path / "study.toml"
    path.write_text("[montecarlo]\nsamples = 1000000000\n")
    for argv in (
        ["config", str(path)],
        ["montecarlo", str(path), "--out", str(tmp_path / "s.zarr")],
    ):
        assert main(argv) == 2
        line = _one_error_line(capsys.readouterr().err)
        assert line.endswith(f"montecarlo.samples = 1000000000: must be <= {limit}"), line
    # The command line's override is held to the same limit.
    path.write_text("[montecarlo]\nsamples = 2\n")
    argv = ["montecarlo", str(path), "--out", str(tmp_path / "s.zarr"), "--samples", "1000000000"]
    assert main(argv) == 2
    assert "must be <= " in _one_error_line(capsys.readouterr().err)
    assert list(tmp_path.iterdir()) == [path]  # no store, no lock, no probe


def test_the_configuration_reference_states_the_sample_limit():
    sys.path.insert(0, str(ROOT / "tools"))
    try:
        import docs_hooks
    finally:
        sys.path.remove(str(ROOT / "tools"))
    page = docs_hooks.config_reference()
    assert "| `samples` | integer >= 1, <= 1,000,000 |" in page
