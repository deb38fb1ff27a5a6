"""Fast start and quiet runs of the command line: ``--help``, ``--version`` and ``config``
import no JAX; the persistent compilation cache is written where ``FLEXSAT_CACHE_DIR`` says,
reused by the next run and turned off by ``FLEXSAT_CACHE=0``; ``--quiet`` is silent; forced
progress (``FLEXSAT_PROGRESS=1``) shows the compile line and the bar.

Counts and files, never timings (``benchmarks/startup.py`` measures those).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import run_without_jax

from flexsat._interface import _cache

ROOT = Path(__file__).resolve().parents[2]

TINY_TOML = """\
[booms]
modes = 1

[simulation]
orbits = 0.02
saves = 5
"""


def _env(**extra) -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("FLEXSAT_", "EQX_"))}
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env.update(extra)
    return env


def _flexsat(*args, env, cwd):
    return subprocess.run(  # noqa: S603
        [sys.executable, "-m", "flexsat", *map(str, args)],
        capture_output=True,
        text=True,
        env=env,
        cwd=cwd,
        timeout=600,
        check=False,
    )


def test_help_version_and_config_do_not_import_jax():
    argvs = (["--help"], ["--version"], ["config"], ["config", "--default"])
    proc = run_without_jax(argvs, _env())
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.strip().endswith("no jax")
    assert "[simulation]" in proc.stdout and "flexsat 0" in proc.stdout


def test_config_file_errors_are_one_line_before_jax_is_imported(tmp_path):
    """A missing file, a folder, invalid TOML, arrays nested too deep and a mistyped key of a
    core table or a model table are each one line and exit status 2 before JAX is imported (a fraction of a
    second, not the seconds of its import); the full check of ``load_config`` finds the same."""
    from flexsat._interface._messages import error_line
    from flexsat.config import load_config

    texts = {
        "bad.toml": "[simulation\n",
        "typo.toml": "[booms]\nmodes = 1\n\n[simulation]\norbitz = 3\n",
        "deep.toml": "x = " + "[" * 40 + "]" * 40 + "\n",
        "aero.toml": "[aero]\ndrag_coeficient = 2.2\n",
    }
    for name, text in texts.items():
        (tmp_path / name).write_text(text)
    paths = [tmp_path / "missing.toml", tmp_path, *(tmp_path / name for name in texts)]
    commands = ["simulate", "modes", "linearize", "design", "montecarlo", "sensitivity"]
    argvs = [
        [cmd, str(p)] + (["--out", "s.zarr"] if cmd == "montecarlo" else [])
        for cmd, p in zip(commands, paths, strict=True)
    ]
    proc = run_without_jax(argvs, _env())
    assert proc.stderr.strip().endswith("no jax"), proc.stderr
    assert proc.stdout.split() == ["exit", "2"] * len(argvs)
    expected = []
    for p in paths:
        with pytest.raises((ValueError, OSError)) as err:
            load_config(p)
        expected.append(error_line(err.value))
    lines = proc.stderr.strip().splitlines()[:-1]
    assert lines == expected
    assert lines[0] == f"flexsat: error: config file not found: {paths[0]}"
    assert lines[3].startswith("flexsat: error: simulation.orbitz: unknown key; allowed keys")
    assert "nested too deeply (more than 32 levels)" in lines[4]
    assert lines[5].startswith("flexsat: error: aero.drag_coeficient: unknown key; allowed keys")


def test_the_cache_folder_is_per_version_and_can_be_turned_off(tmp_path):
    env = {"FLEXSAT_CACHE_DIR": str(tmp_path)}
    a = _cache.cache_dir(env, {"flexsat": "0.1.0", "jax": "0.10.2", "jaxlib": "0.10.2"})
    b = _cache.cache_dir(env, {"flexsat": "0.1.0", "jax": "0.10.3", "jaxlib": "0.10.3"})
    c = _cache.cache_dir(env, {"flexsat": "0.2.0", "jax": "0.10.2", "jaxlib": "0.10.2"})
    assert a.parent == b.parent == c.parent == tmp_path
    assert len({a, b, c}) == 3
    home = _cache.cache_dir({"XDG_CACHE_HOME": "/x/cache"})
    assert home.parent == Path("/x/cache/flexsat")
    for off in ("0", "no", "off", "false"):
        assert _cache.cache_dir({**env, "FLEXSAT_CACHE": off}) is None


def _counts(stderr: str) -> tuple[int, int]:
    m = re.search(r"compilation cache: (\d+) programs loaded, (\d+) compiled", stderr)
    assert m, stderr
    return int(m.group(1)), int(m.group(2))


def _entries(folder: Path) -> set[str]:
    return {p.name for p in folder.rglob("*") if p.is_file()}


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    path = tmp_path_factory.mktemp("startup") / "tiny.toml"
    path.write_text(TINY_TOML)
    return path


def test_the_verbose_cache_line_says_off_however_the_cache_was_turned_off(monkeypatch, capsys):
    from flexsat._interface._cli._output import _print_cache_counts

    for env, flag in (("1", True), ("0", False), ("off", False)):
        monkeypatch.setenv("FLEXSAT_CACHE", env)
        _print_cache_counts(flag)
        assert capsys.readouterr().err.rstrip().endswith("compiled and saved (off)"), env
    monkeypatch.setenv("FLEXSAT_CACHE", "1")
    _print_cache_counts(False)
    assert capsys.readouterr().err.rstrip().endswith("compiled and saved")


@pytest.mark.verify
def test_the_cache_is_written_then_reused(tmp_path, tiny):
    cache = tmp_path / "cache"
    env = _env(FLEXSAT_CACHE_DIR=str(cache), FLEXSAT_PROGRESS="1")
    args = ("--verbose", "simulate", tiny, "--out", tmp_path / "r.nc", "--no-plot")
    first = _flexsat(*args, env=env, cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    (folder,) = cache.iterdir()  # one folder, named for the versions
    assert folder.name == _cache.cache_dir({"FLEXSAT_CACHE_DIR": str(cache)}).name
    written = _entries(folder)
    hits, compiled = _counts(first.stderr)
    assert compiled > 0 and len(written) > 0
    # Forced progress: the compile line and the bar, and the solver's statistics.
    assert "compiled (or loaded) and started the integration in" in first.stderr
    assert "100.0%" in first.stderr
    assert re.search(r"steps +\d+ .*: \d+ accepted, \d+ rejected", first.stdout), first.stdout

    second = _flexsat(*args, env=env, cwd=tmp_path)
    assert second.returncode == 0, second.stderr
    hits2, compiled2 = _counts(second.stderr)
    # Every program the first run compiled comes from the cache (the integration included:
    # it has no host callback), and nothing new is written.
    assert compiled2 == 0 and hits2 >= compiled
    assert _entries(folder) == written


@pytest.mark.verify
def test_no_cache_writes_nothing_and_quiet_prints_nothing(tmp_path, tiny):
    """``--no-cache`` alone (FLEXSAT_CACHE unset, a cache folder named: the flag, not the
    environment, turns it off; ``FLEXSAT_CACHE=0`` is ``cache_dir``'s, checked above): the
    folder is never created, so no entry is written; ``--quiet`` prints nothing on stderr."""
    cache = tmp_path / "cache"
    env = _env(FLEXSAT_CACHE_DIR=str(cache), FLEXSAT_PROGRESS="1")
    proc = _flexsat(
        "--quiet",
        "--no-cache",
        "simulate",
        tiny,
        "--out",
        "r.nc",
        "--no-plot",
        env=env,
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    assert "results      r.nc" in proc.stdout
    assert not cache.exists()
