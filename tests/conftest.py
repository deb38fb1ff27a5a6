import gc
import os

os.environ.setdefault("MPLBACKEND", "Agg")
# The command line keeps compiled programs in ~/.cache/flexsat by default; the tests do not
# (tests/interface/test_startup.py turns it on in a folder of its own).
os.environ.setdefault("FLEXSAT_CACHE", "0")

import jax
import pytest

jax.config.update("jax_enable_x64", True)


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
