import gc
import os

os.environ.setdefault("MPLBACKEND", "Agg")
# The command line keeps compiled programs in ~/.cache/flexsat by default. The suite keeps them
# in a folder of its own for the session, shared by both workers and the command lines they
# start, and removed at the end: a program compiled by one test file or process is loaded by the
# others (only programs without host callbacks: all of a command line's, few of the library's,
# whose runtime checks raise; tests/interface/test_startup.py checks the cache itself, in folders
# of its own). FLEXSAT_CACHE=0 in the environment runs the suite without it.
_SESSION_CACHE = None
if "FLEXSAT_CACHE" not in os.environ:
    import tempfile

    _SESSION_CACHE = tempfile.mkdtemp(prefix="flexsat-test-cache-")
    os.environ["FLEXSAT_CACHE"] = "1"
    os.environ["FLEXSAT_CACHE_DIR"] = _SESSION_CACHE

import jax
import pytest

from flexsat._interface import _cache

jax.config.update("jax_enable_x64", True)

if (_cache_path := _cache.cache_dir()) is not None:
    # This process's programs too (those without host callbacks: JAX keeps no others).
    _cache.enable(_cache_path)


@pytest.fixture(autouse=True)
def _keep_eqx_on_error():
    """A command line run in this process with the cache on sets ``EQX_ON_ERROR=nan`` for
    itself (``_cli._process._setup_jax``); the processes later tests start must not inherit it."""
    before = os.environ.get("EQX_ON_ERROR")
    yield
    if before is None:
        os.environ.pop("EQX_ON_ERROR", None)
    else:
        os.environ["EQX_ON_ERROR"] = before


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_programs():
    """Drop JAX's compiled programs after each test module.

    Every XLA:CPU executable keeps ~90 memory mappings (a whole ``simulate`` ~1,100) until its
    cache entry goes; the suite compiles thousands, which in one process exceeds the kernel's
    ``vm.max_map_count`` (65,530) and aborts XLA inside a compile with no message.
    """
    yield
    jax.clear_caches()
    gc.collect()


@pytest.fixture
def getkey():
    """A fresh PRNG key per call, deterministic per test."""
    counter = iter(range(10**6))

    def _getkey():
        return jax.random.PRNGKey(next(counter))

    return _getkey


# --- scheduling: the suite runs on two workers (pytest-xdist, ``-n 2 --dist loadfile`` in
# pyproject.toml), one file per worker at a time, so that module fixtures are built once. Files
# start longest first (longest-processing-time order) from the seconds measured in
# tests/durations.json, so that no long file starts last and leaves one worker idle; files not
# in it go last. ``pytest --store-durations`` rewrites it from a whole run.

_DURATIONS = os.path.join(os.path.dirname(__file__), "durations.json")


def _file_of(nodeid: str) -> str:
    return nodeid.split("::", 1)[0]


def pytest_addoption(parser):
    parser.addoption(
        "--store-durations",
        action="store_true",
        help="write each test file's and each test's seconds (setup, call and teardown) to "
        "tests/durations.json",
    )


def pytest_collection_modifyitems(session, config, items):
    import json

    try:
        with open(_DURATIONS, encoding="utf-8") as f:
            seconds = json.load(f)["seconds"]
    except (OSError, ValueError, KeyError):
        return
    order = {}
    for item in items:  # first appearance keeps each file's own test order
        order.setdefault(_file_of(item.nodeid), len(order))
    items.sort(key=lambda it: (-seconds.get(_file_of(it.nodeid), 0.0), order[_file_of(it.nodeid)]))


_measured: dict[str, float] = {}
_measured_tests: dict[str, float] = {}


def pytest_runtest_logreport(report):
    if getattr(report, "duration", None) is not None:
        f = _file_of(report.nodeid)
        _measured[f] = _measured.get(f, 0.0) + report.duration
        _measured_tests[report.nodeid] = _measured_tests.get(report.nodeid, 0.0) + report.duration


def pytest_sessionfinish(session, exitstatus):
    if not session.config.getoption("--store-durations") or hasattr(session.config, "workerinput"):
        return
    import json

    from flexsat._interface._files import write_text

    doc = {
        "about": "seconds per test file from a whole run (pytest --store-durations); orders the "
        "files longest first (tests/conftest.py); 'tests': each test's seconds (setup, call and "
        "teardown; a module fixture's cost falls on the file's first test that uses it)",
        "seconds": {k: round(v, 1) for k, v in sorted(_measured.items(), key=lambda kv: -kv[1])},
        "tests": {
            k: round(v, 2) for k, v in sorted(_measured_tests.items(), key=lambda kv: -kv[1])
        },
    }
    write_text(_DURATIONS, json.dumps(doc, indent=1) + "\n")


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    if _SESSION_CACHE is not None and not hasattr(config, "workerinput"):
        entries = sum(len(files) for _, _, files in os.walk(_SESSION_CACHE))
        terminalreporter.write_line(
            f"compilation cache of the session: {entries} programs kept in {_SESSION_CACHE}"
        )


def pytest_unconfigure(config):
    if _SESSION_CACHE is not None and not hasattr(config, "workerinput"):
        import shutil

        shutil.rmtree(_SESSION_CACHE, ignore_errors=True)
